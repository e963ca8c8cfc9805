//! The sweep driver's grouped path: an evaluator with `lanes() > 1` receives the block's
//! candidates in groups through `evaluate_many`, and every row (values, MAC, status) is
//! the one of the candidates evaluated one by one.
//!
//! - a warm-starting mock whose values record its whole call history since the last
//!   restart (so any change in the order of `restart`/`evaluate` calls shows) against rows
//!   computed here from the definition of a chain (restart, predecessor, members in
//!   order), for several lane counts, thread counts, chunkings and a range that starts
//!   inside a chain, with failing and noted candidates;
//! - the real `CriteriaEvaluator` (closed-loop criteria, `LOCKSTEP_LANES` lanes) against
//!   the same evaluator forced to one lane, on a study whose rows are ok, invalid and
//!   closed-loop failures.

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};

use sfm_place::config::{load_study, Overrides};
use sfm_place::model::{ControllerKind, Layout, Study};
use sfm_place::placement::{
    mac, sweep_rows, CriteriaEvaluator, Criterion, Evaluator, Grid, Silent, SweepSpec, TableSink,
    CHAIN, CLOSED_LOOP_FAILED_PREFIX, INVALID_PREFIX,
};
use sfm_place::sim::LOCKSTEP_LANES;
use sfm_place::{Error, Result};

const MODES: usize = 2;
const POINTS: usize = 5;

/// A synthetic evaluator. Chained (warm-starting): `f2 = acc`, the running
/// `acc ← acc/2 + s` over every evaluation since the last restart (`s = Σ (i+1) a_i`), and
/// `f3` = the number of those evaluations; unchained: functions of the layout alone.
/// Candidates with `round(s / 5 mm) mod 7 = 3` fail (after updating the warm start);
/// `mod 5 = 1` get a note.
struct Mock {
    lanes: usize,
    chained: bool,
    /// Largest group handed to `evaluate_many`.
    widest: AtomicUsize,
}

impl Mock {
    fn new(lanes: usize, chained: bool) -> Self {
        Mock {
            lanes,
            chained,
            widest: AtomicUsize::new(0),
        }
    }
}

#[derive(Default)]
struct MockWs {
    acc: f64,
    calls: u32,
    note: Option<String>,
}

fn s_of(a: &[f64]) -> f64 {
    a.iter().enumerate().map(|(i, x)| (i + 1) as f64 * x).sum()
}

/// `s` in 5 mm steps.
fn key(a: &[f64]) -> i64 {
    (s_of(a) * 200.0).round() as i64
}

fn mock_shape(a: &[f64], shapes: &mut [f64]) {
    let w = 1.0 + 3.0 * a[a.len() - 1];
    for k in 0..MODES {
        for j in 0..POINTS {
            shapes[k * POINTS + j] = (((k + 1) * (j + 1)) as f64 * w).sin() + 0.1 * k as f64;
        }
    }
}

