//! Figures (PNG/SVG through `plotters`), built only with the `plot` feature.
//!
//! - [`sweep`]: one- and two-pair sweep maps;
//! - [`optimize`]: optimiser convergence and search maps;
//! - [`report`]: the study report's Pareto figure;
//! - [`simulate`]: the closed-loop time histories.

pub(crate) mod common;
pub mod optimize;
pub mod report;
pub mod simulate;
pub mod sweep;
