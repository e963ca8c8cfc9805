//! What each command does, minus flags and printing: the study → plant/controller
//! factory, the `modes` and `simulate` runs, the study pipeline and its sensitivity stage.
//!
//! - [`plant_model`], [`build_controller`], [`evaluate`]: study → FE → reduced model →
//!   controller, and one closed-loop evaluation;
//! - [`ModesReport`]: the `modes` command's table, CSV files and plot;
//! - [`SimulationReport`]: the `simulate` command's runs, files, table and plot;
//! - [`run_study`]: the whole chain on one study with its report.

mod modes;
mod plant;
pub(crate) mod sensitivity;
mod simulate;
pub(crate) mod study;

pub use modes::{shape_grid, FrequencyMethod, ModesReport, SHAPE_GRID_POINTS};
pub use plant::{
    build_controller, composite_design, evaluate, evaluate_checked, move_check, plant_and_modes,
    plant_model, simulate_checked, simulate_model, strain_probes, EvalWorkspace,
    STRAIN_BEAM_POINTS, STRAIN_PATCH_POINTS,
};
pub use sensitivity::{sensitivity, variants, SensitivityRow};
pub use simulate::{SimRun, SimulationReport, MAX_ROWS, STRAIN_POINTS};
pub use study::{
    controllability_zeta, run_study, spearman, ClosedLoopRun, FrontPoint, ModesSummary, NoProgress,
    OnePairSummary, OptimiseSummary, Parameters, ParetoFront, Point, Software, StudyOptions,
    StudyPlan, StudyProgress, StudySummary, Tradeoff, TwoPairSummary, CONTROLLABILITY_ZETA, STAGES,
};
