//! Input and output: study files, result files (written atomically), plots.
//!
//! - [`StudyFile`] → [`crate::model::Study`]: study files (SPEC §8), overrides, the
//!   embedded reference study, `study.resolved.toml`;
//! - [`write_atomic`], [`CsvTable`]: result files (temporary file, fsync, rename);
//! - [`ModesReport`]: the `modes` command's table, CSV files and plot;
//! - [`run_study`]: the whole chain on one study with its report ([`Document`]);
//! - [`SimulationReport`]: the `simulate` command's runs, files, table and plot.

mod modes_report;
#[cfg(feature = "plot")]
pub mod optimize_plot;
mod output;
#[cfg(feature = "plot")]
pub mod plot;
mod report;
mod report_doc;
#[cfg(feature = "plot")]
pub mod report_plot;
mod report_sensitivity;
mod report_study;
#[cfg(feature = "plot")]
pub mod sim_plot;
mod sim_report;
mod study;
#[cfg(feature = "plot")]
pub mod sweep_plot;

pub use modes_report::{shape_grid, FrequencyMethod, ModesReport, SHAPE_GRID_POINTS};
pub use output::{create_output_dir, format_f64, write_atomic, write_atomic_with, CsvTable};
pub use report::{base64_encode, Block, Document};
pub use report_doc::document;
pub use report_sensitivity::{sensitivity, variants, SensitivityRow};
pub use report_study::{
    controllability_zeta, run_study, spearman, ClosedLoopRun, FrontPoint, ModesSummary, NoProgress,
    OnePairSummary, OptimiseSummary, Parameters, ParetoFront, Point, Software, StudyOptions,
    StudyPlan, StudyProgress, StudySummary, Tradeoff, TwoPairSummary, CONTROLLABILITY_ZETA, STAGES,
};
pub use sim_report::{SimRun, SimulationReport, MAX_ROWS, STRAIN_POINTS};
pub use study::{
    load_raw_study, load_study, load_study_for, mesh_warnings, parse_study, study_to_toml,
    ActuatorFile, BeamFile, ControlFile, DampingFile, HubFile, KappaFile, LqrFile, MeshFile,
    ModesFile, Needs, Overrides, PlacementFile, PztFile, SimulationFile, SmcFile, StudyFile,
    TipFile, TrajectoryFile, COMMAND_LINE, EMBEDDED_STUDY, EMBEDDED_STUDY_NAME, MAX_ELEMENTS,
};
