//! Reduced rigid–flexible (assumed-modes) model and its singular-perturbation split (docs/model.md#reduced-rigid-flexible-model, docs/model.md#singular-perturbation-split).
//!
//! - [`ReducedModel`]: the data of the reduced model, with the nonlinear equations of
//!   motion ([`ReducedModel::accelerations`]), energy, and the impulsive hub lock;
//! - [`SlowFastSplit`]: `N = M(0)⁻¹` partitions, ε, quasi-static deflection and the fast
//!   subsystem (Â, B̂) of docs/model.md#fast-subsystem.

mod assumed_modes;
mod hub_coupling;
mod linear;
mod perturbation;
mod reduced;
mod rigid_flexible;
pub use hub_coupling::{hub_coupling, HubCoupling};
pub use perturbation::SlowFastSplit;
pub use reduced::ReducedModel;
