//! The exhaustive placement sweep driver (SPEC §7, §8).
//!
//! Candidates are the layouts of a [`Grid`] in lexicographic order. They are evaluated in
//! chunks; inside a chunk, rayon workers take contiguous blocks (sized so that every thread
//! has several per chunk), each worker with its own [`Evaluator::Workspace`] (no
//! allocation per candidate), and format the blocks' CSV rows themselves; the main thread
//! only writes the chunk's blocks in candidate order and flushes, so the CSV is
//! byte-identical for any thread count, and a run stopped (cancel flag, crash) keeps every
//! finished row.
//!
//! Files (in `out_dir`):
//! - `sweep.csv`: `a1_m … aP_m, <evaluator columns>, [mac_f1 … mac_fm,] status`. Numbers
//!   use Rust's shortest round-trip formatting (deterministic, lossless); a failed
//!   candidate has empty values and its error as status.
//! - `sweep.json`: the [`SweepReport`].
//! - a shard `K/N` writes `sweep.shard-K-of-N.csv` and `.json` instead; [`merge_shards`]
//!   (in `merge.rs`) joins them into the file the unsharded run writes.
//!
//! Mode identity: with [`SweepSpec::with_mac`], the evaluator also samples the mode shapes,
//! and each row gets `mac_fk`, the MAC of mode k with the neighbouring candidate one grid
//! step back along the last pair's start (empty when that candidate is not on the grid or
//! failed). It is a function of the candidate alone (a worker recomputes the predecessor of
//! its first candidate), so resume and shards reproduce it exactly.
//!
//! [`merge_shards`]: super::merge_shards

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{IsTerminal, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;

use super::evaluator::{mac, Evaluator};
use super::enumerate::Grid;
use super::report::{GridInfo, ReportContext, ShardInfo, SweepReport, SweepTable, Timing};
use crate::error::{Error, Result};
use crate::model::{Layout, Study};

/// Most candidates evaluated by one worker in a row (the MAC of the first one costs one
/// extra evaluation of its predecessor).
const BLOCK: usize = 128;
/// Fewest candidates per block: the block size is `chunk / (8 · threads)` within
/// `MIN_BLOCK ..= BLOCK`, so that a chunk splits into enough blocks to keep every thread
/// busy to its end (small sweeps included) while the MAC overhead stays ≤ 1/16.
const MIN_BLOCK: usize = 16;

/// What to sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// Number of pairs P.
    pub pairs: usize,
    /// Grid step Δx (m).
    pub step: f64,
    /// Sample mode shapes and write `mac_fk` columns.
    pub mac: bool,
    /// Candidates per chunk (flush and cancel granularity); 0 = automatic.
    pub chunk: usize,
}

impl SweepSpec {
    /// A sweep of `pairs` pairs at step `step` (m), without MAC, automatic chunks.
    pub fn new(pairs: usize, step: f64) -> Self {
        SweepSpec {
            pairs,
            step,
            mac: false,
            chunk: 0,
        }
    }

    /// Samples mode shapes and writes `mac_fk` columns. Defaults to false.
    pub fn with_mac(mut self, mac: bool) -> Self {
        self.mac = mac;
        self
    }

    /// Candidates per chunk (≥ 1), the flush and cancel granularity. Defaults to
    /// automatic (`max(4·BLOCK·threads, count/100)`, at most 16384).
    pub fn with_chunk(mut self, chunk: usize) -> Self {
        self.chunk = chunk;
        self
    }

    /// The grid of this sweep on the study's arm (with the study's `min_gap`).
    pub fn grid(&self, study: &Study) -> Result<Grid> {
        Grid::new(&study.arm, self.step, self.pairs, study.min_gap)
    }
}

/// How to run a sweep.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions<'a> {
    /// Output folder (created if missing).
    pub out_dir: PathBuf,
    /// Continue an existing CSV: keep its complete rows, evaluate the rest.
    pub resume: bool,
    /// Only the K-th (1-based) of N contiguous slices of the candidates.
    pub shard: Option<(usize, usize)>,
    /// Show a progress bar on stderr (only drawn when stderr is a terminal).
    pub progress: bool,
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

