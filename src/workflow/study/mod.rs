//! The whole method on one study in one folder (`sfm-place study`): modes, the one- and
//! two-pair sweeps, the trade-off between criteria, the optimisers under every criterion,
//! closed-loop runs of the composite controller against sliding mode alone, the sensitivity
//! of the chosen layout to the uncertain inputs, and a report (`report.md`, `report.html`).
//!
//! Everything is computed by the library's own parts: [`ModesReport`], [`run_sweep`] with
//! [`CriteriaEvaluator`], [`pareto_front`], [`optimise`], [`evaluate`],
//! [`SimulationReport`]; this module only chains them and collects a [`StudySummary`]
//! (`summary.json`), from which the report is written ([`crate::report`]).
//!
//! Folder layout (`out_dir`):
//!
//! | path | content |
//! |---|---|
//! | `modes/` | `modes.csv`, `mode_shapes.csv`, `modes.png` of the study's layout |
//! | `sweep-1pair/` | one pair on the fine grid: frequencies, `max_freq`, `j_vib` |
//! | `sweep-2pair/` | two pairs: frequencies, `max_freq`, `j_vib`, `j_res`, `controllability`, maps |
//! | `pareto.csv`, `pareto.png` | the non-dominated layouts of the two-pair grid |
//! | `optimize.csv` | the optimisers' best layout per criterion |
//! | `closed_loop.csv` | composite against SMC at the chosen layouts |
//! | `simulation.png` | the `simulate` figure at the J_vib optimum, composite against SMC |
//! | `sensitivity.csv` | the chosen layouts under changed inputs |
//! | `summary.json`, `report.md`, `report.html`, `study.resolved.toml` | |
//!
//! The controllability index needs modal damping ζ > 0. When the study is undamped
//! (the reference study), that one column is computed with ζ_c = 1 % (the value of
//! `studies/paper-damped.toml`) and the report says so; every other quantity uses the
//! study's own damping.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::config::study_to_toml;
use crate::error::{Error, Result};
use crate::model::{ControllerKind, Layout, Study};
use crate::output::{create_output_dir, write_atomic, CsvTable};
use crate::placement::{
    optimise, pareto_front, run_sweep, CriteriaEvaluator, CriteriaWorkspace, Criterion, Evaluator,
    Grid, Method, OptimiseParams, OptimiseResult, PlacementRule, PlacementSpace, Sense,
    SweepOptions, SweepSpec, SweepSummary, SweepTable,
};
use crate::sim::Metrics;
use crate::workflow::sensitivity::{sensitivity, SensitivityRow};
use crate::workflow::{evaluate, EvalWorkspace};
use crate::workflow::{FrequencyMethod, ModesReport};
use crate::workflow::{SimulationReport, MAX_ROWS};

/// Damping ratio of the controllability column when the study itself is undamped.
pub const CONTROLLABILITY_ZETA: f64 = 0.01;

/// Number of stages reported to a [`StudyProgress`].
pub const STAGES: usize = 7;

/// Grid steps and search budgets of a study run. [`StudyPlan::full`] is the committed
/// reference run; [`StudyPlan::quick`] a coarse version for tests and a first look.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyPlan {
    /// True for the quick plan.
    pub quick: bool,
    /// Grid step of the one-pair sweep (m).
    pub one_pair_step_m: f64,
    /// Grid step of the two-pair sweep (m).
    pub two_pair_step_m: f64,
    /// Grid step of the closed-loop searches of the sensitivity study (m), each refined by
    /// Nelder–Mead from its best grid point.
    pub sensitivity_step_m: f64,
    /// Grid step of the optimisers' coarse grid search (m), before their Nelder–Mead
    /// refinement.
    pub optimise_grid_step_m: f64,
    /// Evaluations per pair of the Nelder–Mead refinement after a grid search.
    pub refine_budget_per_pair: usize,
    /// Damping ratio of the controllability column.
    pub controllability_zeta: f64,
}

impl StudyPlan {
    /// The reference plan: one pair on 1 mm, two pairs on 5 mm, sensitivity on 10 mm,
    /// optimisers from a 20 mm grid.
    pub fn full(study: &Study) -> Self {
        StudyPlan {
            quick: false,
            one_pair_step_m: 0.001,
            two_pair_step_m: 0.005,
            sensitivity_step_m: 0.01,
            optimise_grid_step_m: 0.02,
            refine_budget_per_pair: 100,
            controllability_zeta: controllability_zeta(study),
        }
    }

    /// The quick plan: one pair on 5 mm, two pairs and sensitivity on 20 mm, optimisers from
    /// a 40 mm grid.
    pub fn quick(study: &Study) -> Self {
        StudyPlan {
            quick: true,
            one_pair_step_m: 0.005,
            two_pair_step_m: 0.02,
            sensitivity_step_m: 0.02,
            optimise_grid_step_m: 0.04,
            refine_budget_per_pair: 60,
            ..StudyPlan::full(study)
        }
    }
}

/// ζ of the controllability column: the study's, or [`CONTROLLABILITY_ZETA`] if it is 0.
pub fn controllability_zeta(study: &Study) -> f64 {
    if study.damping_ratio > 0.0 {
        study.damping_ratio
    } else {
        CONTROLLABILITY_ZETA
    }
}

