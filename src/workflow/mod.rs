//! What each command does, minus flags and printing: the study → plant/controller
//! factory, the `modes`, `simulate`, `sweep`, `merge` and `optimize` runs, the study
//! pipeline and its sensitivity stage.
//!
//! - [`plant_model`], [`build_controller`], [`evaluate`]: study → FE → reduced model →
//!   controller, and one closed-loop evaluation (defined in [`crate::sim`], re-exported
//!   here);
//! - [`ModesReport`]: the `modes` command's table, CSV files and plot;
//! - [`SimulateRequest`], [`SimulationReport`]: the `simulate` command's study keys, runs,
//!   files, table and plot;
//! - [`optimize`]: the `optimize` command's checked plan and run
//!   ([`optimize::OptimizePlan`]), `optimize.json` schema, fingerprint, map scan and plots;
//! - [`SweepPlan`]: the `sweep` command's checked plan, resume check and run;
//!   [`write_sweep_plots`] its plots (also the merge's);
//! - [`merge`], [`MergeRequest`]: the `merge` command's join of sweep shards or digests;
//! - [`run_study`]: the whole chain on one study with its report.

mod boundary;
mod merge;
mod modes;
pub mod optimize;
pub(crate) mod sensitivity;
mod simulate;
pub(crate) mod study;
mod sweep;

pub use crate::output::{SensitivityRow, SimRun, SimulationReport};
pub use crate::sim::{
    assess_run, build_controller, closed_loop, closed_loop_with, composite_design, evaluate,
    evaluate_checked, layout_index, move_check, plant_and_modes, plant_model, simulate_checked,
    simulate_model, strain_probes, EvalWorkspace, LoopRun, ObserverRun, STRAIN_BEAM_POINTS,
    STRAIN_PATCH_POINTS,
};
pub use boundary::boundary_note;
pub use merge::{merge, MergeRequest, Merged};
pub use modes::{shape_grid, FrequencyMethod, ModesReport, SHAPE_GRID_POINTS};
pub use sensitivity::{sensitivity, variants};
pub use simulate::{SimulateRequest, MAX_ROWS, STRAIN_POINTS};
pub use study::{
    controllability_zeta, run_study, spearman, ClosedLoopRun, FrontPoint, ModesSummary, NoProgress,
    NotRanked, OnePairSummary, OptimiseSummary, Parameters, ParetoFront, Point, Rejected, Software,
    StudyOptions, StudyPlan, StudyProgress, StudySummary, Tradeoff, TwoPairSummary,
    CONTROLLABILITY_ZETA, STAGES,
};
pub use sweep::{
    write_plots as write_sweep_plots, SweepPlan, SweepRequest, DIGEST_KEEP, FULL_CSV_LIMIT,
};
