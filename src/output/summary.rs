//! The study summary (`summary.json`): the data the report is written from. The types
//! are filled by the study pipeline (`workflow`) and read by the report and the figures,
//! so they live here, below both.

use std::collections::BTreeMap;

use serde::Serialize;

use super::sweep_report::PlacementRule;
use crate::placement::SweepTable;
use crate::sim::Metrics;

/// Grid steps and search budgets of a study run. The study pipeline's `StudyPlan::full` is the
/// committed reference run; `StudyPlan::quick` a coarse version for tests and a first look.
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
    /// Why the run may not be ranked (`closed loop failed: …`: unstable sampled loop;
    /// `invalid: …`: outside `[limits]`); absent for a valid run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected: Option<String>,
}

/// A stage (or one criterion of a stage) of the study that could not rank any candidate,
/// because none of its closed-loop runs was valid; the stages after it still ran.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NotRanked {
    /// The stage, e.g. `optimisers: vibration-energy`.
    pub stage: String,
    /// The cause (the first problem: a status, an error).
    pub reason: String,
    /// What to change (the keys, see `sim::remedy`).
    pub advice: String,
}

/// The closed-loop candidates of one stage and controller that were rejected (never
/// ranked): how many, and the first few with their status.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Rejected {
    /// The stage (`one-pair sweep`, `two-pair sweep`, `closed-loop runs`, …).
    pub stage: String,
    /// The controller of the runs.
    pub controller: String,
    /// Rejected candidates.
    pub rejected: usize,
    /// Candidates of the stage.
    pub of: usize,
    /// The first rejected ones (at most [`REJECTED_EXAMPLES`]): pair starts (m) and status.
    pub examples: Vec<(Vec<f64>, String)>,
}

/// How many rejected candidates a [`Rejected`] lists.
pub const REJECTED_EXAMPLES: usize = 3;

/// Everything a study run found (`summary.json`; the report is written from it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudySummary {
    /// Software that wrote it.
    pub software: Software,
    /// Study name.
    pub study: String,
    /// The command that writes this folder again (study file, output folder, plan).
    pub command: String,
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
    /// Frequency-based against closed-loop placement (`null` when no two-pair layout has
    /// a valid closed-loop run: see `not_ranked`).
    pub tradeoff: Option<Tradeoff>,
    /// Optimiser runs, one per criterion.
    pub optimise: Vec<OptimiseSummary>,
    /// Composite and SMC runs at the chosen layouts.
    pub closed_loop: Vec<ClosedLoopRun>,
    /// The chosen layouts under changed inputs.
    pub sensitivity: Vec<SensitivityRow>,
    /// The stages that could not rank (no valid closed-loop run), with cause and advice;
    /// absent when every stage ranked. The study exits with status 3 when present.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub not_ranked: Vec<NotRanked>,
    /// The rejected closed-loop candidates per stage and controller; absent when none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rejected: Vec<Rejected>,
}

/// One variant of the study and its chosen layouts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensitivityRow {
    /// Short name (`d31 −20 %`).
    pub variant: String,
    /// The changed key and its value (`actuator.d31 = -2.192e-10`).
    pub change: String,
    /// The placement rule's layout (None if the rule does not apply).
    pub rule: Option<Vec<f64>>,
    /// Whether the rule's two pairs fit side by side.
    pub rule_feasible: bool,
    /// The `max-freq` optimum and its value.
    pub max_freq_best: Point,
    /// The J_vib optimum and its value (J s); `null` when the variant has no valid
    /// closed-loop run.
    pub j_vib_best: Option<Point>,
    /// J_vib of the `max-freq` optimum (J s); `null` when that run is not valid.
    pub j_vib_at_max_freq_best: Option<f64>,
    /// J_vib of the rule's layout (J s), when feasible and stable.
    pub j_vib_at_rule: Option<f64>,
    /// Largest start difference of the J_vib optimum from the study's own (m); `null`
    /// without both optima.
    pub j_vib_best_shift_m: Option<f64>,
    /// Largest start difference of the `max-freq` optimum from the study's own (m).
    pub max_freq_best_shift_m: f64,
}

/// The row of `table` whose starts equal `placement` (to 1e-9 m).
pub fn find_row(table: &SweepTable, placement: &[f64]) -> Option<usize> {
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

/// The largest start difference between two layouts (m).
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