/// What a caller sees of a running study (progress bars). Called from worker threads.
pub trait StudyProgress: Sync {
    /// Stage `index` (1-based) of `count` begins: `name`, with `work` units to do (0 if
    /// unknown).
    fn stage(&self, index: usize, count: usize, name: &str, work: u64) {
        let _ = (index, count, name, work);
    }

    /// `n` more units of the current stage are done.
    fn advance(&self, n: u64) {
        let _ = n;
    }
}

/// The progress observer that shows nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl StudyProgress for NoProgress {}

/// Name and version of the software that wrote a summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Software {
    /// Package name.
    pub name: String,
    /// `CARGO_PKG_VERSION`.
    pub version: String,
}

/// The parameters and assumptions a reader needs to judge the results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Parameters {
    /// Beam length L (m).
    pub beam_length_m: f64,
    /// Patch length L_p (m).
    pub patch_length_m: f64,
    /// d31 (m/V).
    pub d31_m_per_v: f64,
    /// Voltage limit (V).
    pub max_voltage_v: f64,
    /// Torque limit (N m).
    pub max_torque_nm: f64,
    /// Tip mass (kg).
    pub tip_mass_kg: f64,
    /// Modal damping ratio of the study.
    pub damping_ratio: f64,
    /// Damping ratio of the controllability column.
    pub controllability_zeta: f64,
    /// Root boundary of the frequency columns.
    pub boundary: String,
    /// Target beam elements.
    pub elements: usize,
    /// Modes of the controller and criteria.
    pub modes: usize,
    /// Modes of the simulated plant.
    pub plant_modes: usize,
    /// Trajectory start and end angle (rad), move time (s).
    pub theta0_rad: f64,
    /// End angle (rad).
    pub theta_end_rad: f64,
    /// Move time t_e (s).
    pub t_end_s: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Integrator step (s).
    pub step_s: f64,
    /// Controller sample rate (Hz).
    pub control_rate_hz: f64,
    /// Least gap between pairs (m).
    pub min_gap_m: f64,
    /// The study's own layout (m).
    pub reference_placement: Vec<f64>,
}

impl Parameters {
    fn of(study: &Study, plan: &StudyPlan) -> Self {
        Parameters {
            beam_length_m: study.arm.beam.length,
            patch_length_m: study.arm.actuator.length,
            d31_m_per_v: study.arm.actuator.d31,
            max_voltage_v: study.arm.actuator.max_voltage,
            max_torque_nm: study.control.max_torque,
            tip_mass_kg: study.arm.tip.mass,
            damping_ratio: study.damping_ratio,
            controllability_zeta: plan.controllability_zeta,
            boundary: study.mesh.boundary.to_string(),
            elements: study.mesh.elements,
            modes: study.modes.count,
            plant_modes: study.modes.plant.max(study.modes.count),
            theta0_rad: study.trajectory.theta0,
            theta_end_rad: study.trajectory.theta_end,
            t_end_s: study.trajectory.t_end,
            duration_s: study.simulation.duration,
            step_s: study.simulation.step,
            control_rate_hz: study.simulation.control_rate,
            min_gap_m: study.min_gap,
            reference_placement: study.layout.starts().to_vec(),
        }
    }
}

/// A layout and one value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point {
    /// Pair starts (m).
    pub placement: Vec<f64>,
    /// The value.
    pub value: f64,
}

/// Frequencies of the bare beam and of the study's layout.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModesSummary {
    /// Root boundary.
    pub boundary: String,
    /// Bare beam f_k⁰ (Hz).
    pub bare_hz: Vec<f64>,
    /// The study's layout (m).
    pub placement: Vec<f64>,
    /// Its f_k (Hz).
    pub patched_hz: Vec<f64>,
}

/// The one-pair sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnePairSummary {
    /// Grid step (m).
    pub step_m: f64,
    /// Layouts.
    pub rows: usize,
    /// Failed layouts.
    pub failed: usize,
    /// a of every local maximum per column.
    pub local_maxima: BTreeMap<String, Vec<f64>>,
    /// The reference study's placement rule on this sweep.
    pub rule: Option<PlacementRule>,
    /// Best layout per column.
    pub best: BTreeMap<String, Point>,
}

/// The two-pair sweep and the trade-off between its criteria.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwoPairSummary {
    /// Grid step (m).
    pub step_m: f64,
    /// Layouts.
    pub rows: usize,
    /// Failed layouts (unstable sampled loop or a solver failure).
    pub failed: usize,
    /// Wall time of the sweep (s).
    pub wall_s: f64,
    /// Best layout per column.
    pub best: BTreeMap<String, Point>,
    /// Spearman rank correlation between column pairs (`"max_freq/j_vib"`, …) over the
    /// layouts that did not fail.
    pub rank_correlation: BTreeMap<String, f64>,
    /// Values of the named layouts (`reference`, `rule`), when they are on the grid.
    pub named: BTreeMap<String, BTreeMap<String, f64>>,
}

/// One Pareto set over the two-pair grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParetoFront {
    /// Objective columns, with `max`/`min`.
    pub objectives: Vec<(String, String)>,
    /// The non-dominated layouts, ordered by the first objective (best first).
    pub layouts: Vec<FrontPoint>,
}

/// A layout on a Pareto set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrontPoint {
    /// Pair starts (m).
    pub placement: Vec<f64>,
    /// Values of every criterion column and the frequencies.
    pub values: BTreeMap<String, f64>,
}

