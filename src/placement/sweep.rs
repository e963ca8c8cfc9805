//! The exhaustive placement sweep engine: candidates in, rows out.
//!
//! Candidates are the layouts of a [`Grid`] of ranks `start..end` in lexicographic order.
//! They are evaluated in chunks; inside a chunk, rayon workers take contiguous blocks
//! (sized so that every thread has several per chunk), each worker with its own
//! [`Evaluator::Workspace`] (no allocation per candidate).
//!
//! An evaluator that warm-starts ([`Evaluator::warm_starts`]: each row depends on the
//! candidates evaluated before it, to rounding) is run in *chains*: the ranks
//! `[CHAIN·j, CHAIN·(j+1))` are evaluated in order with one workspace, after
//! [`Evaluator::restart`] and a silent evaluation of the chain's predecessor
//! `CHAIN·j − 1` (which seeds the warm start and serves the first MAC). Blocks then
//! start and end on multiples of [`CHAIN`] (and automatic chunks too); a block that
//! starts inside a chain (the first chunk of a shard or of a resumed run, or explicit
//! chunk sizes) first evaluates the chain's earlier members silently. Every row is
//! thereby a function of its rank alone: the output does not depend on the thread count,
//! the chunking, shards or resumption, bit for bit. Each chunk's rows are then handed
//! to a [`RowSink`] in rank order and the sink is told that the chunk is complete, so
//! what the sink receives is the same for any thread count, and a run stopped between
//! chunks (cancel flag) has handed over every finished row. The hand-over of a chunk runs
//! on the pool while the next chunk is evaluated (`rayon::join` of the two), so the
//! sink's serial work — taking the rows in, writing them — overlaps the evaluation
//! instead of leaving the pool waiting; on a pool of one thread they take turns.
//!
//! An evaluator with [`Evaluator::lanes`] > 1 (closed-loop criteria, run several at once)
//! gets a block's own candidates in groups of up to that many consecutive ranks through
//! [`Evaluator::evaluate_many`]; a group ends before each chain restart, and the silent
//! chain members and predecessors stay single evaluations at their places in the order.
//! Since `evaluate_many` equals evaluating its candidates one after another, the rows are
//! those of one-by-one evaluation, bit for bit. The silent evaluations go through
//! [`Evaluator::seed`], which only has to leave the warm start and the shapes that a full
//! evaluation would (the criteria evaluator skips the closed loop there).
//!
//! A row is the evaluator's columns, then (with [`SweepSpec::with_mac`]) one `mac_fk` per
//! sampled mode: the modal assurance criterion
//! `MAC(φ, ψ) = (φᵀψ)² / ((φᵀφ)(ψᵀψ))` of mode k with the neighbouring candidate one grid
//! step back along the last pair's start (NaN when that candidate is not on the grid or
//! failed). It is a function of the candidate alone (a worker recomputes the predecessor
//! of its first candidate), so resumed runs and shards reproduce it exactly. A failed
//! candidate has NaN values and its error message as status.
//!
//! [`SweepTable`] is the in-memory sink; the CSV file with resume lives in the output
//! layer.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use super::enumerate::Grid;
use super::evaluator::{is_frequency_column, mac, Evaluator};
use super::progress::Observer;
use super::table::SweepTable;
use crate::error::{Error, Param, Result};
use crate::model::{Layout, Study};

