//! `sfm-place merge`: joins the shards of a sweep (`sweep --shard K/N`) into the
//! `sweep.csv` an unsharded run writes (byte-identical), plus `sweep.json` and the plots.
//!
//! Each shard's summary `sweep.shard-K-of-N.json` must lie beside its CSV. When the shards'
//! folders hold `study.resolved.toml`, they must agree, and the file is copied to `--out`.

use std::path::{Path, PathBuf};

use clap::Args;
use sfm_place::output::write_atomic;
use sfm_place::output::{merge_digests, merge_shards, SweepDigest, SweepReport};

use super::sweep::{print_digest, print_summary, print_written};
use crate::cli::args::GlobalArgs;
use sfm_place::workflow::write_sweep_plots;

/// Flags of `merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard CSVs (`sweep.shard-K-of-N.csv`, any order), each with its `.json` beside it;
    /// or the shard digests (`sweep.shard-K-of-N.digest.json`) of `sweep --keep best:K`.
    #[arg(value_name = "FILES", required = true)]
    pub files: Vec<PathBuf>,
    /// Also write the plots as SVG.
    #[arg(long)]
    pub svg: bool,
}

/// Runs `merge`.
pub fn run(global: &GlobalArgs, args: &MergeArgs) -> anyhow::Result<()> {
    if args
        .files
        .iter()
        .all(|f| f.to_string_lossy().ends_with(".digest.json"))
    {
        return run_digests(global, args);
    }
    let files: Vec<PathBuf> = args.files.iter().map(|f| f.with_extension("csv")).collect();
    let out = match &global.out {
        Some(o) => o.clone(),
        None => {
            let first = SweepReport::read(&files[0].with_extension("json"))?;
            PathBuf::from("results").join(first.study)
        }
    };
    let resolved = resolved_study(&files)?;
    // The merge checks every shard before it creates the folder: bad input writes nothing.
    let summary = merge_shards(&files, &out)?;
    if let Some(text) = &resolved {
        write_atomic(&out.join("study.resolved.toml"), text.as_bytes())?;
    }
    let plots = write_sweep_plots(&summary, &out, args.svg)?;
    if !global.quiet {
        outln!("merged {} shards", files.len());
        print_summary(&summary);
        print_written(&summary, &plots, &out, resolved.is_some());
    }
    Ok(())
}

/// Merges shard digests (`sweep --keep best:K --shard K/N`) into the unsharded digest.
fn run_digests(global: &GlobalArgs, args: &MergeArgs) -> anyhow::Result<()> {
    let out = match &global.out {
        Some(o) => o.clone(),
        None => {
            let first = SweepDigest::read(&args.files[0])?;
            PathBuf::from("results").join(first.study)
        }
    };
    let resolved = resolved_study(&args.files)?;
    let summary = merge_digests(&args.files, &out)?;
    if let Some(text) = &resolved {
        write_atomic(&out.join("study.resolved.toml"), text.as_bytes())?;
    }
    if !global.quiet {
        outln!("merged {} shard digests", args.files.len());
        print_digest(&summary);
        outln!(
            "wrote sweep.digest.json, sweep.best.csv, sweep.marginal.csv to {}",
            out.display()
        );
    }
    Ok(())
}

/// The shards' common `study.resolved.toml`, if their folders hold one; an error if two
/// differ (shards of different studies must not be joined).
fn resolved_study(files: &[PathBuf]) -> anyhow::Result<Option<String>> {
    let mut found: Option<(PathBuf, String)> = None;
    for f in files {
        let dir = f.parent().unwrap_or_else(|| Path::new(""));
        let path = dir.join("study.resolved.toml");
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        match &found {
            None => found = Some((path, text)),
            Some((first, t)) if *t != text => {
                return Err(sfm_place::Error::SweepFile {
                    path,
                    line: 0,
                    reason: format!(
                        "the shards were run on different studies (this file differs from {})",
                        first.display()
                    ),
                }
                .into())
            }
            Some(_) => {}
        }
    }
    Ok(found.map(|(_, t)| t))
}