/// What the trade-off says about frequency-based placement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tradeoff {
    /// The best `max_freq` layout of the grid and its `j_vib`.
    pub max_freq_best: Point,
    /// `j_vib` there (J s).
    pub j_vib_at_max_freq_best: f64,
    /// The best `j_vib` layout of the grid.
    pub j_vib_best: Point,
    /// `j_vib(max_freq best) / j_vib(best) − 1`, in %.
    pub j_vib_loss_of_max_freq_best_percent: f64,
    /// Distance between the two layouts (largest start difference, m).
    pub layout_distance_m: f64,
    /// `j_vib` of the placement rule's layout (when on the grid) and its loss in %.
    pub rule_j_vib: Option<f64>,
    /// Loss of the rule's layout against the best, %.
    pub rule_j_vib_loss_percent: Option<f64>,
    /// `j_vib` of the study's own layout (when on the grid) and its loss in %.
    pub reference_j_vib: Option<f64>,
    /// Loss of the study's layout against the best, %.
    pub reference_j_vib_loss_percent: Option<f64>,
}

/// One optimiser run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptimiseSummary {
    /// Criterion name.
    pub criterion: String,
    /// `max` or `min`.
    pub sense: String,
    /// Method (`grid 20 mm + nelder-mead`).
    pub method: String,
    /// Layouts of the coarse grid.
    pub grid_layouts: usize,
    /// Budget.
    pub budget: usize,
    /// Evaluations made.
    pub evaluations: usize,
    /// Failed evaluations.
    pub failed: usize,
    /// The best layout and the criterion's value there.
    pub best: Point,
    /// The two-pair grid's best layout for the same criterion.
    pub grid_best: Option<Point>,
    /// Wall time (s).
    pub wall_s: f64,
}

/// One closed-loop run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosedLoopRun {
    /// Which layout (`rule`, `max-freq optimum`, …).
    pub layout: String,
    /// Pair starts (m).
    pub placement: Vec<f64>,
    /// Controller.
    pub controller: String,
    /// Its metrics.
    pub metrics: Metrics,
}

/// Everything a study run found (`summary.json`; the report is written from it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudySummary {
    /// Software that wrote it.
    pub software: Software,
    /// Study name.
    pub study: String,
    /// The plan (grids, budgets).
    pub plan: StudyPlan,
    /// Parameters and assumptions.
    pub parameters: Parameters,
    /// Wall time of the whole run (s).
    pub wall_s: f64,
    /// Wall time of each stage (s), in order.
    pub stage_seconds: Vec<(String, f64)>,
    /// Rayon threads.
    pub threads: usize,
    /// Modes.
    pub modes: ModesSummary,
    /// The one-pair sweep.
    pub one_pair: OnePairSummary,
    /// The two-pair sweep.
    pub two_pair: TwoPairSummary,
    /// Pareto sets: (max_freq, j_vib) and (max_freq, j_vib, controllability).
    pub pareto: Vec<ParetoFront>,
    /// Frequency-based against closed-loop placement.
    pub tradeoff: Tradeoff,
    /// Optimiser runs, one per criterion.
    pub optimise: Vec<OptimiseSummary>,
    /// Composite and SMC runs at the chosen layouts.
    pub closed_loop: Vec<ClosedLoopRun>,
    /// The chosen layouts under changed inputs.
    pub sensitivity: Vec<SensitivityRow>,
}

/// Counts evaluations for a [`StudyProgress`] around another evaluator.
pub(crate) struct Counted<'a, E> {
    pub(crate) inner: &'a E,
    pub(crate) progress: &'a dyn StudyProgress,
}

impl<E: Evaluator> Evaluator for Counted<'_, E> {
    type Workspace = E::Workspace;

    fn workspace(&self) -> E::Workspace {
        self.inner.workspace()
    }
    fn columns(&self) -> Vec<String> {
        self.inner.columns()
    }
    fn baseline(&self) -> Vec<Option<f64>> {
        self.inner.baseline()
    }
    fn shape_modes(&self) -> usize {
        self.inner.shape_modes()
    }
    fn shape_points(&self) -> usize {
        self.inner.shape_points()
    }
    fn evaluate(
        &self,
        ws: &mut E::Workspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        let r = self.inner.evaluate(ws, layout, values, shapes);
        self.progress.advance(1);
        r
    }
}

/// Frequencies, `max_freq` and the closed-loop criteria of the study, plus the
/// controllability index of the study damped to ζ_c (one extra column).
struct WithControllability {
    main: CriteriaEvaluator,
    damped: CriteriaEvaluator,
}

impl Evaluator for WithControllability {
    type Workspace = CriteriaWorkspace;

    fn workspace(&self) -> CriteriaWorkspace {
        self.main.workspace()
    }
    fn columns(&self) -> Vec<String> {
        let mut c = self.main.columns();
        c.push(Criterion::Controllability.column().to_string());
        c
    }
    fn baseline(&self) -> Vec<Option<f64>> {
        let mut b = self.main.baseline();
        b.push(None);
        b
    }
    fn shape_modes(&self) -> usize {
        self.main.shape_modes()
    }
    fn shape_points(&self) -> usize {
        self.main.shape_points()
    }
    fn evaluate(
        &self,
        ws: &mut CriteriaWorkspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        let n = values.len() - 1;
        let c = self.damped.controllability(&mut ws.solver, layout)?;
        values[n] = c;
        self.main.evaluate(ws, layout, &mut values[..n], shapes)
    }
}

