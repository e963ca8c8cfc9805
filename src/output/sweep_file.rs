//! The sweep file: the rows of the sweep engine ([`sweep_rows`]) written to a CSV that a
//! later run can resume, with its JSON summary.
//!
//! The engine hands rows over in candidate order and marks the end of every chunk; the
//! CSV sink formats them and flushes at each chunk end, so the CSV is byte-identical for
//! any thread count, and a run stopped (cancel flag, crash) keeps every finished row.
//!
//! Files (in `out_dir`):
//! - `sweep.csv`: `a1_m … aP_m, <evaluator columns>, [mac_f1 … mac_fm,] status`. Numbers
//!   use Rust's shortest round-trip formatting (deterministic, lossless); a failed
//!   candidate has empty values and its error as status.
//! - `sweep.json`: the [`SweepReport`].
//! - a shard `K/N` writes `sweep.shard-K-of-N.csv` and `.json` instead; [`merge_shards`]
//!   (in `sweep_merge.rs`) joins them into the file the unsharded run writes.
//! - Resume: the header and every kept row's starts are checked against the candidates;
//!   a truncated last line is dropped.
//!
//! Mode identity (`mac_fk`, with [`SweepSpec::with_mac`]): see the engine; undefined
//! values are written empty.
//!
//! [`merge_shards`]: super::merge_shards
//! [`sweep_rows`]: crate::placement::sweep_rows

use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use super::sweep_report::{GridInfo, ReportContext, ShardInfo, SweepReport, Timing};
use crate::error::{Error, Result};
use crate::model::Study;
use crate::placement::{
    shard_range, sweep_rows, Evaluator, Grid, Observer, RowSink, Silent, SweepSpec, SweepTable,
    TableSink,
};

/// How to run a sweep.
#[derive(Clone, Default)]
pub struct SweepOptions<'a> {
    /// Output folder (created if missing).
    pub out_dir: PathBuf,
    /// Continue an existing CSV: keep its complete rows, evaluate the rest.
    pub resume: bool,
    /// Only the K-th (1-based) of N contiguous slices of the candidates.
    pub shard: Option<(usize, usize)>,
    /// Sees the progress (candidates of the run); `None`: nobody.
    pub observer: Option<&'a dyn Observer>,
    /// Checked between chunks: when set, stop with the finished rows saved
    /// ([`Error::Interrupted`]).
    pub cancel: Option<&'a AtomicBool>,
}

/// What a finished sweep (or merge) produced.
#[derive(Debug, Clone)]
pub struct SweepSummary {
    /// The summary written to `json_path`.
    pub report: SweepReport,
    /// The CSV.
    pub csv_path: PathBuf,
    /// The JSON summary.
    pub json_path: PathBuf,
    /// The CSV's content (for plots).
    pub table: SweepTable,
}

/// File stem of the CSV/JSON of a shard (`sweep.shard-K-of-N`) or of the full sweep.
pub fn sweep_stem(shard: Option<(usize, usize)>) -> String {
    match shard {
        Some((k, n)) => format!("sweep.shard-{k}-of-{n}"),
        None => "sweep".to_string(),
    }
}

