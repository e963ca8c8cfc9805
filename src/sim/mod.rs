//! Sampled-data closed-loop simulation, trajectories and metrics (SPEC §6).

mod integrator;
mod system;
mod trajectory;

pub use integrator::{Rhs, Rk4};
pub use system::PlantRhs;
pub use trajectory::{Quintic, Reference};
