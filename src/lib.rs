//! # sfm-place
//!
//! Placement of piezoelectric (PZT) actuator pairs on a single flexible manipulator — a
//! motor-driven hub carrying a thin beam with a tip mass — and closed-loop proof of the
//! choice.
//!
//! The layers, bottom to top (dependencies only point down; `error` and `linalg` are
//! used everywhere; see `ARCHITECTURE.md` for the data flow):
//!
//! - [`model`]: beam, hub, tip, actuator data and the pair [`model::Layout`]; the rig's
//!   sensors and drive dynamics ([`model::SensorSettings`], [`model::ActuatorDynamics`]);
//! - [`fe`]: Euler–Bernoulli finite elements with PZT pair sections, an O(N)
//!   shift-invert Lanczos eigensolver on flexibility sweeps, and the exact stepped-beam
//!   solver that checks it;
//! - [`dynamics`]: the reduced rigid–flexible (assumed-modes) model and its
//!   singular-perturbation split;
//! - [`control`]: the desired motion, Riccati/LQR, fuzzy switching gain, sliding mode,
//!   composite controller; sensor output model, steady-state Kalman estimator, drive lags
//!   and the sampled-loop radius with the estimator;
//! - [`sim`]: sampled-data closed-loop simulation and its metrics; the study → plant →
//!   controller factory and one closed-loop evaluation ([`sim::evaluate`]); lockstep
//!   runs of several candidates at once ([`sim::Lockstep`]);
//! - [`placement`]: grid sweeps, criteria and optimisers over pair layouts;
//! - [`config`]: the study file (parse, overrides, validation, resolved study);
//! - [`output`]: result files written atomically, CSV tables, the number format; the
//!   sweep file and `sweep.json`; the result data of a study and of a `simulate` run;
//! - [`report`]: the study report (Markdown and self-contained HTML);
//! - `plot` (feature `plot`): every figure;
//! - [`workflow`]: what each command does — `modes`, `simulate`, `sweep`, `merge`,
//!   `optimize`, the study pipeline and its sensitivity stage.
//!
//! The binary (`src/main.rs`, `src/cli/`) parses flags, calls one workflow function per
//! command and prints.
//!
//! Units are SI everywhere (m, kg, s, N, V, Pa, rad, Hz).
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod config;
pub mod control;
pub mod dynamics;
pub mod error;
pub mod fe;
pub mod linalg;
pub mod model;
pub mod output;
pub mod placement;
#[cfg(feature = "plot")]
pub mod plot;
pub mod report;
pub mod sim;
pub mod workflow;

pub use error::{Error, Param, Result};