/// Runs the sweep: evaluates every candidate of `spec`'s grid (or of the shard) with
/// `evaluator` and writes the CSV and JSON (see the module docs). Returns the summary of
/// the whole file (including resumed rows).
///
/// Errors: bad spec or options (`InvalidParameter`), a resume file that does not match
/// (`SweepFile`), I/O, or [`Error::Interrupted`] when `cancel` was set (rows so far are
/// saved; run again with `resume` to finish).
pub fn run_sweep<E: Evaluator>(
    study: &Study,
    spec: &SweepSpec,
    evaluator: &E,
    opts: &SweepOptions<'_>,
) -> Result<SweepSummary> {
    let grid = spec.grid(study)?;
    let (start, end) = shard_range(grid.count(), opts.shard)?;
    let columns = spec.columns(evaluator)?;
    let shape_points = columns.shape_points;
    let header = header_line(grid.pairs(), &columns.values, &columns.mac);

    std::fs::create_dir_all(&opts.out_dir).map_err(|e| Error::io(&opts.out_dir, e))?;
    let stem = sweep_stem(opts.shard);
    let csv_path = opts.out_dir.join(format!("{stem}.csv"));
    let json_path = opts.out_dir.join(format!("{stem}.json"));
    let point_text = point_text(&grid);

    let (file, done) = open_csv(
        &csv_path,
        &header,
        opts.resume,
        &grid,
        start,
        end,
        &point_text,
    )?;

    // A summary of an earlier run would not describe the rows now being written.
    match std::fs::remove_file(&json_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(Error::io(&json_path, e));
        }
        _ => {}
    }

    let threads = rayon::current_num_threads();
    let total = end - start;
    // A fresh run keeps its rows in memory as well (the values the CSV's round-trip text
    // parses back to), so the summary needs no second pass over the file.
    let mut sink = CsvSink {
        file,
        path: &csv_path,
        point_text: &point_text,
        text: String::new(),
        table: (done == 0).then(|| TableSink::new(&grid, &columns)),
    };
    let t0 = Instant::now();
    let run = sweep_rows(
        &grid,
        (start, end),
        done,
        spec,
        evaluator,
        &mut sink,
        opts.observer.unwrap_or(&Silent),
        opts.cancel,
    );
    sink.file.sync_data().map_err(|e| Error::io(&csv_path, e))?;
    let kept = sink.table.take();
    drop(sink);
    run?;
    let wall = t0.elapsed().as_secs_f64();
    let evaluated = total - done;
    let timing = Timing::new(wall, evaluated, done, threads);
    let ctx = ReportContext {
        study: study.name.clone(),
        grid: GridInfo::new(&grid, study.min_gap),
        baseline: columns.baseline(evaluator),
        shape_points,
        timing: Some(timing),
        shard: opts.shard.map(|(k, n)| ShardInfo { k, n, start, end }),
    };
    let table = match kept {
        Some(t) => t.into_table(),
        None => SweepTable::read(&csv_path)?,
    };
    SweepSummary::finish(table, ctx, csv_path, json_path)
}

impl SweepSummary {
    /// The summary of the finished `table` (the rows of `csv_path`): its report, written
    /// to `json_path`.
    pub(super) fn finish(
        table: SweepTable,
        ctx: ReportContext,
        csv_path: PathBuf,
        json_path: PathBuf,
    ) -> Result<Self> {
        let report = SweepReport::from_table(&table, ctx)?;
        report.write(&json_path)?;
        Ok(SweepSummary {
            report,
            csv_path,
            json_path,
            table,
        })
    }
}

/// The grid's pair-start positions as sweep cells (the `a*_m` fields of every row).
pub(super) fn point_text(grid: &Grid) -> Vec<String> {
    grid.positions().into_iter().map(format_sweep_f64).collect()
}

/// The CSV sink: rows formatted into a buffer, written and flushed at each chunk end.
struct CsvSink<'a> {
    file: File,
    path: &'a Path,
    point_text: &'a [String],
    text: String,
    table: Option<TableSink<'a>>,
}

impl RowSink for CsvSink<'_> {
    fn accept(
        &mut self,
        rank: u64,
        idx: &[usize],
        values: &[f64],
        status: Option<&str>,
    ) -> Result<()> {
        format_row(&mut self.text, idx, self.point_text, values, status);
        if let Some(t) = &mut self.table {
            // The status as the CSV holds it (one line).
            let line = status.map(|m| m.replace(['\n', '\r'], " "));
            t.accept(rank, idx, values, line.as_deref())?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        let io = |e| Error::io(self.path, e);
        self.file.write_all(self.text.as_bytes()).map_err(io)?;
        self.text.clear();
        self.file.flush().map_err(io)
    }
}

fn header_line(pairs: usize, eval_cols: &[String], mac_cols: &[String]) -> String {
    let mut h: Vec<String> = (1..=pairs).map(|i| format!("a{i}_m")).collect();
    h.extend(eval_cols.iter().cloned());
    h.extend(mac_cols.iter().cloned());
    h.push("status".into());
    let mut line = h.join(",");
    line.push('\n');
    line
}

/// Deterministic number text: shortest round-trip decimal; NaN → empty; ±∞ → `inf`/`-inf`.
pub fn format_sweep_f64(v: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, v);
    s
}

fn push_f64(s: &mut String, v: f64) {
    if v.is_nan() {
        return;
    }
    // `{}` on f64 is the shortest string that parses back to the same value.
    write!(s, "{v}").expect("writing to a String cannot fail");
}

