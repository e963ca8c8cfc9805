//! Sampled-data closed-loop simulation, trajectories and metrics (SPEC §6).
//!
//! - [`Quintic`]: the desired rest-to-rest motion;
//! - [`Rk4`], [`Rhs`], [`PlantRhs`]: the integrator and the plant's right-hand side;
//! - [`Simulator`], [`RunSettings`]: the sampled-data loop (ZOH, saturation, braked
//!   stop, blow-up detection) and its [`Metrics`] and [`TimeHistory`];
//! - [`SensorBank`], [`NoiseSource`]: the rig's sensors on the plant, seeded noise.

mod health;
mod integrator;
mod metrics;
mod sensors;
mod simulation;
mod system;

pub use health::{check_loop, MARGINAL_RADIUS_TOL};
pub use integrator::{Rhs, Rk4};
pub use metrics::{Metrics, TimeHistory};
pub use sensors::{NoiseSource, SensorBank};
pub use simulation::{RunSettings, Simulator};
pub use system::PlantRhs;