/// The study with every mode damped to ζ (for the controllability criterion).
pub(crate) fn damped(study: &Study, zeta: f64) -> Study {
    Study {
        damping_ratio: zeta,
        ..study.clone()
    }
}

/// Spearman rank correlation of two equally long samples (ties get their mean rank).
///
/// # Examples
/// ```
/// let r = sfm_place::workflow::spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 9.0, 2.0, 1.0]);
/// assert!((r + 1.0).abs() < 1e-12);
/// ```
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    assert_eq!(x.len(), y.len(), "samples of equal length");
    let rank = |v: &[f64]| -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && v[idx[j + 1]].total_cmp(&v[idx[i]]).is_eq() {
                j += 1;
            }
            let mean = (i + j) as f64 / 2.0;
            for &k in &idx[i..=j] {
                r[k] = mean;
            }
            i = j + 1;
        }
        r
    };
    let (rx, ry) = (rank(x), rank(y));
    let n = x.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx > 0.0 && syy > 0.0 {
        sxy / (sxx * syy).sqrt()
    } else {
        f64::NAN
    }
}

/// Rows of `table` whose status is `ok`, with the values of `columns`.
fn ok_rows(table: &SweepTable, columns: &[&str]) -> Result<(Vec<usize>, Vec<Vec<f64>>)> {
    let idx: Vec<usize> = columns
        .iter()
        .map(|c| {
            table
                .column(c)
                .ok_or_else(|| Error::Numerical(format!("sweep has no column `{c}`")))
        })
        .collect::<Result<_>>()?;
    let mut rows = Vec::new();
    let mut values = Vec::new();
    for r in 0..table.rows() {
        if table.status[r] != "ok" {
            continue;
        }
        rows.push(r);
        values.push(idx.iter().map(|&c| table.value(r, c)).collect());
    }
    Ok((rows, values))
}

/// The row of `table` whose starts equal `placement` (to 1e-9 m).
pub(crate) fn find_row(table: &SweepTable, placement: &[f64]) -> Option<usize> {
    (0..table.rows()).find(|&r| {
        table.status[r] == "ok"
            && table.start(r).len() == placement.len()
            && table
                .start(r)
                .iter()
                .zip(placement)
                .all(|(a, b)| (a - b).abs() < 1e-9)
    })
}

fn row_values(table: &SweepTable, r: usize) -> BTreeMap<String, f64> {
    table
        .columns
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.starts_with("mac_"))
        .map(|(c, name)| (name.clone(), table.value(r, c)))
        .collect()
}

fn best_points(summary: &SweepSummary) -> BTreeMap<String, Point> {
    summary
        .report
        .best
        .iter()
        .map(|(k, b)| {
            (
                k.clone(),
                Point {
                    placement: b.placement.clone(),
                    value: b.value,
                },
            )
        })
        .collect()
}

/// The largest start difference between two layouts (m).
pub(crate) fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Pareto sets of the two-pair table over `objectives` (columns with their senses).
fn front(table: &SweepTable, objectives: &[(&str, Sense)]) -> Result<ParetoFront> {
    let names: Vec<&str> = objectives.iter().map(|o| o.0).collect();
    let senses: Vec<Sense> = objectives.iter().map(|o| o.1).collect();
    let (rows, values) = ok_rows(table, &names)?;
    let mut on = pareto_front(&values, &senses);
    let first = |i: usize| values[i][0];
    on.sort_by(|&a, &b| match senses[0] {
        Sense::Max => first(b).total_cmp(&first(a)),
        Sense::Min => first(a).total_cmp(&first(b)),
    });
    Ok(ParetoFront {
        objectives: objectives
            .iter()
            .map(|(n, s)| (n.to_string(), s.as_str().to_string()))
            .collect(),
        layouts: on
            .into_iter()
            .map(|i| FrontPoint {
                placement: table.start(rows[i]).to_vec(),
                values: row_values(table, rows[i]),
            })
            .collect(),
    })
}

/// The objective of criterion `c` for the minimising search (maximised criteria negated).
pub(crate) fn signed(c: Criterion) -> f64 {
    match c.sense() {
        Sense::Max => -1.0,
        Sense::Min => 1.0,
    }
}

/// A grid search of one criterion over two pairs, refined by Nelder–Mead ([`grid_search`]).
pub(crate) struct GridSearch {
    /// The search result; its objective is the criterion times [`signed`].
    pub result: OptimiseResult,
    /// Layouts on the grid.
    pub grid_layouts: usize,
    /// The evaluation budget: the grid's layouts plus the refinement's.
    pub budget: usize,
    /// The best layout and the criterion's value there.
    pub best: Point,
}