/// The rank range `[start, end)` of shard `k` (1-based) of `n` over `count` candidates:
/// `start = ⌊(k−1)·count/n⌋`, `end = ⌊k·count/n⌋`.
pub fn shard_range(count: u64, shard: Option<(usize, usize)>) -> Result<(u64, u64)> {
    match shard {
        None => Ok((0, count)),
        Some((k, n)) => {
            if n == 0 || k == 0 || k > n {
                return Err(Error::invalid(
                    "--shard",
                    format!("shard {k}/{n}: need 1 ≤ K ≤ N"),
                ));
            }
            let at = |j: usize| ((j as u128 * count as u128) / n as u128) as u64;
            Ok((at(k - 1), at(k)))
        }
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
    let eval_cols = evaluator.columns();
    let n_eval = eval_cols.len();
    let shape_modes = if spec.mac { evaluator.shape_modes() } else { 0 };
    let shape_points = if shape_modes > 0 {
        evaluator.shape_points()
    } else {
        0
    };
    if spec.mac && (shape_modes == 0 || shape_points == 0) {
        return Err(Error::invalid(
            "--mac",
            "this evaluator does not sample mode shapes",
        ));
    }
    let mac_cols: Vec<String> = eval_cols
        .iter()
        .filter(|c| super::evaluator::is_frequency_column(c))
        .take(shape_modes)
        .map(|c| format!("mac_{}", c.trim_end_matches("_hz")))
        .collect();
    assert_eq!(
        mac_cols.len(),
        shape_modes,
        "shape modes exceed frequency columns"
    );
    let header = header_line(grid.pairs(), &eval_cols, &mac_cols);
    let n_cols = n_eval + shape_modes;

    std::fs::create_dir_all(&opts.out_dir).map_err(|e| Error::io(&opts.out_dir, e))?;
    let stem = sweep_stem(opts.shard);
    let csv_path = opts.out_dir.join(format!("{stem}.csv"));
    let json_path = opts.out_dir.join(format!("{stem}.json"));
    let point_text: Vec<String> = (0..grid.points())
        .map(|i| format_f64(grid.position(i)))
        .collect();

    let (mut file, done) = open_csv(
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
    let chunk = if spec.chunk > 0 {
        spec.chunk
    } else {
        (4 * BLOCK * threads).max((total / 100) as usize).min(16384)
    };

    let workers: Vec<Mutex<Worker<E::Workspace>>> = (0..threads)
        .map(|_| {
            Mutex::new(Worker::new(
                evaluator,
                grid.pairs(),
                shape_modes * shape_points,
            ))
        })
        .collect();
    let block = (chunk / (8 * threads)).clamp(MIN_BLOCK, BLOCK);
    let mut values = vec![0.0; chunk * n_cols];
    let mut status: Vec<Option<String>> = vec![None; chunk];
    // CSV text of each block, formatted by the worker that evaluated it.
    let mut texts = vec![String::new(); chunk.div_ceil(block)];

    let bar = progress_bar(opts.progress, total, done);
    let t0 = Instant::now();
    let mut next = start + done;
    while next < end {
        if opts.cancel.is_some_and(|c| c.load(Ordering::SeqCst)) {
            file.sync_data().map_err(|e| Error::io(&csv_path, e))?;
            if let Some(b) = &bar {
                b.abandon();
            }
            return Err(Error::Interrupted);
        }
        let len = (end - next).min(chunk as u64) as usize;
        let vals = &mut values[..len * n_cols];
        let stat = &mut status[..len];
        let n_blocks = len.div_ceil(block);
        vals.par_chunks_mut(block * n_cols)
            .zip(stat.par_chunks_mut(block))
            .zip(texts[..n_blocks].par_iter_mut())
            .enumerate()
            .for_each(|(b, ((v, s), text))| {
                let w = rayon::current_thread_index().unwrap_or(0) % workers.len();
                let mut worker = workers[w].lock().unwrap_or_else(|p| p.into_inner());
                let first = next + (b * block) as u64;
                worker.run_block(evaluator, &grid, first, n_eval, shape_points, v, s);
                text.clear();
                worker.format_block(&grid, first, &point_text, v, s, text);
            });
        for text in &texts[..n_blocks] {
            file.write_all(text.as_bytes())
                .map_err(|e| Error::io(&csv_path, e))?;
        }
        file.flush().map_err(|e| Error::io(&csv_path, e))?;
        next += len as u64;
        if let Some(b) = &bar {
            b.inc(len as u64);
        }
    }
    file.sync_data().map_err(|e| Error::io(&csv_path, e))?;
    drop(file);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let wall = t0.elapsed().as_secs_f64();
    let evaluated = total - done;
    let timing = Timing {
        wall_s: wall,
        evaluated,
        resumed_rows: done,
        layouts_per_s: if wall > 0.0 {
            evaluated as f64 / wall
        } else {
            0.0
        },
        threads,
    };
    let baseline: BTreeMap<String, f64> = eval_cols
        .iter()
        .zip(evaluator.baseline())
        .filter_map(|(c, b)| b.map(|b| (c.clone(), b)))
        .collect();
    let ctx = ReportContext {
        study: study.name.clone(),
        grid: GridInfo::new(&grid, study.min_gap),
        baseline,
        shape_points,
        timing: Some(timing),
        shard: opts.shard.map(|(k, n)| ShardInfo { k, n, start, end }),
    };
    let table = SweepTable::read(&csv_path)?;
    let report = SweepReport::from_table(&table, ctx)?;
    report.write(&json_path)?;
    Ok(SweepSummary {
        report,
        csv_path,
        json_path,
        table,
    })
}

/// One worker's state: its workspace and buffers, reused for every candidate.
struct Worker<W> {
    ws: W,
    idx: Vec<usize>,
    starts: Vec<f64>,
    layout: Layout,
    scratch: Vec<f64>,
    prev_shape: Vec<f64>,
    shape: Vec<f64>,
}

impl<W> Worker<W> {
    fn new<E: Evaluator<Workspace = W>>(e: &E, pairs: usize, shape_len: usize) -> Self {
        Worker {
            ws: e.workspace(),
            idx: vec![0; pairs],
            starts: vec![0.0; pairs],
            layout: Layout::new(vec![0.0; pairs]),
            scratch: vec![0.0; e.columns().len()],
            prev_shape: vec![0.0; shape_len],
            shape: vec![0.0; shape_len],
        }
    }

    /// The CSV rows of the candidates of ranks `first ..` (values and status as left by
    /// [`Worker::run_block`]) appended to `text`.
    fn format_block(
        &mut self,
        grid: &Grid,
        first: u64,
        point_text: &[String],
        values: &[f64],
        status: &[Option<String>],
        text: &mut String,
    ) {
        let n_cols = values.len() / status.len();
        grid.unrank(first, &mut self.idx);
        for (r, st) in status.iter().enumerate() {
            if r > 0 {
                grid.advance(&mut self.idx);
            }
            format_row(
                text,
                &self.idx,
                point_text,
                &values[r * n_cols..(r + 1) * n_cols],
                st,
            );
        }
    }

    /// Evaluates the candidates of ranks `first ..` into `values` (rows of
    /// `n_eval + modes` values) and `status` (one per candidate).
    #[allow(clippy::too_many_arguments)]
    fn run_block<E: Evaluator<Workspace = W>>(
        &mut self,
        e: &E,
        grid: &Grid,
        first: u64,
        n_eval: usize,
        points: usize,
        values: &mut [f64],
        status: &mut [Option<String>],
    ) {
        let n = status.len();
        let n_cols = values.len() / n;
        let modes = n_cols - n_eval;
        let last = grid.pairs() - 1;
        // Predecessor's shapes for the first candidate's MAC.
        grid.unrank(first, &mut self.idx);
        let mut prev_ok = false;
        if modes > 0 && self.idx[last] > 0 && first > 0 {
            let i = self.idx[last];
            let neighbour = last == 0 || i > self.idx[last - 1] + grid.separation();
            if neighbour {
                self.idx[last] -= 1;
                grid.starts(&self.idx, &mut self.starts);
                self.layout.set_starts(&self.starts);
                prev_ok = e
                    .evaluate(
                        &mut self.ws,
                        &self.layout,
                        &mut self.scratch,
                        &mut self.prev_shape,
                    )
                    .is_ok();
                self.idx[last] += 1;
            }
        }
        for r in 0..n {
            if r > 0 {
                let was = self.idx[last];
                grid.advance(&mut self.idx);
                // The previous candidate is the neighbour iff only the last index moved by 1.
                prev_ok &= self.idx[last] == was + 1;
            }
            grid.starts(&self.idx, &mut self.starts);
            self.layout.set_starts(&self.starts);
            let row = &mut values[r * n_cols..(r + 1) * n_cols];
            let (vals, macs) = row.split_at_mut(n_eval);
            let shapes: &mut [f64] = &mut self.shape;
            match e.evaluate(&mut self.ws, &self.layout, vals, shapes) {
                Ok(()) => {
                    status[r] = None;
                    for (k, m) in macs.iter_mut().enumerate() {
                        let cur = &self.shape[k * points..(k + 1) * points];
                        let old = &self.prev_shape[k * points..(k + 1) * points];
                        *m = if prev_ok { mac(cur, old) } else { f64::NAN };
                    }
                    std::mem::swap(&mut self.shape, &mut self.prev_shape);
                    prev_ok = true;
                }
                Err(err) => {
                    row.fill(f64::NAN);
                    status[r] = Some(err.to_string());
                    prev_ok = false;
                }
            }
        }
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
pub fn format_f64(v: f64) -> String {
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
    status: &Option<String>,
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

fn progress_bar(enabled: bool, total: u64, done: u64) -> Option<indicatif::ProgressBar> {
    if !enabled || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(total),
        indicatif::ProgressDrawTarget::stderr(),
    );
    let style = indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} layouts  {per_sec}  ETA {eta}",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_position(done);
    bar.reset_eta();
    Some(bar)
}