impl Evaluator for Mock {
    type Workspace = MockWs;
    fn workspace(&self) -> MockWs {
        MockWs::default()
    }
    fn columns(&self) -> Vec<String> {
        vec!["f1_hz".into(), "f2_hz".into(), "f3_hz".into()]
    }
    fn shape_modes(&self) -> usize {
        MODES
    }
    fn shape_points(&self) -> usize {
        POINTS
    }
    fn note(&self, ws: &mut MockWs) -> Option<String> {
        ws.note.take()
    }
    fn warm_starts(&self) -> bool {
        self.chained
    }
    fn restart(&self, ws: &mut MockWs) {
        ws.acc = 0.0;
        ws.calls = 0;
    }
    fn lanes(&self) -> usize {
        self.lanes
    }
    /// One after another, as the provided method; records the group's size.
    fn evaluate_many(
        &self,
        ws: &mut MockWs,
        layouts: &[Layout],
        values: &mut [f64],
        shapes: &mut [f64],
        out: &mut [Result<Option<String>>],
    ) {
        self.widest.fetch_max(layouts.len(), Ordering::SeqCst);
        let (c, s) = (values.len() / layouts.len(), shapes.len() / layouts.len());
        for (i, l) in layouts.iter().enumerate() {
            let r = self.evaluate(
                ws,
                l,
                &mut values[i * c..(i + 1) * c],
                &mut shapes[i * s..(i + 1) * s],
            );
            out[i] = r.map(|()| self.note(ws));
        }
    }
    fn evaluate(
        &self,
        ws: &mut MockWs,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        ws.note = None;
        let a = layout.starts();
        let s = s_of(a);
        if self.chained {
            ws.acc = 0.5 * ws.acc + s;
            ws.calls += 1;
        }
        if key(a) % 7 == 3 {
            return Err(Error::Numerical(format!("mock failure at a1 = {}", a[0])));
        }
        if key(a) % 5 == 1 {
            ws.note = Some(format!("mock note at a1 = {}", a[0]));
        }
        values[0] = 10.0 + s;
        (values[1], values[2]) = if self.chained {
            (ws.acc, ws.calls as f64)
        } else {
            (s * s, 1.0)
        };
        if !shapes.is_empty() {
            mock_shape(a, shapes);
        }
        Ok(())
    }
}

