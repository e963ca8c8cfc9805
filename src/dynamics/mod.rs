//! Reduced rigid–flexible (assumed-modes) model and its singular-perturbation split (SPEC §4, §5).

mod reduced;
pub use reduced::ReducedModel;