fn format_row(
    text: &mut String,
    idx: &[usize],
    point_text: &[String],
    values: &[f64],
    status: Option<&str>,
) {
    for &i in idx {
        text.push_str(&point_text[i]);
        text.push(',');
    }
    for &v in values {
        push_f64(text, v);
        text.push(',');
    }
    match status {
        None => text.push_str("ok"),
        Some(msg) => push_csv_field(text, msg),
    }
    text.push('\n');
}

/// A CSV field: one line, quoted when it holds a comma or a quote.
fn push_csv_field(text: &mut String, msg: &str) {
    let one_line = msg.replace(['\n', '\r'], " ");
    if one_line.contains([',', '"']) {
        text.push('"');
        text.push_str(&one_line.replace('"', "\"\""));
        text.push('"');
    } else {
        text.push_str(&one_line);
    }
}

/// Opens the CSV for appending. Without `resume` (or without a file) it starts afresh
/// with the header. With `resume` it checks the header and every row's starts against
/// the candidates `start..`, drops a truncated last line, and returns the rows kept.
fn open_csv(
    path: &Path,
    header: &str,
    resume: bool,
    grid: &Grid,
    start: u64,
    end: u64,
    point_text: &[String],
) -> Result<(File, u64)> {
    let io = |e| Error::io(path, e);
    if !(resume && path.exists()) {
        let mut f = File::create(path).map_err(io)?;
        f.write_all(header.as_bytes())
            .and_then(|()| f.flush())
            .map_err(io)?;
        return Ok((f, 0));
    }
    let mut f = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(io)?;
    let mut content = String::new();
    f.read_to_string(&mut content).map_err(io)?;
    let bad = |line: usize, reason: String| Error::SweepFile {
        path: path.to_path_buf(),
        line,
        reason,
    };
    if !content.starts_with(header) {
        if header.starts_with(&content) {
            // Cut inside the header: start afresh.
            f.set_len(0).map_err(io)?;
            f.seek(SeekFrom::Start(0)).map_err(io)?;
            f.write_all(header.as_bytes()).map_err(io)?;
            return Ok((f, 0));
        }
        let found = content.lines().next().unwrap_or("");
        return Err(bad(
            1,
            format!(
                "header `{found}` differs from this sweep's `{}`; cannot resume",
                header.trim_end()
            ),
        ));
    }
    let keep = content.rfind('\n').map_or(0, |p| p + 1);
    let body = &content[header.len()..keep];
    let rows = match check_candidate_rows(grid, point_text, start, end - start, body) {
        Ok(rows) => rows,
        Err(RowMismatch::TooMany { row }) => {
            return Err(bad(
                row + 2,
                format!(
                    "more rows than the {} candidates of this sweep",
                    end - start
                ),
            ))
        }
        Err(RowMismatch::Other { row, expected, .. }) => {
            return Err(bad(
                row + 2,
                format!("row does not start with the expected candidate `{expected}`"),
            ))
        }
    };
    f.set_len(keep as u64).map_err(io)?;
    f.seek(SeekFrom::End(0)).map_err(io)?;
    Ok((f, rows))
}

/// Why a sweep file's rows are not the expected candidates ([`check_candidate_rows`]).
pub(crate) enum RowMismatch {
    /// Row `row` (0-based, after the header) is one more than the slice holds.
    TooMany { row: usize },
    /// Row `row` is not candidate `rank`, whose starts begin the line as `expected`.
    Other {
        row: usize,
        rank: u64,
        expected: String,
    },
}

/// Checks that the rows of `body` are the candidates `start, start + 1, …` of `grid`, in
/// order and at most `limit` of them: each line begins with the candidate's starts as
/// `point_text` gives them, each followed by a comma. Returns the number of rows.
pub(crate) fn check_candidate_rows(
    grid: &Grid,
    point_text: &[String],
    start: u64,
    limit: u64,
    body: &str,
) -> std::result::Result<u64, RowMismatch> {
    let mut idx = vec![0; grid.pairs()];
    let mut expected = String::new();
    let mut rows = 0u64;
    for (row, line) in body.lines().enumerate() {
        if rows >= limit {
            return Err(RowMismatch::TooMany { row });
        }
        let rank = start + rows;
        if row == 0 {
            grid.unrank(rank, &mut idx);
        } else {
            grid.advance(&mut idx);
        }
        expected.clear();
        for &i in &idx {
            expected.push_str(&point_text[i]);
            expected.push(',');
        }
        if !line.starts_with(&expected) {
            return Err(RowMismatch::Other {
                row,
                rank,
                expected,
            });
        }
        rows += 1;
    }
    Ok(rows)
}