/// The rows of ranks `start..end` from the definition (docs of `placement::sweep`): each
/// chain restarted, seeded with its predecessor, its members in order; the MAC against the
/// grid neighbour one step back along the last pair when that is the previous rank and it
/// succeeded. Values (with MAC columns when `with_mac`) and statuses.
fn expected(
    e: &Mock,
    grid: &Grid,
    (start, end): (u64, u64),
    with_mac: bool,
) -> (Vec<f64>, Vec<String>) {
    let pairs = grid.pairs();
    let layout_of = |rank: u64| {
        let mut idx = vec![0; pairs];
        let mut starts = vec![0.0; pairs];
        grid.unrank(rank, &mut idx);
        grid.starts(&idx, &mut starts);
        (idx, Layout::new(starts))
    };
    let mut ws = e.workspace();
    let mut scratch = [0.0; 3];
    let (mut values, mut status) = (Vec::new(), Vec::new());
    let mut shape = vec![0.0; MODES * POINTS];
    let mut prev = vec![0.0; MODES * POINTS];
    let first = if e.chained {
        start - start % CHAIN as u64
    } else {
        start
    };
    for rank in first..end {
        if e.chained && rank % CHAIN as u64 == 0 {
            e.restart(&mut ws);
            if rank > 0 {
                let _ = e.evaluate(&mut ws, &layout_of(rank - 1).1, &mut scratch, &mut []);
            }
        }
        let (idx, layout) = layout_of(rank);
        let r = e.evaluate(&mut ws, &layout, &mut scratch, &mut shape);
        if rank < start {
            continue;
        }
        let note = e.note(&mut ws);
        match r {
            Ok(()) => {
                values.extend_from_slice(&scratch);
                // The neighbour: the previous rank with only the last index one less.
                let neighbour = rank > 0 && {
                    let (pidx, pl) = layout_of(rank - 1);
                    let same = pidx[..pairs - 1] == idx[..pairs - 1]
                        && pidx[pairs - 1] + 1 == idx[pairs - 1];
                    // Shapes and failures are functions of the layout: a fresh workspace.
                    same && e
                        .evaluate(&mut e.workspace(), &pl, &mut [0.0; 3], &mut prev)
                        .is_ok()
                };
                if with_mac {
                    for k in 0..MODES {
                        let c = &shape[k * POINTS..(k + 1) * POINTS];
                        let p = &prev[k * POINTS..(k + 1) * POINTS];
                        values.push(if neighbour { mac(c, p) } else { f64::NAN });
                    }
                }
                status.push(note.unwrap_or_else(|| "ok".into()));
            }
            Err(err) => {
                let n = if with_mac { 3 + MODES } else { 3 };
                values.extend(std::iter::repeat_n(f64::NAN, n));
                status.push(err.to_string());
            }
        }
    }
    (values, status)
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// The table of `sweep_rows` over `range` with `threads` threads.
fn sweep<E: Evaluator>(
    e: &E,
    grid: &Grid,
    range: (u64, u64),
    spec: &SweepSpec,
    threads: usize,
) -> (Vec<f64>, Vec<String>) {
    let columns = spec.columns(e).unwrap();
    let mut sink = TableSink::new(grid, &columns);
    in_pool(threads, || {
        sweep_rows(grid, range, 0, spec, e, &mut sink, &Silent, None).unwrap()
    });
    let t = sink.into_table();
    (t.values, t.status.into_iter().map(String::from).collect())
}

/// Bit-for-bit equality of two sets of rows (NaN equal to NaN), with the first difference.
fn assert_same(a: &(Vec<f64>, Vec<String>), b: &(Vec<f64>, Vec<String>), what: &str) {
    assert_eq!(a.1, b.1, "statuses differ: {what}");
    assert_eq!(a.0.len(), b.0.len(), "row lengths differ: {what}");
    if let Some(i) = (0..a.0.len()).find(|&i| a.0[i].to_bits() != b.0[i].to_bits()) {
        panic!("value {i} differs: {} vs {} ({what})", a.0[i], b.0[i]);
    }
}

#[test]
fn grouped_rows_equal_the_chain_definition_works() {
    let study = Study::default();
    // 2 pairs at 5 mm: 2145 ranks, 34 chains.
    let grid = Grid::new(&study.arm, 0.005, 2, 0.0).unwrap();
    let n = grid.count();
    assert_eq!(n, 2145);
    for chained in [true, false] {
        for with_mac in [true, false] {
            // Ranges: whole; from inside chain 1 (70 = 64 + 6) to a length ≢ 0 mod 4.
            // Chunks: automatic (blocks of one chain), 37 and 50 (blocks cut inside
            // chains), 1100 and 2145 (blocks of two chains: a restart inside a block).
            for (range, chunk) in [
                ((0, n), 0),
                ((70, n - 5), 37),
                ((0, n), 50),
                ((70, n - 5), 1100),
                ((0, n), 2145),
            ] {
                let want = expected(&Mock::new(1, chained), &grid, range, with_mac);
                let (ok, failed, noted) = (
                    want.1.iter().filter(|s| *s == "ok").count(),
                    want.1.iter().filter(|s| s.contains("mock failure")).count(),
                    want.1.iter().filter(|s| s.starts_with("mock note")).count(),
                );
                assert!(
                    ok > 100 && failed > 100 && noted > 100,
                    "{ok} {failed} {noted}"
                );
                let spec = SweepSpec::new(2, 0.005)
                    .with_mac(with_mac)
                    .with_chunk(chunk);
                for lanes in [1, 3, 4] {
                    for threads in [1, 2] {
                        let mock = Mock::new(lanes, chained);
                        let got = sweep(&mock, &grid, range, &spec, threads);
                        let what = format!(
                            "chained {chained}, mac {with_mac}, range {range:?}, chunk {chunk}, \
                             lanes {lanes}, threads {threads}"
                        );
                        assert_same(&got, &want, &what);
                        assert_eq!(mock.widest.load(Ordering::SeqCst), lanes, "{what}");
                    }
                }
            }
        }
    }
}

/// The real evaluator with one lane: every call but `lanes` forwarded, so the driver
/// evaluates one candidate at a time through `evaluate` (the default `evaluate_many`).
struct OneByOne<'a>(&'a CriteriaEvaluator);