/// Searches `criterion` over two pairs of `study`: every layout with starts on a grid of
/// `step`, then Nelder–Mead from the best with `refine` more evaluations (placement
/// resolution 0.1 mm). `parallel` evaluates the grid in parallel; each evaluation advances
/// `progress` by one.
pub(crate) fn grid_search(
    study: &Study,
    criterion: Criterion,
    step: f64,
    refine: usize,
    parallel: bool,
    progress: &dyn StudyProgress,
) -> Result<GridSearch> {
    let pairs = 2;
    let evaluator = CriteriaEvaluator::new(
        study,
        study.modes.count,
        &[criterion],
        ControllerKind::Composite,
    )?;
    let space =
        PlacementSpace::from_arm(&study.arm, pairs, study.min_gap)?.with_resolution(1e-4)?;
    let line = Grid::new(&study.arm, step, 1, study.min_gap)?;
    let values: Vec<f64> = (0..line.points()).map(|i| line.position(i)).collect();
    let grid_layouts = Grid::new(&study.arm, step, pairs, study.min_gap)?.count() as usize;
    let budget = grid_layouts + refine;
    let params = OptimiseParams::new(Method::Grid(values))
        .with_budget(budget)?
        .with_parallel(parallel)
        .with_tolerance(1e-10)?;
    let sign = signed(criterion);
    let objective = |l: &Layout| -> Result<f64> {
        let v = evaluator.value(criterion, l).map(|v| sign * v);
        progress.advance(1);
        v
    };
    let result = optimise(&space, &objective, &params)?;
    let best = Point {
        placement: result.best.starts().to_vec(),
        value: sign * result.best_value,
    };
    Ok(GridSearch {
        result,
        grid_layouts,
        budget,
        best,
    })
}

