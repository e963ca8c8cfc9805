//! Riccati equations, LQR, fuzzy switching gain, sliding-mode and composite controllers (SPEC §5).
//!
//! - [`Controller`]: the sampled-data controller role; [`NoControl`], [`SmcController`],
//!   [`SmcPztController`], [`CompositeController`];
//! - [`fuzzy_gain`]: the Mamdani switching gain Ψ(S, DS);
//! - [`SlidingMode`]: the fuzzy sliding-mode slow law;
//! - [`PztRateFeedback`]: collocated PZT rate feedback.

mod composite;
mod controller;
mod fuzzy;
mod pzt;
mod smc;

pub use composite::{CompositeController, CompositeDesign};
pub use controller::{Command, Controller, NoControl, Observation};
pub use fuzzy::{aggregated_membership, clip_levels, fuzzy_gain, input_membership, RULES, TERMS};
pub use pzt::{PztRateFeedback, SmcPztController};
pub use smc::{SlidingMode, SlowOutput, SmcController};
