//! Sampled-data closed-loop simulation, trajectories and metrics (docs/simulation.md#scenario).
//!
//! - [`Quintic`]: the desired rest-to-rest motion;
//! - [`Rk4`], [`Rhs`], [`PlantRhs`]: the fine integrator and the plant's right-hand side;
//! - [`Etdrk4`]: the exponential integrator (linear part at rest exact), two steps per
//!   control period, opt-in ([`Integration`]);
//! - [`Actuator`], [`Saturation`], [`observe`]: the measurement and actuator stages of
//!   the per-sample loop;
//! - [`Simulator`], [`RunSettings`]: the sampled-data loop (ZOH, saturation, braked
//!   stop, blow-up detection) and its [`Metrics`] and [`TimeHistory`];
//! - [`SensorBank`], [`NoiseSource`]: the rig's sensors on the plant, seeded noise;
//! - [`plant_model`], [`build_controller`], [`evaluate`], [`EvalWorkspace`]: the study →
//!   FE modes → reduced model → controller factory and one closed-loop evaluation.
//! - [`OutputFeedback`]: sensors plus Kalman filter as the measurement stage (output
//!   feedback), [`Drives`]: saturation plus drive lags as the actuator stage.

mod actuator_stage;
mod evaluation;
mod exponential;
mod health;
mod integrator;
mod metrics;
mod output_feedback;
mod sensors;
mod simulation;
mod system;

pub use actuator_stage::{observe, Actuator, Applied, Drives, Saturation};
pub use evaluation::{
    build_controller, closed_loop, composite_design, evaluate, layout_index, plant_and_modes,
    plant_model, simulate_model, EvalWorkspace, LoopRun, ObserverRun,
};
pub use exponential::Etdrk4;
pub use health::{check_loop, MARGINAL_RADIUS_TOL};
pub use integrator::{Rhs, Rk4};
pub use metrics::{Metrics, TimeHistory};
pub use output_feedback::{EstimationError, OutputFeedback};
pub use sensors::{NoiseSource, SensorBank};
pub use simulation::{Integration, RunSettings, Simulator, ETDRK4_STEPS_PER_PERIOD};
pub use system::PlantRhs;
