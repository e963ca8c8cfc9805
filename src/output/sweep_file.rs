//! The sweep file: the rows of the sweep engine ([`sweep_rows`]) written to a CSV that a
//! later run can resume, with its JSON summary.
//!
//! The engine hands rows over in candidate order and marks the end of every chunk; the
//! CSV sink formats the chunk's rows in parallel, writes them in order and flushes at each
//! chunk end, so the CSV is byte-identical for any thread count, and a run stopped (cancel
//! flag, crash) keeps every finished row.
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

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use rayon::prelude::*;

use super::background_sync::BackgroundSync;
use super::commit_queue::{with_queue, CommitQueue};
use super::sweep_report::{GridInfo, ReportContext, ShardInfo, SweepReport, Timing};
use crate::error::{Error, Result};
use crate::model::Study;
use crate::placement::{
    shard_range, sweep_rows, Evaluator, Grid, Observer, Row, RowSink, Silent, SweepSpec,
    SweepTable, TableSink,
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
    /// Where the summary is put in place (after the CSV's last sync): the caller's queue,
    /// whose `finish` then waits for it, so that the syncs overlap the caller's next work
    /// (the plots); `None`: a queue of the call's own, finished before it returns.
    pub commits: Option<&'a CommitQueue>,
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
    with_queue(opts.commits, &opts.out_dir, |commits| {
        sweep_into(study, spec, evaluator, opts, commits)
    })
}

/// [`run_sweep`] with the summary put in place through `commits`.
fn sweep_into<E: Evaluator>(
    study: &Study,
    spec: &SweepSpec,
    evaluator: &E,
    opts: &SweepOptions<'_>,
    commits: &CommitQueue,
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

    // Rows become durable chunk by chunk while the sweep goes on (module docs).
    let sync = BackgroundSync::new(&file).map_err(|e| Error::io(&csv_path, e))?;
    let threads = rayon::current_num_threads();
    let total = end - start;
    // A fresh run keeps its rows in memory as well (the values the CSV's round-trip text
    // parses back to), so the summary needs no second pass over the file.
    let mut sink = CsvSink {
        file,
        sync,
        unsynced: (0, Instant::now()),
        path: &csv_path,
        point_text: &point_text,
        pairs: grid.pairs(),
        n_cols: columns.len(),
        idx: Vec::new(),
        values: Vec::new(),
        status: Vec::new(),
        table: (done == 0).then(|| {
            let mut t = TableSink::new(&grid, &columns);
            t.reserve(usize::try_from(total).unwrap_or(0));
            t
        }),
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
    // The CSV's own handle closes here; the sync thread keeps a second one.
    let CsvSink {
        sync, table: kept, ..
    } = sink;
    let finish = |sync: BackgroundSync| sync.finish().map_err(|e| Error::io(&csv_path, e));
    if let Err(e) = run {
        finish(sync)?;
        return Err(e);
    }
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
    // The last rows' sync runs on the sync thread while the summary is made, even on a
    // pool of one thread; the queue puts the summary in place once it is done.
    sync.request();
    commits.sync(sync, csv_path.clone());
    let table = match kept {
        Some(t) => t.into_table(),
        None => SweepTable::read(&csv_path)?,
    };
    summarise(table, ctx, csv_path, json_path, commits)
}

/// Summarises the rows of the sweep file `csv_path` (`table`) into `json_path`, put in
/// place by `commits`.
pub(super) fn summarise(
    table: SweepTable,
    ctx: ReportContext,
    csv_path: PathBuf,
    json_path: PathBuf,
    commits: &CommitQueue,
) -> Result<SweepSummary> {
    let report = SweepReport::from_table(&table, ctx)?;
    report.queue(commits, &json_path)?;
    Ok(SweepSummary {
        report,
        csv_path,
        json_path,
        table,
    })
}

/// The grid's pair-start positions as sweep cells (the `a*_m` fields of every row).
pub(super) fn point_text(grid: &Grid) -> Vec<String> {
    grid.positions().into_iter().map(format_sweep_f64).collect()
}

/// Bytes of rows after which a chunk end asks for a sync: each `fdatasync` also commits
/// the file system's journal (≈ 0.5 ms of kernel time here), so a sync every few chunks
/// of a fast sweep rather than every chunk.
const SYNC_BYTES: usize = 1 << 20;
/// Longest time between sync requests of a slow sweep (a closed-loop row is ≈ 150 bytes).
const SYNC_INTERVAL: std::time::Duration = std::time::Duration::from_secs(10);

/// Most rows one rayon task formats at a chunk end (a 2-pair row is about 110 bytes).
const FORMAT_BLOCK: usize = 1024;
/// Fewest rows per formatting task: a chunk splits into about four tasks per thread
/// within `MIN_FORMAT_BLOCK ..= FORMAT_BLOCK` rows.
const MIN_FORMAT_BLOCK: usize = 64;

/// The CSV sink: the rows of a chunk are kept as numbers and, at the chunk end, formatted
/// in parallel (blocks of rows on the rayon pool, joined in rank order), written and
/// flushed. The text is a function of the rows alone, so the file does not depend on the
/// thread count or the block size.
struct CsvSink<'a> {
    file: File,
    /// Asked to sync at the end of a chunk once [`SYNC_BYTES`] have been written since the
    /// last request, or [`SYNC_INTERVAL`] has passed.
    sync: BackgroundSync,
    /// Bytes written and time of the last sync request.
    unsynced: (usize, Instant),
    path: &'a Path,
    point_text: &'a [String],
    pairs: usize,
    n_cols: usize,
    idx: Vec<usize>,
    values: Vec<f64>,
    status: Vec<Option<String>>,
    table: Option<TableSink<'a>>,
}