/// Runs the optimiser (Nelder–Mead, `plan`'s starts and budget) on one criterion.
fn run_optimise(
    study: &Study,
    plan: &StudyPlan,
    criterion: Criterion,
    progress: &dyn StudyProgress,
) -> Result<OptimiseSummary> {
    let t0 = Instant::now();
    let s = if criterion == Criterion::Controllability {
        damped(study, plan.controllability_zeta)
    } else {
        study.clone()
    };
    let search = grid_search(
        &s,
        criterion,
        plan.optimise_grid_step_m,
        plan.refine_budget_per_pair * 2,
        true,
        progress,
    )?;
    let res = &search.result;
    let failed = res.history.iter().filter(|e| e.error.is_some()).count();
    Ok(OptimiseSummary {
        criterion: criterion.name().to_string(),
        sense: criterion.sense().as_str().to_string(),
        method: format!("grid {} mm + nelder-mead", 1e3 * plan.optimise_grid_step_m),
        grid_layouts: search.grid_layouts,
        budget: search.budget,
        evaluations: res.evaluations(),
        failed,
        best: search.best,
        grid_best: None,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// The name of a chosen layout from the names of the choices that gave it: `study layout`,
/// `placement rule`, and criterion names (`optimum of max-freq, vibration-energy`).
fn layout_name(names: &[String]) -> String {
    let (fixed, crit): (Vec<&String>, Vec<&String>) = names
        .iter()
        .partition(|n| n.as_str() == "study layout" || n.as_str() == "placement rule");
    let mut parts: Vec<String> = fixed.into_iter().cloned().collect();
    if crit.len() == Criterion::ALL.len() {
        parts.push("optimum of every criterion".into());
    } else if !crit.is_empty() {
        parts.push(format!(
            "optimum of {}",
            crit.iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    parts.join(" = ")
}

/// The metrics of `controller` at `layout` with the study's settings.
fn closed_loop(
    study: &Study,
    label: &str,
    layout: &Layout,
    controller: ControllerKind,
) -> Result<ClosedLoopRun> {
    let metrics = evaluate(study, layout, controller, &mut EvalWorkspace::new())?;
    Ok(ClosedLoopRun {
        layout: label.to_string(),
        placement: layout.starts().to_vec(),
        controller: controller.to_string(),
        metrics,
    })
}

/// Options of [`run_study`].
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// Output folder (created if missing).
    pub out_dir: PathBuf,
    /// Grids and budgets.
    pub plan: StudyPlan,
}

fn plot_sweep_files(summary: &SweepSummary, dir: &Path) -> Result<()> {
    #[cfg(feature = "plot")]
    crate::plot::sweep::plot_sweep(&summary.table, &summary.report, dir, false)?;
    #[cfg(not(feature = "plot"))]
    let _ = (summary, dir);
    Ok(())
}

/// Runs the whole chain on `study` into `opts.out_dir` (see the module docs) and returns
/// the summary also written to `summary.json`; `report.md` and `report.html` are written
/// from it.
///
/// Errors: bad study values for a stage (e.g. a layout that does not fit), I/O, and
/// numerical failures of a whole stage (single failed layouts of a sweep are recorded in
/// its CSV and skipped).
pub fn run_study(
    study: &Study,
    opts: &StudyOptions,
    progress: &dyn StudyProgress,
) -> Result<StudySummary> {
    let clock = Instant::now();
    let plan = &opts.plan;
    let out = &opts.out_dir;
    let mut stage_seconds = Vec::new();
    let mut stage_clock = Instant::now();
    let mut lap = |name: &str, list: &mut Vec<(String, f64)>| {
        list.push((name.to_string(), stage_clock.elapsed().as_secs_f64()));
        stage_clock = Instant::now();
    };
    // Check the evaluators before writing anything.
    let freq_criteria = [Criterion::MaxFreq, Criterion::VibrationEnergy];
    let one_eval = CriteriaEvaluator::new(
        study,
        study.modes.count,
        &freq_criteria,
        ControllerKind::Composite,
    )?;
    let two_eval = WithControllability {
        main: CriteriaEvaluator::new(
            study,
            study.modes.count,
            &[
                Criterion::MaxFreq,
                Criterion::VibrationEnergy,
                Criterion::ResidualVibration,
            ],
            ControllerKind::Composite,
        )?,
        damped: CriteriaEvaluator::new(
            &damped(study, plan.controllability_zeta),
            study.modes.count,
            &[Criterion::Controllability],
            ControllerKind::Composite,
        )?,
    };
    let one_spec = SweepSpec::new(1, plan.one_pair_step_m).with_mac(true);
    let two_spec = SweepSpec::new(2, plan.two_pair_step_m).with_mac(true);
    let one_grid = one_spec.grid(study)?;
    let two_grid = two_spec.grid(study)?;

    create_output_dir(out)?;
    write_atomic(
        &out.join("study.resolved.toml"),
        study_to_toml(study).as_bytes(),
    )?;

    // 1. Modes of the study's layout and of the bare beam.
    progress.stage(1, STAGES, "modes", 0);
    let modes_dir = out.join("modes");
    create_output_dir(&modes_dir)?;
    let modes = ModesReport::from_study(study, FrequencyMethod::Fe)?;
    modes.write_files(&modes_dir)?;
    let modes_summary = ModesSummary {
        boundary: study.mesh.boundary.to_string(),
        bare_hz: modes.bare_frequencies_hz.clone(),
        placement: study.layout.starts().to_vec(),
        patched_hz: modes.frequencies_hz.clone(),
    };
    lap("modes", &mut stage_seconds);

    // 2. One pair on the fine grid.
    progress.stage(2, STAGES, "one-pair sweep", one_grid.count());
    let sweep_opts = |dir: PathBuf| SweepOptions {
        out_dir: dir,
        ..Default::default()
    };
    let one_dir = out.join("sweep-1pair");
    let one = run_sweep(
        study,
        &one_spec,
        &Counted {
            inner: &one_eval,
            progress,
        },
        &sweep_opts(one_dir.clone()),
    )?;
    plot_sweep_files(&one, &one_dir)?;
    let one_pair = OnePairSummary {
        step_m: plan.one_pair_step_m,
        rows: one.report.rows,
        failed: one.report.failed,
        local_maxima: one.report.local_maxima.clone().unwrap_or_default(),
        rule: one.report.placement_rule.clone(),
        best: best_points(&one),
    };
    lap("one-pair sweep", &mut stage_seconds);

    // 3. Two pairs: every criterion over the grid, and the Pareto sets.
    progress.stage(3, STAGES, "two-pair sweep", two_grid.count());
    let two_dir = out.join("sweep-2pair");
    let two = run_sweep(
        study,
        &two_spec,
        &Counted {
            inner: &two_eval,
            progress,
        },
        &sweep_opts(two_dir.clone()),
    )?;
    plot_sweep_files(&two, &two_dir)?;
    let table = &two.table;
    let pairs_of_columns = [
        ("max_freq", "j_vib"),
        ("f1_hz", "j_vib"),
        ("f2_hz", "j_vib"),
        ("controllability", "j_vib"),
        ("j_vib", "j_res"),
        ("max_freq", "controllability"),
    ];
    let mut rank_correlation = BTreeMap::new();
    for (a, b) in pairs_of_columns {
        if let (Ok((_, v)), true) = (
            ok_rows(table, &[a, b]),
            table.column(a).is_some() && table.column(b).is_some(),
        ) {
            let x: Vec<f64> = v.iter().map(|r| r[0]).collect();
            let y: Vec<f64> = v.iter().map(|r| r[1]).collect();
            rank_correlation.insert(format!("{a}/{b}"), spearman(&x, &y));
        }
    }
    let rule_layout = one_pair
        .rule
        .as_ref()
        .filter(|r| r.feasible)
        .map(|r| r.placement.clone());
    let mut named = BTreeMap::new();
    for (name, placement) in [
        ("reference", Some(study.layout.starts().to_vec())),
        ("rule", rule_layout.clone()),
    ] {
        if let Some(r) = placement.and_then(|p| find_row(table, &p)) {
            named.insert(name.to_string(), row_values(table, r));
        }
    }
    let two_pair = TwoPairSummary {
        step_m: plan.two_pair_step_m,
        rows: two.report.rows,
        failed: two.report.failed,
        wall_s: two.report.timing.as_ref().map_or(0.0, |t| t.wall_s),
        best: best_points(&two),
        rank_correlation,
        named,
    };
    let pareto = vec![
        front(table, &[("max_freq", Sense::Max), ("j_vib", Sense::Min)])?,
        front(
            table,
            &[
                ("max_freq", Sense::Max),
                ("j_vib", Sense::Min),
                ("controllability", Sense::Max),
            ],
        )?,
    ];
    let tradeoff = tradeoff(table, &two_pair)?;
    write_pareto_csv(&out.join("pareto.csv"), &pareto[1])?;
    #[cfg(feature = "plot")]
    crate::plot::report::plot_pareto(
        &out.join("pareto.png"),
        table,
        &pareto[0],
        &[
            ("study layout", study.layout.starts().to_vec()),
            ("placement rule", rule_layout.clone().unwrap_or_default()),
        ],
    )?;
    lap("two-pair sweep", &mut stage_seconds);

    // 4. The optimisers under every criterion.
    let per = Grid::new(&study.arm, plan.optimise_grid_step_m, 2, study.min_gap)?.count()
        + 2 * plan.refine_budget_per_pair as u64;
    progress.stage(4, STAGES, "optimisers", per * Criterion::ALL.len() as u64);
    let mut optimised = Vec::new();
    for c in Criterion::ALL {
        let mut s = run_optimise(study, plan, c, progress)?;
        s.grid_best = two_pair.best.get(c.column()).cloned();
        optimised.push(s);
    }
    write_optimise_csv(&out.join("optimize.csv"), &optimised)?;
    lap("optimisers", &mut stage_seconds);

    // 5. Closed loop at the chosen layouts: composite against SMC alone.
    let mut chosen: Vec<(String, Vec<f64>)> =
        vec![("study layout".to_string(), study.layout.starts().to_vec())];
    if let Some(r) = &rule_layout {
        chosen.push(("placement rule".into(), r.clone()));
    }
    for o in &optimised {
        chosen.push((o.criterion.clone(), o.best.placement.clone()));
    }
    // Layouts closer than 0.5 mm are the same layout: one run under all its names.
    let mut groups: Vec<(Vec<String>, Vec<f64>)> = Vec::new();
    for (name, p) in chosen {
        match groups
            .iter_mut()
            .find(|(_, q)| q.len() == p.len() && distance(q, &p) < 5e-4)
        {
            Some((names, _)) => names.push(name),
            None => groups.push((vec![name], p)),
        }
    }
    let distinct: Vec<(String, Vec<f64>)> = groups
        .into_iter()
        .map(|(names, p)| (layout_name(&names), p))
        .collect();
    let jobs: Vec<(String, Vec<f64>, ControllerKind)> = distinct
        .iter()
        .flat_map(|(n, p)| {
            [ControllerKind::Composite, ControllerKind::Smc]
                .into_iter()
                .map(move |c| (n.clone(), p.clone(), c))
        })
        .collect();
    progress.stage(5, STAGES, "closed-loop runs", jobs.len() as u64);
    let closed_loop: Vec<ClosedLoopRun> = jobs
        .par_iter()
        .map(|(n, p, c)| {
            let r = closed_loop(study, n, &Layout::new(p.clone()), *c);
            progress.advance(1);
            r
        })
        .collect::<Result<_>>()?;
    write_closed_loop_csv(&out.join("closed_loop.csv"), &closed_loop)?;
    // The time history at the vibration-energy optimum, composite against SMC, drawn by
    // the `simulate` command's figure.
    let optimum = distinct
        .iter()
        .find(|(n, _)| n.contains("vibration-energy") || n.contains("every criterion"))
        .unwrap_or(&distinct[0]);
    let at_optimum = Study {
        layout: Layout::new(optimum.1.clone()),
        ..study.clone()
    };
    let sim = SimulationReport::run(
        &at_optimum,
        ControllerKind::Composite,
        Some(ControllerKind::Smc),
        MAX_ROWS,
    )?;
    #[cfg(feature = "plot")]
    crate::plot::simulate::plot(&sim, &out.join("simulation.png"))?;
    #[cfg(not(feature = "plot"))]
    let _ = sim;
    lap("closed-loop runs", &mut stage_seconds);

    // 6. Sensitivity of the chosen layouts.
    let sens = sensitivity(study, plan, progress)?;
    crate::workflow::sensitivity::write_csv(&out.join("sensitivity.csv"), &sens)?;
    lap("sensitivity", &mut stage_seconds);

    // 7. Summary and report.
    progress.stage(7, STAGES, "report", 0);
    let summary = StudySummary {
        software: Software {
            name: env!("CARGO_PKG_NAME").to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
        },
        study: study.name.clone(),
        plan: plan.clone(),
        parameters: Parameters::of(study, plan),
        wall_s: clock.elapsed().as_secs_f64(),
        stage_seconds,
        threads: rayon::current_num_threads(),
        modes: modes_summary,
        one_pair,
        two_pair,
        pareto,
        tradeoff,
        optimise: optimised,
        closed_loop,
        sensitivity: sens,
    };
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::Numerical(format!("summary does not serialise: {e}")))?;
    write_atomic(&out.join("summary.json"), json.as_bytes())?;
    let doc = crate::report::document(&summary);
    write_atomic(&out.join("report.md"), doc.to_markdown().as_bytes())?;
    let html = doc.to_html(out)?;
    write_atomic(&out.join("report.html"), html.as_bytes())?;
    Ok(summary)
}

/// Frequency-based against closed-loop placement on the two-pair grid.
fn tradeoff(table: &SweepTable, two: &TwoPairSummary) -> Result<Tradeoff> {
    let get = |c: &str| {
        two.best
            .get(c)
            .cloned()
            .ok_or_else(|| Error::Numerical(format!("no layout of the two-pair sweep has `{c}`")))
    };
    let mf = get("max_freq")?;
    let jv = get("j_vib")?;
    let jc = table
        .column("j_vib")
        .ok_or_else(|| Error::Numerical("sweep has no column `j_vib`".into()))?;
    let j_at = find_row(table, &mf.placement)
        .map(|r| table.value(r, jc))
        .unwrap_or(f64::NAN);
    let loss = |j: f64| 100.0 * (j / jv.value - 1.0);
    let named = |n: &str| two.named.get(n).and_then(|m| m.get("j_vib")).copied();
    Ok(Tradeoff {
        j_vib_at_max_freq_best: j_at,
        j_vib_loss_of_max_freq_best_percent: loss(j_at),
        layout_distance_m: distance(&mf.placement, &jv.placement),
        rule_j_vib: named("rule"),
        rule_j_vib_loss_percent: named("rule").map(loss),
        reference_j_vib: named("reference"),
        reference_j_vib_loss_percent: named("reference").map(loss),
        max_freq_best: mf,
        j_vib_best: jv,
    })
}

fn write_pareto_csv(path: &Path, front: &ParetoFront) -> Result<()> {
    let cols: Vec<String> = front
        .layouts
        .first()
        .map(|p| p.values.keys().cloned().collect())
        .unwrap_or_default();
    let mut t = CsvTable::new(
        ["a1_m", "a2_m"]
            .into_iter()
            .map(String::from)
            .chain(cols.iter().cloned()),
    );
    for p in &front.layouts {
        let mut v = p.placement.clone();
        v.extend(cols.iter().map(|c| p.values[c]));
        t.push_f64(&v);
    }
    t.write(path)
}

fn write_optimise_csv(path: &Path, runs: &[OptimiseSummary]) -> Result<()> {
    let mut t = CsvTable::new([
        "criterion",
        "sense",
        "a1_m",
        "a2_m",
        "value",
        "grid_a1_m",
        "grid_a2_m",
        "grid_value",
        "evaluations",
        "failed",
    ]);
    for r in runs {
        let g = r.grid_best.as_ref();
        let f = |v: Option<f64>| v.map(crate::output::format_f64).unwrap_or_default();
        t.push_record([
            r.criterion.clone(),
            r.sense.clone(),
            f(r.best.placement.first().copied()),
            f(r.best.placement.get(1).copied()),
            f(Some(r.best.value)),
            f(g.and_then(|g| g.placement.first().copied())),
            f(g.and_then(|g| g.placement.get(1).copied())),
            f(g.map(|g| g.value)),
            r.evaluations.to_string(),
            r.failed.to_string(),
        ]);
    }
    t.write(path)
}

fn write_closed_loop_csv(path: &Path, runs: &[ClosedLoopRun]) -> Result<()> {
    let mut t = CsvTable::new([
        "layout",
        "a1_m",
        "a2_m",
        "controller",
        "j_vib",
        "j_res",
        "rms_error_rad",
        "final_error_rad",
        "residual_tip_m",
        "settling_time_s",
        "rms_tip_m",
        "peak_torque_nm",
        "peak_voltage_v",
        "control_energy_v2s",
        "saturation_fraction",
        "loop_spectral_radius",
    ]);
    for r in runs {
        let m = &r.metrics;
        let f = crate::output::format_f64;
        let p = &r.placement;
        t.push_record([
            r.layout.clone(),
            p.first().map_or(String::new(), |v| f(*v)),
            p.get(1).map_or(String::new(), |v| f(*v)),
            r.controller.clone(),
            f(m.j_vib),
            f(m.j_res),
            f(m.rms_error_rad),
            f(m.final_error_rad),
            f(m.residual_tip_m),
            f(m.settling_time_s),
            f(m.rms_tip_m),
            f(m.peak_torque_nm),
            f(m.peak_voltage_v),
            f(m.control_energy_v2s),
            f(m.saturation_fraction),
            f(m.loop_spectral_radius),
        ]);
    }
    t.write(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_works() {
        // Hand-computed with ties: ranks x = (0, 1.5, 1.5, 3), y = (0, 2, 1, 3);
        // ρ = 4.5 / √(4.5 · 5) = 3/√10.
        let r = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 3.0, 2.0, 4.0]);
        assert!((r - 3.0 / 10f64.sqrt()).abs() < 1e-12, "{r}");
        // Monotone transforms do not change it.
        let x = [0.3, 0.1, 0.7, 0.5, 0.9];
        let y: Vec<f64> = x.iter().map(|v: &f64| v.exp()).collect();
        assert!((spearman(&x, &y) - 1.0).abs() < 1e-12);
        assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
    }

    #[test]
    fn layout_name_works() {
        let n = |v: &[&str]| layout_name(&v.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        assert_eq!(n(&["study layout"]), "study layout");
        assert_eq!(
            n(&["placement rule", "max-freq", "vibration-energy"]),
            "placement rule = optimum of max-freq, vibration-energy"
        );
        let all: Vec<&str> = Criterion::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(n(&all), "optimum of every criterion");
    }

    #[test]
    fn plans_work() {
        let study = Study::default();
        let (full, quick) = (StudyPlan::full(&study), StudyPlan::quick(&study));
        assert!(!full.quick && quick.quick);
        // Quick grids are coarser, and the quick two-pair grid is a subset of the full one
        // (the regression test relies on it).
        let ratio = quick.two_pair_step_m / full.two_pair_step_m;
        assert!((ratio - ratio.round()).abs() < 1e-9 && ratio > 1.0);
        // The reference study is undamped: the controllability column uses ζ_c.
        assert!((full.controllability_zeta - CONTROLLABILITY_ZETA).abs() < 1e-15);
        let damped = damped(&study, 0.02);
        assert!((controllability_zeta(&damped) - 0.02).abs() < 1e-15);
    }
}
