//! Joining sweep shards into the file an unsharded run writes.
//!
//! Each shard `K/N` wrote `sweep.shard-K-of-N.csv` (header + its contiguous slice of
//! candidates) and `sweep.shard-K-of-N.json` (its [`SweepReport`] with the slice). The
//! merge checks that the shards belong to one sweep (same study, grid, header, baseline),
//! that they are complete (K = 1…N each once, slices tiling the candidate list, every row
//! present and the row starts equal to the grid's candidates in order), then writes
//! `sweep.csv` = header + the shards' rows in order, and `sweep.json` from it.

use std::path::{Path, PathBuf};

use super::commit_queue::with_queue;
use super::sweep_file::{check_candidate_rows, point_text, summarise, RowMismatch, SweepSummary};
use super::sweep_report::{ReportContext, SweepReport, Timing};
use crate::error::{Error, Result};
use crate::placement::SweepTable;

/// Merges shard CSVs (any order; each with its `.json` beside it) into `out_dir/sweep.csv`
/// and `out_dir/sweep.json`, byte-identical in the CSV to an unsharded run.
///
/// Errors ([`Error::SweepFile`]) name the shard and what does not fit: a missing or
/// duplicated shard, different sweeps, missing or misplaced rows.
pub fn merge_shards(files: &[PathBuf], out_dir: &Path) -> Result<SweepSummary> {
    if files.is_empty() {
        return Err(Error::invalid("merge", "no shard files given"));
    }
    let bad = |path: &Path, line: usize, reason: String| Error::SweepFile {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut shards = Vec::with_capacity(files.len());
    for f in files {
        let meta_path = f.with_extension("json");
        let meta = SweepReport::read(&meta_path)?;
        let Some(info) = meta.shard.clone() else {
            return Err(bad(
                &meta_path,
                0,
                "not a shard's summary (no `shard`)".into(),
            ));
        };
        shards.push((f.clone(), meta, info));
    }
    shards.sort_by_key(|s| s.2.k);
    let first = &shards[0].1;
    let n = shards[0].2.n;
    let grid = first.grid.grid()?;
    let mut expected_start = 0u64;
    for (i, (path, meta, info)) in shards.iter().enumerate() {
        if info.n != n || info.k != i + 1 {
            return Err(bad(
                path,
                0,
                format!(
                    "shard {}/{} where shard {}/{n} is expected (need all of 1..{n} once)",
                    info.k,
                    info.n,
                    i + 1
                ),
            ));
        }
        if meta.study != first.study
            || meta.grid != first.grid
            || meta.columns != first.columns
            || meta.baseline != first.baseline
            || meta.shape_points != first.shape_points
        {
            return Err(bad(
                path,
                0,
                "belongs to a different sweep than shard 1".into(),
            ));
        }
        if info.start != expected_start {
            return Err(bad(
                path,
                0,
                format!("slice starts at {} instead of {expected_start}", info.start),
            ));
        }
        expected_start = info.end;
    }
    if shards.len() != n {
        return Err(bad(
            &shards[0].0,
            0,
            format!("{} of {n} shards given", shards.len()),
        ));
    }
    if expected_start != grid.count() {
        return Err(bad(
            &shards[n - 1].0,
            0,
            format!(
                "slices end at {expected_start}, the grid has {}",
                grid.count()
            ),
        ));
    }

    let point_text = point_text(&grid);
    let mut out = first.columns.join(",");
    out.push('\n');
    let header_len = out.len();
    let (mut wall, mut evaluated, mut threads) = (0.0, 0u64, 0usize);
    for (path, meta, info) in &shards {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let Some(body) = text.strip_prefix(&out[..header_len]) else {
            return Err(bad(
                path,
                1,
                "header differs from the summary's columns".into(),
            ));
        };
        if !(body.is_empty() || body.ends_with('\n')) {
            return Err(bad(
                path,
                0,
                "last line is truncated (resume this shard)".into(),
            ));
        }
        let rows = body.lines().count() as u64;
        if rows != info.end - info.start {
            return Err(bad(
                path,
                0,
                format!(
                    "{rows} rows, the slice has {} (resume this shard)",
                    info.end - info.start
                ),
            ));
        }
        if let Err(RowMismatch::Other {
            row,
            rank,
            expected,
        }) = check_candidate_rows(&grid, &point_text, info.start, rows, body)
        {
            return Err(bad(
                path,
                row + 2,
                format!("row is not candidate {rank} (`{expected}…`)"),
            ));
        }
        out.push_str(body);
        if let Some(t) = &meta.timing {
            wall += t.wall_s;
            evaluated += t.evaluated;
            threads = threads.max(t.threads);
        }
    }

    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    let csv_path = out_dir.join("sweep.csv");
    let json_path = out_dir.join("sweep.json");
    // The file is written (and synced) while its text is parsed for the summary.
    let (written, table) = rayon::join(
        || crate::output::write_atomic(&csv_path, out.as_bytes()),
        || SweepTable::from_text(&csv_path, &out),
    );
    written?;
    let table = table?;
    let ctx = ReportContext {
        study: first.study.clone(),
        grid: first.grid.clone(),
        baseline: first.baseline.clone(),
        shape_points: first.shape_points,
        timing: Some(Timing::new(wall, evaluated, 0, threads)),
        shard: None,
    };
    with_queue(None, out_dir, |commits| {
        summarise(table, ctx, csv_path, json_path, commits)
    })
}