/// Most candidates evaluated by one worker in a row (the MAC of the first one costs one
/// extra evaluation of its predecessor).
const BLOCK: usize = 128;
/// Ranks per chain of a warm-starting evaluator (module docs); `BLOCK` is a multiple.
pub const CHAIN: usize = 64;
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

    /// The columns of a row of this sweep with `evaluator`: the evaluator's, then the
    /// `mac_fk` columns.
    ///
    /// Errors (`InvalidParameter`, parameter [`Param::Mac`]) if MAC is asked of an evaluator that does
    /// not sample mode shapes.
    pub fn columns<E: Evaluator>(&self, evaluator: &E) -> Result<SweepColumns> {
        let values = evaluator.columns();
        let modes = if self.mac { evaluator.shape_modes() } else { 0 };
        let shape_points = if modes > 0 {
            evaluator.shape_points()
        } else {
            0
        };
        if self.mac && (modes == 0 || shape_points == 0) {
            return Err(Error::param(
                Param::Mac,
                "this evaluator does not sample mode shapes",
            ));
        }
        let mac: Vec<String> = values
            .iter()
            .filter(|c| is_frequency_column(c))
            .take(modes)
            .map(|c| format!("mac_{}", c.trim_end_matches("_hz")))
            .collect();
        assert_eq!(mac.len(), modes, "shape modes exceed frequency columns");
        Ok(SweepColumns {
            values,
            mac,
            shape_points,
        })
    }
}

/// The columns of a sweep's rows ([`SweepSpec::columns`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepColumns {
    /// The evaluator's columns.
    pub values: Vec<String>,
    /// The `mac_fk` columns (empty without MAC).
    pub mac: Vec<String>,
    /// Points per sampled mode shape (0 without MAC).
    pub shape_points: usize,
}

impl SweepColumns {
    /// The evaluator's reference values by column name (`sweep.json`'s `baseline`): the
    /// columns for which `evaluator.baseline()` has a value.
    pub fn baseline<E: Evaluator>(&self, evaluator: &E) -> BTreeMap<String, f64> {
        self.values
            .iter()
            .zip(evaluator.baseline())
            .filter_map(|(c, b)| b.map(|b| (c.clone(), b)))
            .collect()
    }

    /// Number of values in a row (evaluator columns + MAC columns).
    pub fn len(&self) -> usize {
        self.values.len() + self.mac.len()
    }

    /// True when a row has no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One row of a sweep as the engine hands it to a [`RowSink`].
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    /// Rank of the candidate in the grid's lexicographic order.
    pub rank: u64,
    /// Grid indices of the pair starts (see [`Grid`]).
    pub idx: &'a [usize],
    /// Values in [`SweepColumns`] order; NaN where undefined.
    pub values: &'a [f64],
    /// `None`: ok; else the error message (or the evaluator's note).
    pub status: Option<&'a str>,
}

/// Where a sweep's rows go, in rank order.
pub trait RowSink {
    /// The next row (ranks increase by one from call to call within a run).
    fn accept(&mut self, row: Row<'_>) -> Result<()>;

    /// Every row handed over so far is complete (end of a chunk): make it durable.
    /// Defaults to doing nothing.
    fn flush(&mut self) -> Result<()> {
        Ok(())
    }
}

/// The in-memory sink: the [`SweepTable`] of a sweep over a grid, filled by
/// [`sweep_rows`].
#[derive(Debug, Clone)]
pub struct TableSink<'a> {
    grid: &'a Grid,
    table: SweepTable,
}

impl<'a> TableSink<'a> {
    /// An empty table with the header `a1_m … aP_m, <columns>, status`.
    pub fn new(grid: &'a Grid, columns: &SweepColumns) -> Self {
        let cols: Vec<String> = columns.values.iter().chain(&columns.mac).cloned().collect();
        let header = (1..=grid.pairs())
            .map(|i| format!("a{i}_m"))
            .chain(cols.iter().cloned())
            .chain(std::iter::once("status".to_string()))
            .collect();
        TableSink {
            grid,
            table: SweepTable {
                header,
                pairs: grid.pairs(),
                columns: cols,
                starts: Vec::new(),
                values: Vec::new(),
                status: Vec::new(),
            },
        }
    }

    /// Room for `rows` more rows, so that a table of known size grows without copies.
    pub fn reserve(&mut self, rows: usize) {
        let t = &mut self.table;
        t.starts.reserve(rows * t.pairs);
        t.values.reserve(rows * t.columns.len());
        t.status.reserve(rows);
    }

    /// The table of the rows received.
    pub fn into_table(self) -> SweepTable {
        self.table
    }
}

