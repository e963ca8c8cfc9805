//! `sfm-place merge`: joins the shards of a sweep (`sweep --shard K/N`) into the
//! `sweep.csv` an unsharded run writes (byte-identical), plus `sweep.json` and the plots
//! ([`sfm_place::workflow::merge`]), and prints the summary.

use std::path::PathBuf;

use clap::Args;
use sfm_place::workflow::{merge, MergeRequest, Merged};

use super::sweep::{print_digest, print_summary, print_written};
use crate::cli::args::GlobalArgs;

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
    let request = MergeRequest {
        files: args.files.clone(),
        out: global.out.clone(),
        svg: args.svg,
    };
    let merged = merge(&request)?;
    if global.quiet {
        return Ok(());
    }
    match merged {
        Merged::Shards {
            summary,
            plots,
            out,
            resolved,
        } => {
            outln!("merged {} shards", args.files.len());
            print_summary(&summary);
            print_written(&summary, &plots, &out, resolved);
        }
        Merged::Digests { summary, out } => {
            outln!("merged {} shard digests", args.files.len());
            print_digest(&summary);
            outln!(
                "wrote sweep.digest.json, sweep.best.csv, sweep.marginal.csv to {}",
                out.display()
            );
        }
    }
    Ok(())
}
