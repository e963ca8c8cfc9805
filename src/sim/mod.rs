//! Sampled-data closed-loop simulation, trajectories and metrics (SPEC §6).
//!
//! - [`Quintic`]: the desired rest-to-rest motion;
//! - [`Rk4`], [`Rhs`], [`PlantRhs`]: the fine integrator and the plant's right-hand side;
//! - [`Etdrk4`]: the exponential integrator (linear part at rest exact), two steps per
//!   control period, opt-in ([`Integration`]);
//! - [`Actuator`], [`Saturation`], [`observe`]: the measurement and actuator stages of
//!   the per-sample loop;
//! - [`Simulator`], [`RunSettings`]: the sampled-data loop (ZOH, saturation, braked
//!   stop, blow-up detection) and its [`Metrics`] and [`TimeHistory`].

mod actuator;
mod evaluation;
mod exponential;
mod integrator;
mod metrics;
mod simulation;
mod system;
mod trajectory;

pub use actuator::{observe, Actuator, Applied, Saturation};
pub use evaluation::{
    build_controller, composite_design, evaluate, plant_and_modes, plant_model, simulate_model,
    EvalWorkspace,
};
pub use exponential::Etdrk4;
pub use integrator::{Rhs, Rk4};
pub use metrics::{Metrics, TimeHistory};
pub use simulation::{Integration, RunSettings, Simulator, ETDRK4_STEPS_PER_PERIOD};
pub use system::PlantRhs;
pub use trajectory::{Quintic, Reference};