impl CsvSink<'_> {
    /// The text of the buffered rows `r0..r1`.
    fn format_rows(&self, r0: usize, r1: usize) -> Vec<u8> {
        let (p, c) = (self.pairs, self.n_cols);
        let mut text = Vec::with_capacity((r1 - r0) * (8 * p + 20 * c + 4));
        for r in r0..r1 {
            format_row(
                &mut text,
                &self.idx[r * p..(r + 1) * p],
                self.point_text,
                &self.values[r * c..(r + 1) * c],
                self.status[r].as_deref(),
            );
        }
        text
    }
}

impl RowSink for CsvSink<'_> {
    fn accept(&mut self, row: Row<'_>) -> Result<()> {
        assert_eq!(row.idx.len(), self.pairs, "row starts ≠ pairs");
        assert_eq!(row.values.len(), self.n_cols, "row length ≠ columns");
        self.idx.extend_from_slice(row.idx);
        self.values.extend_from_slice(row.values);
        self.status.push(row.status.map(str::to_owned));
        if let Some(t) = &mut self.table {
            // The status as the CSV holds it (one line).
            let line = row.status.map(|m| m.replace(['\n', '\r'], " "));
            t.accept(Row {
                status: line.as_deref(),
                ..row
            })?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        let rows = self.status.len();
        let block =
            (rows / (4 * rayon::current_num_threads())).clamp(MIN_FORMAT_BLOCK, FORMAT_BLOCK);
        let blocks: Vec<Vec<u8>> = (0..rows.div_ceil(block))
            .into_par_iter()
            .map(|b| self.format_rows(b * block, ((b + 1) * block).min(rows)))
            .collect();
        let io = |e| Error::io(self.path, e);
        for text in &blocks {
            self.file.write_all(text).map_err(io)?;
            self.unsynced.0 += text.len();
        }
        self.idx.clear();
        self.values.clear();
        self.status.clear();
        self.file.flush().map_err(io)?;
        if self.unsynced.0 >= SYNC_BYTES || self.unsynced.1.elapsed() >= SYNC_INTERVAL {
            self.sync.request();
            self.unsynced = (0, Instant::now());
        }
        Ok(())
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

/// Appends `v` as [`format_sweep_f64`] gives it: the text of `{}` on f64 (the shortest
/// decimal that parses back to the same value, in plain notation: `0.00004121107041763197`,
/// `100000000000000000000`, `1`, `-0`), built from the shortest digits of Ryū (the `ryu`
/// crate, several times faster than the formatter of `{}`) and laid out here without an
/// exponent. Both give the shortest round-trip digits, the ones nearest the exact value
/// when several are shortest; they differ only on an exact tie, a value exactly halfway
/// between two shortest candidates (e.g. 2⁻²⁵ = 2.98023223876953125e-8), where Ryū takes
/// the even last digit and `{}` the larger one: such a tie is detected exactly
/// ([`is_decimal`]) and the digit raised. The tests compare the two on millions of values.
fn push_f64(s: &mut String, v: f64) {
    let mut out = Vec::with_capacity(32);
    push_f64_bytes(&mut out, v);
    s.push_str(std::str::from_utf8(&out).expect("number text is ASCII"));
}

/// [`push_f64`] into bytes (the CSV sink's buffers).
fn push_f64_bytes(out: &mut Vec<u8>, v: f64) {
    if v.is_nan() {
        return;
    }
    if !v.is_finite() || v == 0.0 {
        // `inf`, `-inf`, `0`, `-0`.
        write!(out, "{v}").expect("writing to a Vec cannot fail");
        return;
    }
    let mut buf = ryu::Buffer::new();
    let text = buf.format_finite(v).as_bytes();
    // The common cases, `[-]i.f` (i ≠ 0 or f with leading zeros) and `[-]i.0`, are std's
    // text already (`[-]i` for the second) unless they are a tie: a tie needs
    // |v| = (D + ½)·10^q exactly, so v's odd binary mantissa has the exponent q − 1
    // ([`is_decimal`]); any other exponent rules it out.
    if !text.contains(&b'e') {
        let e = odd_exponent(v);
        if let Some(int) = text.strip_suffix(b".0") {
            let zeros = int.iter().rev().take_while(|&&b| b == b'0').count();
            if e != zeros as i32 - 1 {
                out.extend_from_slice(int);
                return;
            }
        } else if let Some(dot) = text.iter().position(|&b| b == b'.') {
            let frac = (text.len() - dot - 1) as i32;
            if e != -frac - 1 || text[text.len() - 1] % 2 == 1 {
                out.extend_from_slice(text);
                return;
            }
        }
    }
    push_f64_general(out, v, text);
}

/// The general layout of [`push_f64_bytes`]: Ryū's `text` of `v` in any form.
fn push_f64_general(out: &mut Vec<u8>, v: f64, text: &[u8]) {
    // Ryū's text: `[-]ddd[.ddd][e[-]x]`: the digits D (after dropping leading zeros,
    // `0.000…`, and trailing ones, `1.0`) with the decimal point after the first `point`
    // of them (`point` may be ≤ 0 or beyond D).
    let negative = text[0] == b'-';
    let mut digits = [0u8; 24];
    let (mut n, mut point, mut seen_point) = (0usize, 0i32, false);
    let mut at = usize::from(negative);
    while at < text.len() {
        match text[at] {
            b'.' => seen_point = true,
            b'e' => break,
            b'0' if n == 0 => {
                // A leading zero moves the point, it is not a digit of D.
                if seen_point {
                    point -= 1;
                }
            }
            d => {
                digits[n] = d;
                n += 1;
                if !seen_point {
                    point += 1;
                }
            }
        }
        at += 1;
    }
    if at < text.len() {
        // The exponent `e[-]x`.
        let (mut exp, mut sign) = (0i32, 1);
        for &b in &text[at + 1..] {
            if b == b'-' {
                sign = -1;
            } else {
                exp = 10 * exp + i32::from(b - b'0');
            }
        }
        point += sign * exp;
    }
    while digits[n - 1] == b'0' {
        n -= 1;
    }
    if digits[n - 1] % 2 == 0 && n < 18 {
        // A tie with the next candidate: |v| = (D + ½)·10^q exactly, q the place of
        // D's last digit.
        let d = digits[..n]
            .iter()
            .fold(0u64, |a, &b| 10 * a + u64::from(b - b'0'));
        if is_decimal(v.abs(), 10 * d + 5, point - n as i32 - 1) {
            digits[n - 1] += 1;
        }
    }
    let digits = &digits[..n];
    if negative {
        out.push(b'-');
    }
    if point <= 0 {
        out.extend_from_slice(b"0.");
        out.resize(out.len() + (-point) as usize, b'0');
        out.extend_from_slice(digits);
    } else if (point as usize) < n {
        let (a, b) = digits.split_at(point as usize);
        out.extend_from_slice(a);
        out.push(b'.');
        out.extend_from_slice(b);
    } else {
        out.extend_from_slice(digits);
        out.resize(out.len() + point as usize - n, b'0');
    }
}

/// True when `v` (finite, > 0) equals `n · 10^k` exactly, `n` odd. With `v = m · 2^e`,
/// `m` odd (a unique form): for `k ≥ 0`, `n · 10^k = (n · 5^k) · 2^k` with `n · 5^k` odd,
/// so `m = n · 5^k` and `e = k`; for `k < 0`, `n · 10^k = (n / 5^{−k}) · 2^k` is dyadic
/// only when `5^{−k}` divides `n`, and then `m = n / 5^{−k}`, `e = k`.
fn is_decimal(v: f64, n: u64, k: i32) -> bool {
    let (m, e) = odd_form(v);
    if e != k || n % 2 == 0 {
        return false;
    }
    // 5^27 > 2^62 > m and > every 18-digit n: larger powers cannot match.
    if k.unsigned_abs() > 26 {
        return false;
    }
    let p5 = 5u128.pow(k.unsigned_abs());
    if k >= 0 {
        u128::from(n) * p5 == u128::from(m)
    } else {
        u128::from(n) % p5 == 0 && u128::from(n) / p5 == u128::from(m)
    }
}

/// `(m, e)` with `|v| = m · 2^e`, `m` odd (`v` finite, ≠ 0).
fn odd_form(v: f64) -> (u64, i32) {
    let bits = v.to_bits() & !(1 << 63);
    let (frac, biased) = (bits & ((1 << 52) - 1), (bits >> 52) as i32);
    let (m, e) = if biased == 0 {
        (frac, -1074)
    } else {
        (frac | (1 << 52), biased - 1075)
    };
    let tz = m.trailing_zeros();
    (m >> tz, e + tz as i32)
}

/// The exponent of [`odd_form`].
fn odd_exponent(v: f64) -> i32 {
    odd_form(v).1
}

fn format_row(
    text: &mut Vec<u8>,
    idx: &[usize],
    point_text: &[String],
    values: &[f64],
    status: Option<&str>,
) {
    for &i in idx {
        text.extend_from_slice(point_text[i].as_bytes());
        text.push(b',');
    }
    for &v in values {
        push_f64_bytes(text, v);
        text.push(b',');
    }
    match status {
        None => text.extend_from_slice(b"ok"),
        Some(msg) => push_csv_field(text, msg),
    }
    text.push(b'\n');
}

/// A CSV field: one line, quoted when it holds a comma or a quote.
fn push_csv_field(text: &mut Vec<u8>, msg: &str) {
    let one_line = msg.replace(['\n', '\r'], " ");
    if one_line.contains([',', '"']) {
        text.push(b'"');
        text.extend_from_slice(one_line.replace('"', "\"\"").as_bytes());
        text.push(b'"');
    } else {
        text.extend_from_slice(one_line.as_bytes());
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `push_f64` against std's `{}` (the definition of the sweep number text), exactly.
    fn check(v: f64) {
        let mut s = String::new();
        push_f64(&mut s, v);
        let want = if v.is_nan() {
            String::new()
        } else {
            format!("{v}")
        };
        assert_eq!(s, want, "bits {:#018x}", v.to_bits());
    }

    #[test]
    fn push_f64_works() {
        // Every layout branch: point ≤ 0 (`0.0000…`), inside the digits, beyond them;
        // powers of ten and two (asymmetric rounding intervals), the extremes,
        // subnormals, signed zero, infinities, NaN.
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.3,
            4.121107041763197e-5,
            5.969127020024181,
            56.058879091724,
            1e-7,
            1e15,
            1e16,
            1e20,
            1e21,
            1e22,
            1e23,
            123456789012345680.0,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 3.0,
            5e-324,
            f64::EPSILON,
            // Exact ties (Ryū: ...312, ...182.2; `{}`: ...313, ...182.3).
            2.9802322387695312e-8,
            2127524128142182.2,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for v in special {
            check(v);
            check(-v);
        }
        for e in -330..=310 {
            for m in [1.0, 2.0, 5.0, 9.999999999999999, 1.2345678901234567] {
                check(m * 10f64.powi(e));
            }
        }
        for e in -1074..=1023 {
            check(2f64.powi(e));
        }
    }

    #[test]
    fn push_f64_random_works() {
        // Two million values: random bit patterns (every exponent) and random values of
        // the sweep's ranges (frequencies, ratios, MAC near 1, positions), against `{}`.
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            // xorshift64*
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            x.wrapping_mul(0x2545_f491_4f6c_dd1d)
        };
        for _ in 0..1_000_000 {
            check(f64::from_bits(next()));
            let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
            let scale = [1e-3, 1.0, 60.0, 1e3][(next() % 4) as usize];
            check(u * scale);
            check(1.0 - u * 1e-6);
            // 53-bit integers over small powers of two: exact decimals of 17–18 digits,
            // where the ties of `is_decimal` occur.
            check((next() >> 11) as f64 / (1u64 << (next() % 64)) as f64);
        }
    }
}
