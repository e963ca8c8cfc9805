//! Placement: layout grids, criteria, sweeps and optimisers (SPEC §7).

mod optimise;
pub use optimise::{optimise, Evaluation, Method, OptimiseParams, OptimiseResult, PlacementSpace};
