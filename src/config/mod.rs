//! The study file: parsing, command-line overrides, all-errors validation, the embedded
//! reference study and the resolved study (`study.resolved.toml`).
//!
//! - [`StudyFile`] → [`crate::model::Study`]: [`parse_study`], [`load_study`],
//!   [`Overrides`], [`study_to_toml`].

mod params;
mod study;

pub use params::{describe, flag, param_name, ParamName, PARAMS};

pub use study::{
    load_raw_study, load_study, load_study_for, mesh_warnings, parse_study, study_to_toml,
    ActuatorFile, BeamFile, ControlFile, DampingFile, HubFile, KappaFile, LqrFile, MeshFile,
    ModesFile, Needs, Overrides, PlacementFile, PztFile, SensorsFile, SimulationFile, SmcFile,
    StudyFile, TipFile, TrajectoryFile, COMMAND_LINE, EMBEDDED_STUDY, EMBEDDED_STUDY_NAME,
    MAX_ELEMENTS,
};