impl RowSink for TableSink<'_> {
    fn accept(&mut self, row: Row<'_>) -> Result<()> {
        let t = &mut self.table;
        assert_eq!(
            row.values.len(),
            t.columns.len(),
            "row length ≠ table columns"
        );
        t.starts
            .extend(row.idx.iter().map(|&i| self.grid.position(i)));
        t.values.extend_from_slice(row.values);
        t.status.push(
            row.status
                .map_or(Cow::Borrowed("ok"), |m| m.to_owned().into()),
        );
        Ok(())
    }
}

/// Evaluates the candidates of ranks `start..end` of `grid` with `evaluator` and hands
/// their rows to `sink` in rank order (see the module docs). `observer` sees the
/// candidates of the range (`done` already handled by the caller are counted as
/// finished, and skipped: evaluation begins at `start + done`).
///
/// Errors: those of the sink, or [`Error::Interrupted`] when `cancel` was set at a chunk
/// boundary (every finished row has been handed over and flushed).
#[allow(clippy::too_many_arguments)]
pub fn sweep_rows<E: Evaluator>(
    grid: &Grid,
    (start, end): (u64, u64),
    done: u64,
    spec: &SweepSpec,
    evaluator: &E,
    sink: &mut (dyn RowSink + Send),
    observer: &dyn Observer,
    cancel: Option<&AtomicBool>,
) -> Result<()> {
    let columns = spec.columns(evaluator)?;
    let n_eval = columns.values.len();
    let shape_modes = columns.mac.len();
    let shape_points = columns.shape_points;
    let n_cols = columns.len();
    let threads = rayon::current_num_threads();
    let total = end - start;
    let chained = evaluator.warm_starts();
    let chunk = if spec.chunk > 0 {
        spec.chunk
    } else {
        let c = (4 * BLOCK * threads).max((total / 100) as usize).min(16384);
        if chained {
            c.div_ceil(BLOCK) * BLOCK
        } else {
            c
        }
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
    // Chained: blocks of whole chains, on multiples of the block size.
    let block = if chained {
        block.div_ceil(CHAIN) * CHAIN
    } else {
        block
    };
    let engine = Engine {
        evaluator,
        grid,
        workers: &workers,
        chained,
        block,
        n_eval,
        shape_points,
        n_cols,
    };
    // Automatic chunks of a chained sweep end on multiples of the chunk size.
    let chunk_len = |next: u64| {
        let len = (end - next).min(chunk as u64) as usize;
        if chained && spec.chunk == 0 {
            len.min(chunk - (next % chunk as u64) as usize)
        } else {
            len
        }
    };
    // Two chunk buffers: while the pool evaluates a chunk into one, the rows of the chunk
    // before, in the other, are handed to the sink on the pool as well (`rayon::join`),
    // so that the sink's serial part (taking the rows in, writing the file) does not
    // leave the other threads waiting. A pool of one thread does the two one after the
    // other, as without the overlap.
    let mut buffers = [
        ChunkBuffer::new(chunk, n_cols),
        ChunkBuffer::new(chunk, n_cols),
    ];
    let mut idx = vec![0; grid.pairs()];
    // The chunk evaluated into `buffers[0]` and not yet handed over: (first rank, length).
    let mut pending: Option<(u64, usize)> = None;

    observer.start(total, done);
    let mut next = start + done;
    loop {
        let cancelled = cancel.is_some_and(|c| c.load(Ordering::SeqCst));
        let upcoming = (!cancelled && next < end).then(|| (next, chunk_len(next)));
        if pending.is_none() && upcoming.is_none() {
            if next < end {
                // Cancelled: every evaluated row is handed over by now.
                sink.flush()?;
                observer.finish();
                return Err(Error::Interrupted);
            }
            break;
        }
        let [ready, fresh] = &mut buffers;
        let handed = match (pending, upcoming) {
            (None, Some((first, len))) => {
                engine.evaluate(first, len, fresh);
                Ok(())
            }
            (Some((p, m)), Some((first, len))) => {
                let sink = &mut *sink;
                rayon::join(
                    || engine.evaluate(first, len, fresh),
                    || hand_over(grid, p, m, ready, n_cols, &mut idx, sink),
                )
                .1
            }
            (Some((p, m)), None) => hand_over(grid, p, m, ready, n_cols, &mut idx, sink),
            (None, None) => unreachable!("handled above"),
        };
        if let Err(e) = handed {
            observer.finish();
            return Err(e);
        }
        if let Some((_, m)) = pending {
            observer.advance(m as u64);
        }
        buffers.swap(0, 1);
        pending = upcoming;
        if let Some((_, len)) = upcoming {
            next += len as u64;
        }
    }
    observer.finish();
    Ok(())
}

/// A chunk's rows as evaluated: values (`n_cols` a row), statuses, and the blocks the
/// chunk was cut into.
struct ChunkBuffer {
    values: Vec<f64>,
    status: Vec<Option<String>>,
    blocks: Vec<(u64, usize)>,
}

impl ChunkBuffer {
    fn new(chunk: usize, n_cols: usize) -> Self {
        ChunkBuffer {
            values: vec![0.0; chunk * n_cols],
            status: vec![None; chunk],
            blocks: Vec::new(),
        }
    }
}

/// What evaluating a chunk needs, shared by the pool's threads.
struct Engine<'a, E: Evaluator> {
    evaluator: &'a E,
    grid: &'a Grid,
    workers: &'a [Mutex<Worker<E::Workspace>>],
    chained: bool,
    block: usize,
    n_eval: usize,
    shape_points: usize,
    n_cols: usize,
}

