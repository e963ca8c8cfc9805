//! Study files (docs/formats.md#study-files): a raw [`StudyFile`] read by serde, turned into a checked
//! [`Study`](crate::model::Study) by [`StudyFile::into_study`].
//!
//! Precedence: reference defaults < study file < command-line [`Overrides`]. Overrides are
//! applied to the raw file *before* validation, so they are validated by the same rules; an
//! error caused by an override names the flag (e.g. `--elements`) instead of the key.
//!
//! Every key is optional and defaults to the reference study ([`Study::default`](crate::model::Study::default), which is
//! also what [`EMBEDDED_STUDY`] parses to). Unknown keys are errors. Every error is an
//! [`Error::Study`](crate::error::Error::Study) naming the file, the TOML path of the key (e.g. `beam.length`) and the
//! reason; syntax and type errors also give the line.
//!
//! [`study_to_toml`] writes a checked study back as TOML (`study.resolved.toml`);
//! parsing that text gives the same study again.
//!
//! # Examples
//!
//! ```
//! use sfm_place::config::{parse_study, Overrides};
//! let mut raw = parse_study("[beam]\nlength = 0.5\n", "my.toml").unwrap();
//! raw.apply(&Overrides { elements: Some(40), ..Overrides::default() });
//! let study = raw.into_study("my.toml").unwrap();
//! assert_eq!(study.mesh.elements, 40);
//! assert!((study.arm.beam.length - 0.5).abs() < 1e-15);
//! ```

mod load;
mod needs;
mod overrides;
mod resolved;
mod schema;
mod validate;

pub use load::{load_raw_study, load_study, load_study_for, parse_study};
pub use needs::Needs;
pub use overrides::Overrides;
pub use resolved::{mesh_warnings, study_to_toml};
pub use schema::{
    ActuatorFile, BeamFile, ControlFile, DampingFile, HubFile, KappaFile, LqrFile, MeshFile,
    ModesFile, PlacementFile, PztFile, SensorsFile, SimulationFile, SmcFile, StudyFile, TipFile,
    TrajectoryFile,
};

/// Text of the reference study `studies/paper.toml`, used when no `--study` is given.
pub const EMBEDDED_STUDY: &str = include_str!("../../../studies/paper.toml");

/// File name shown in messages about the embedded study.
pub const EMBEDDED_STUDY_NAME: &str = "<embedded paper study>";

/// File name shown in messages about a command-line override.
pub const COMMAND_LINE: &str = "command line";

/// Largest accepted `mesh.elements` ([`crate::fe::MAX_ELEMENTS`]).
pub const MAX_ELEMENTS: usize = crate::fe::MAX_ELEMENTS;

/// Largest accepted `modes.count` and `modes.plant` ([`crate::fe::MAX_MODES`]).
pub const MAX_MODES: usize = crate::fe::MAX_MODES;
