//! The `merge` command minus flags and printing: joins the shards of a sweep
//! (`sweep --shard K/N`) into what an unsharded run writes — `sweep.csv` (byte-identical),
//! `sweep.json` and the plots, or for shard digests (`sweep --keep best:K --shard K/N`) the
//! unsharded digest.
//!
//! Each shard's summary `sweep.shard-K-of-N.json` must lie beside its CSV. When the shards'
//! folders hold `study.resolved.toml`, they must agree, and the file is copied to the output
//! folder.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::output::{
    merge_digests, merge_shards, write_atomic, DigestSummary, SweepDigest, SweepReport,
    SweepSummary,
};
use crate::workflow::write_sweep_plots;

/// What a merge joins, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeRequest {
    /// The shard CSVs (any order; a `.json` path stands for the CSV beside it), or only
    /// shard digests (`*.digest.json`).
    pub files: Vec<PathBuf>,
    /// Output folder; `None`: `results/<study name of the first shard>/`.
    pub out: Option<PathBuf>,
    /// Also write the plots as SVG.
    pub svg: bool,
}

/// What a merge wrote.
#[derive(Debug)]
pub enum Merged {
    /// Full shards joined into `sweep.csv`, `sweep.json` and the plots.
    Shards {
        /// The summary of the joined sweep (boxed: it holds the whole table).
        summary: Box<SweepSummary>,
        /// The plot files written.
        plots: Vec<PathBuf>,
        /// The output folder.
        out: PathBuf,
        /// Whether `study.resolved.toml` was copied from the shards' folders.
        resolved: bool,
    },
    /// Shard digests joined into `sweep.digest.json`, `sweep.best.csv`, `sweep.marginal.csv`.
    Digests {
        /// The summary of the joined digest (boxed, as the shards' summary).
        summary: Box<DigestSummary>,
        /// The output folder.
        out: PathBuf,
    },
}

/// Runs a merge: every shard is checked before the output folder is created, so bad input
/// writes nothing.
///
/// Errors: as [`merge_shards`] / [`merge_digests`] and [`SweepReport::read`] /
/// [`SweepDigest::read`]; an [`Error::SweepFile`] when two shards' folders hold different
/// `study.resolved.toml` files.
pub fn merge(request: &MergeRequest) -> Result<Merged> {
    if request
        .files
        .iter()
        .all(|f| f.to_string_lossy().ends_with(".digest.json"))
    {
        let out = match &request.out {
            Some(o) => o.clone(),
            None => {
                let first = SweepDigest::read(&request.files[0])?;
                PathBuf::from("results").join(first.study)
            }
        };
        let resolved = resolved_study(&request.files)?;
        let summary = merge_digests(&request.files, &out)?;
        if let Some(text) = &resolved {
            write_atomic(&out.join("study.resolved.toml"), text.as_bytes())?;
        }
        return Ok(Merged::Digests {
            summary: Box::new(summary),
            out,
        });
    }
    let files: Vec<PathBuf> = request
        .files
        .iter()
        .map(|f| f.with_extension("csv"))
        .collect();
    let out = match &request.out {
        Some(o) => o.clone(),
        None => {
            let first = SweepReport::read(&files[0].with_extension("json"))?;
            PathBuf::from("results").join(first.study)
        }
    };
    let resolved = resolved_study(&files)?;
    let summary = merge_shards(&files, &out)?;
    if let Some(text) = &resolved {
        write_atomic(&out.join("study.resolved.toml"), text.as_bytes())?;
    }
    let plots = write_sweep_plots(&summary, &out, request.svg, None)?;
    Ok(Merged::Shards {
        summary: Box::new(summary),
        plots,
        out,
        resolved: resolved.is_some(),
    })
}

/// The shards' common `study.resolved.toml`, if their folders hold one; an error if two
/// differ (shards of different studies must not be joined).
fn resolved_study(files: &[PathBuf]) -> Result<Option<String>> {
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
                return Err(Error::SweepFile {
                    path,
                    line: 0,
                    reason: format!(
                        "the shards were run on different studies (this file differs from {})",
                        first.display()
                    ),
                })
            }
            Some(_) => {}
        }
    }
    Ok(found.map(|(_, t)| t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolved_study_captures_errors() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, c) = (
            dir.path().join("a"),
            dir.path().join("b"),
            dir.path().join("c"),
        );
        for (d, text) in [(&a, "x = 1\n"), (&b, "x = 1\n"), (&c, "x = 2\n")] {
            std::fs::create_dir(d).unwrap();
            std::fs::write(d.join("study.resolved.toml"), text).unwrap();
        }
        let shard = |d: &Path| d.join("sweep.shard-1-of-2.csv");
        // Equal files: the common text; no file at all: none.
        let same = resolved_study(&[shard(&a), shard(&b)]).unwrap();
        assert_eq!(same.as_deref(), Some("x = 1\n"));
        let none = resolved_study(&[dir.path().join("nowhere/s.csv")]).unwrap();
        assert_eq!(none, None);
        // Different files: the second one is named.
        let err = resolved_study(&[shard(&a), shard(&c)]).unwrap_err();
        assert!(matches!(&err, Error::SweepFile { path, .. } if path.starts_with(&c)));
        assert!(err.to_string().contains("different studies"), "{err}");
    }
}
