//! # sfm-place
//!
//! Placement of piezoelectric (PZT) actuator pairs on a single flexible manipulator — a
//! motor-driven hub carrying a thin beam with a tip mass — and closed-loop proof of the
//! choice.
//!
//! The chain, bottom to top (dependencies only point down):
//!
//! - [`model`]: beam, hub, tip, actuator data and the pair [`model::Layout`]; the rig's
//!   sensors and drive dynamics ([`model::SensorSettings`], [`model::ActuatorDynamics`]);
//! - [`fe`]: Euler–Bernoulli finite elements with PZT pair sections, an O(N)
//!   shift-invert Lanczos eigensolver on flexibility sweeps, and the exact stepped-beam
//!   solver that checks it;
//! - [`control`]: Riccati/LQR, fuzzy switching gain, sliding mode, composite controller;
//!   sensor output model, steady-state Kalman estimator, drive lags, sampled-loop radius;
//! - [`dynamics`]: the reduced rigid–flexible (assumed-modes) model and its
//!   singular-perturbation split;
//! - [`sim`]: sampled-data closed-loop simulation and its metrics;
//! - [`placement`]: grid sweeps, criteria and optimisers over pair layouts;
//! - [`io`]: study files, result files (atomic), plots.
//!
//! Units are SI everywhere (m, kg, s, N, V, Pa, rad, Hz).
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

pub mod control;
pub mod dynamics;
pub mod error;
pub mod fe;
pub mod io;
pub mod linalg;
pub mod model;
pub mod placement;
pub mod sim;

pub use error::{Error, Result};