impl<E: Evaluator> Engine<'_, E> {
    /// Evaluates the `len` candidates from rank `first` into `buf`: the chunk is cut
    /// into blocks (at the multiples of the block size when chained, else every block
    /// size candidates), which the pool's threads take, each with its own worker.
    fn evaluate(&self, first: u64, len: usize, buf: &mut ChunkBuffer) {
        let (block, n_cols) = (self.block as u64, self.n_cols);
        buf.blocks.clear();
        let mut at = first;
        while at < first + len as u64 {
            let stop = if self.chained {
                (at / block + 1) * block
            } else {
                at + block
            };
            let stop = stop.min(first + len as u64);
            buf.blocks.push((at, (stop - at) as usize));
            at = stop;
        }
        let mut parts = Vec::with_capacity(buf.blocks.len());
        let (mut v_rest, mut s_rest) = (&mut buf.values[..len * n_cols], &mut buf.status[..len]);
        for &(first, n) in &buf.blocks {
            let (v, vr) = v_rest.split_at_mut(n * n_cols);
            let (st, sr) = s_rest.split_at_mut(n);
            parts.push((first, v, st));
            (v_rest, s_rest) = (vr, sr);
        }
        parts.into_par_iter().for_each(|(first, v, s)| {
            let w = rayon::current_thread_index().unwrap_or(0) % self.workers.len();
            let mut worker = self.workers[w].lock().unwrap_or_else(|p| p.into_inner());
            worker.run_block(
                self.evaluator,
                self.grid,
                first,
                self.n_eval,
                self.shape_points,
                v,
                s,
            );
        });
    }
}

/// Hands the `len` rows from rank `first` in `buf` to `sink`, in rank order, and marks
/// the chunk's end (`flush`). `idx` is scratch for the grid indices.
fn hand_over(
    grid: &Grid,
    first: u64,
    len: usize,
    buf: &ChunkBuffer,
    n_cols: usize,
    idx: &mut [usize],
    sink: &mut (dyn RowSink + Send),
) -> Result<()> {
    grid.unrank(first, idx);
    for (r, st) in buf.status[..len].iter().enumerate() {
        if r > 0 {
            grid.advance(idx);
        }
        sink.accept(Row {
            rank: first + r as u64,
            idx,
            values: &buf.values[r * n_cols..(r + 1) * n_cols],
            status: st.as_deref(),
        })?;
    }
    sink.flush()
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
    group: Group,
}