impl Evaluator for OneByOne<'_> {
    type Workspace = <CriteriaEvaluator as Evaluator>::Workspace;
    fn workspace(&self) -> Self::Workspace {
        self.0.workspace()
    }
    fn columns(&self) -> Vec<String> {
        self.0.columns()
    }
    fn shape_modes(&self) -> usize {
        self.0.shape_modes()
    }
    fn shape_points(&self) -> usize {
        self.0.shape_points()
    }
    fn note(&self, ws: &mut Self::Workspace) -> Option<String> {
        self.0.note(ws)
    }
    fn warm_starts(&self) -> bool {
        self.0.warm_starts()
    }
    fn restart(&self, ws: &mut Self::Workspace) {
        self.0.restart(ws)
    }
    fn evaluate(
        &self,
        ws: &mut Self::Workspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        self.0.evaluate(ws, layout, values, shapes)
    }
}

/// A weak hub motor (`max_torque` 0.2 N m) and a strong PZT rate gain under `smc-pzt`: at
/// 20 mm, some rows are ok, some invalid (tracking, voltage saturation), some closed loops
/// fail (unstable or diverging).
const MIXED: &str =
    "name = \"mixed\"\n[control]\nmax_torque = 0.2\n[control.pzt]\nrate_gain = 1e4\n";

#[test]
fn grouped_closed_loop_sweep_equals_one_by_one_works() {
    let dir = common::scratch();
    let path = common::study_file(dir.path(), "mixed.toml", MIXED);
    let study = load_study(Some(&path), &Overrides::default()).unwrap();
    let grid = Grid::new(&study.arm, 0.02, 2, study.min_gap).unwrap();
    let n = grid.count();
    assert_eq!(n, 153);
    let e = CriteriaEvaluator::new(
        &study,
        2,
        &[
            Criterion::MaxFreq,
            Criterion::VibrationEnergy,
            Criterion::ResidualVibration,
        ],
        ControllerKind::SmcPzt,
    )
    .unwrap();
    assert_eq!(e.lanes(), LOCKSTEP_LANES);
    assert!(e.warm_starts());
    let single = OneByOne(&e);
    assert_eq!(single.lanes(), 1);
    let spec = SweepSpec::new(2, 0.02).with_mac(true);
    let whole = sweep(&single, &grid, (0, n), &spec, 2);
    let count = |p: &str| whole.1.iter().filter(|s| s.starts_with(p)).count();
    let (ok, failed, invalid) = (
        count("ok"),
        count(CLOSED_LOOP_FAILED_PREFIX),
        count(INVALID_PREFIX),
    );
    println!("ok {ok}, closed loop failed {failed}, invalid {invalid}");
    assert!(ok > 0 && failed > 0 && invalid > 0);
    assert_eq!(ok + failed + invalid, n as usize);
    assert_same(
        &sweep(&e, &grid, (0, n), &spec, 2),
        &whole,
        "whole, 2 threads",
    );
    assert_same(
        &sweep(&e, &grid, (0, n), &spec, 1),
        &whole,
        "whole, 1 thread",
    );
    // From inside chain 1, 37-candidate chunks, 81 rows (not a multiple of 4).
    let part = (70, n - 2);
    let spec = spec.with_chunk(37);
    let want = sweep(&single, &grid, part, &spec, 2);
    let cols = e.columns().len() + 2;
    let lo = 70 * cols;
    assert_same(
        &want,
        &(
            whole.0[lo..lo + 81 * cols].to_vec(),
            whole.1[70..151].to_vec(),
        ),
        "part against whole",
    );
    assert_same(&sweep(&e, &grid, part, &spec, 2), &want, "part, 2 threads");
    assert_same(&sweep(&e, &grid, part, &spec, 1), &want, "part, 1 thread");
    // 10 mm (561 ranks) in one chunk on one thread: blocks of two chains, so a restart
    // falls inside a block.
    let grid = Grid::new(&study.arm, 0.01, 2, study.min_gap).unwrap();
    let n = grid.count();
    assert_eq!(n, 561);
    let spec = SweepSpec::new(2, 0.01).with_mac(true).with_chunk(561);
    let want = sweep(&single, &grid, (0, n), &spec, 1);
    assert_same(
        &sweep(&e, &grid, (0, n), &spec, 1),
        &want,
        "10 mm, one chunk",
    );
}