/// The pending group of consecutive candidates of a block, evaluated together by
/// [`Evaluator::evaluate_many`] (up to [`Evaluator::lanes`] of them).
struct Group {
    /// Members pending.
    len: usize,
    layouts: Vec<Layout>,
    /// Each member's values (`n_eval` apiece) and shapes (`shape_len` apiece).
    values: Vec<f64>,
    shapes: Vec<f64>,
    out: Vec<Result<Option<String>>>,
    /// Each member's row in the block.
    rows: Vec<usize>,
    /// Member 0: whether the MAC of its row has a valid predecessor in `prev_shape`
    /// (the one-by-one path's `prev_ok` before it); member j > 0: whether member j − 1 is
    /// its grid neighbour.
    linked: Vec<bool>,
}

impl<W> Worker<W> {
    fn new<E: Evaluator<Workspace = W>>(e: &E, pairs: usize, shape_len: usize) -> Self {
        let n_eval = e.columns().len();
        let lanes = e.lanes().max(1);
        Worker {
            ws: e.workspace(),
            idx: vec![0; pairs],
            starts: vec![0.0; pairs],
            layout: Layout::new(vec![0.0; pairs]),
            scratch: vec![0.0; n_eval],
            prev_shape: vec![0.0; shape_len],
            shape: vec![0.0; shape_len],
            group: Group {
                len: 0,
                layouts: (0..lanes).map(|_| Layout::new(vec![0.0; pairs])).collect(),
                values: vec![0.0; lanes * n_eval],
                shapes: vec![0.0; lanes * shape_len],
                out: (0..lanes).map(|_| Ok(None)).collect(),
                rows: vec![0; lanes],
                linked: vec![false; lanes],
            },
        }
    }

    /// Evaluates the candidates of ranks `first ..` into `values` (rows of
    /// `n_eval + modes` values) and `status` (one per candidate). For a warm-starting
    /// evaluator, from the start of `first`'s chain (module docs).
    ///
    /// The block's own candidates go to the evaluator in groups of up to
    /// [`Evaluator::lanes`] consecutive ranks ([`Evaluator::evaluate_many`]); a group is
    /// cut before every restart and predecessor evaluation, so the evaluator's workspace
    /// sees the same sequence of calls as when each candidate is evaluated alone.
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
        let chained = e.warm_starts();
        let lanes = self.group.layouts.len();
        let begin = if chained {
            first - first % CHAIN as u64
        } else {
            first
        };
        let silent = (first - begin) as usize;
        grid.unrank(begin, &mut self.idx);
        let mut prev_ok = false;
        for i in 0..silent + n {
            let rank = begin + i as u64;
            // Whether the previous candidate is the neighbour: only the last index moved by 1.
            let mut adjacent = false;
            if i > 0 {
                let was = self.idx[last];
                grid.advance(&mut self.idx);
                adjacent = self.idx[last] == was + 1;
            }
            let restart = chained && rank % CHAIN as u64 == 0;
            if self.group.len == lanes || (self.group.len > 0 && restart) {
                prev_ok = self.flush(e, n_eval, points, values, status);
            }
            prev_ok &= adjacent;
            if restart {
                e.restart(&mut self.ws);
                prev_ok = self.predecessor(e, grid, rank, modes > 0, true);
            } else if i == 0 {
                prev_ok = modes > 0 && self.predecessor(e, grid, rank, true, false);
            }
            grid.starts(&self.idx, &mut self.starts);
            if i < silent {
                // Earlier member of the chain: its row belongs to another block.
                self.layout.set_starts(&self.starts);
                let shapes: &mut [f64] = if modes > 0 { &mut self.shape } else { &mut [] };
                prev_ok = e
                    .seed(&mut self.ws, &self.layout, &mut self.scratch, shapes)
                    .is_ok();
                std::mem::swap(&mut self.shape, &mut self.prev_shape);
                continue;
            }
            let g = &mut self.group;
            let j = g.len;
            g.layouts[j].set_starts(&self.starts);
            g.rows[j] = i - silent;
            g.linked[j] = if j == 0 { prev_ok } else { adjacent };
            g.len += 1;
        }
        if self.group.len > 0 {
            self.flush(e, n_eval, points, values, status);
        }
    }

    /// Evaluates the pending group and writes its rows (values, MAC against the previous
    /// candidate, status); returns whether its last member succeeded, its shapes now in
    /// `prev_shape` (the next candidate's `prev_ok` before the neighbour test).
    fn flush<E: Evaluator<Workspace = W>>(
        &mut self,
        e: &E,
        n_eval: usize,
        points: usize,
        values: &mut [f64],
        status: &mut [Option<String>],
    ) -> bool {
        let g = &mut self.group;
        let n = std::mem::take(&mut g.len);
        let n_cols = values.len() / status.len();
        let len = self.prev_shape.len();
        let with_shapes = n_cols > n_eval;
        let shapes: &mut [f64] = if with_shapes {
            &mut g.shapes[..n * len]
        } else {
            &mut []
        };
        // The rows' current values go in, as when a row is evaluated in place.
        for (j, &r) in g.rows[..n].iter().enumerate() {
            g.values[j * n_eval..(j + 1) * n_eval]
                .copy_from_slice(&values[r * n_cols..r * n_cols + n_eval]);
        }
        e.evaluate_many(
            &mut self.ws,
            &g.layouts[..n],
            &mut g.values[..n * n_eval],
            shapes,
            &mut g.out[..n],
        );
        let mut ok = false;
        for j in 0..n {
            let r = g.rows[j];
            let row = &mut values[r * n_cols..(r + 1) * n_cols];
            let linked = g.linked[j] && (j == 0 || ok);
            match std::mem::replace(&mut g.out[j], Ok(None)) {
                Ok(note) => {
                    status[r] = note;
                    let (vals, macs) = row.split_at_mut(n_eval);
                    vals.copy_from_slice(&g.values[j * n_eval..(j + 1) * n_eval]);
                    let cur = &g.shapes[j * len..(j + 1) * len];
                    let old = if j == 0 {
                        &self.prev_shape[..]
                    } else {
                        &g.shapes[(j - 1) * len..j * len]
                    };
                    for (k, m) in macs.iter_mut().enumerate() {
                        let span = k * points..(k + 1) * points;
                        *m = if linked {
                            mac(&cur[span.clone()], &old[span])
                        } else {
                            f64::NAN
                        };
                    }
                    ok = true;
                }
                Err(err) => {
                    row.fill(f64::NAN);
                    status[r] = Some(err.to_string());
                    ok = false;
                }
            }
        }
        if ok && with_shapes {
            self.prev_shape
                .copy_from_slice(&g.shapes[(n - 1) * len..n * len]);
        }
        ok
    }

    /// Evaluates the candidate of rank `rank − 1` (the current indices are those of
    /// `rank`) with its shapes into `prev_shape` when it is the grid neighbour (the last
    /// pair one step back) and `shapes`; with `always`, also when it is not (without
    /// shapes: a warm-start seed). True when the neighbour's shapes were sampled.
    fn predecessor<E: Evaluator<Workspace = W>>(
        &mut self,
        e: &E,
        grid: &Grid,
        rank: u64,
        shapes: bool,
        always: bool,
    ) -> bool {
        let last = grid.pairs() - 1;
        if rank == 0 {
            return false;
        }
        let i = self.idx[last];
        let neighbour = i > 0 && (last == 0 || i > self.idx[last - 1] + grid.separation());
        if neighbour {
            self.idx[last] -= 1;
            grid.starts(&self.idx, &mut self.starts);
            self.idx[last] += 1;
        } else if always {
            let mut idx = std::mem::take(&mut self.idx);
            grid.unrank(rank - 1, &mut idx);
            grid.starts(&idx, &mut self.starts);
            grid.unrank(rank, &mut idx);
            self.idx = idx;
        } else {
            return false;
        }
        self.layout.set_starts(&self.starts);
        let sample = shapes && neighbour;
        let out: &mut [f64] = if sample {
            &mut self.prev_shape
        } else {
            &mut []
        };
        let ok = e
            .seed(&mut self.ws, &self.layout, &mut self.scratch, out)
            .is_ok();
        ok && sample
    }
}
