//! Riccati equations, LQR, fuzzy switching gain, sliding-mode and composite controllers (docs/control.md#controllers).
//!
//! - [`Controller`]: the sampled-data controller role; [`NoControl`], [`SmcController`],
//!   [`SmcPztController`], [`CompositeController`];
//! - [`fuzzy_gain`]: the Mamdani switching gain Ψ(S, DS) ([`fuzzy_gain_exact`]: its reference);
//! - [`SlidingMode`]: the fuzzy sliding-mode slow law;
//! - [`PztRateFeedback`]: collocated PZT rate feedback;
//! - [`OutputModel`]: the sensors' output matrices; [`Estimator`]: steady-state Kalman
//!   filter (current form); [`ActuatorBank`], [`Lag`]: drive lags and slew limits;
//! - [`sampled_loop`]: spectral radius of the linearised sampled loop with estimator,
//!   spillover modes and drive lags.

mod composite;
mod controller;
mod discretise;
mod drive_lag;
mod estimator;
mod fuzzy;
mod gramian;
mod lane_law;
mod lanes;
mod lqr;
mod output;
mod pzt;
mod reference;
mod riccati;
mod sampled_loop;
mod smc;
mod spectrum;

pub use composite::{CompositeController, CompositeDesign};
pub use controller::{Command, Controller, NoControl, Observation};
pub use discretise::{expm, zoh};
pub use drive_lag::{ActuatorBank, Lag};
pub use estimator::{Estimator, EstimatorForm};
pub use fuzzy::{
    aggregated_membership, clip_levels, fuzzy_gain, fuzzy_gain_exact, input_membership, RULES,
    TERMS,
};
pub use gramian::{
    controllability_gramian, hac_liu_index, solve_lyapunov, solve_stein, ModalGramian,
};
pub use lane_law::{lane_terms, FastTerms, LaneCommand, LaneLaw, LaneTerms};
pub use lanes::{Lane, LawValue, LANES};
pub use lqr::{dlqr, lqr, LqrGain};
pub use output::{OutputModel, SensorKind};
pub use pzt::{PztRateFeedback, SmcPztController};
pub use reference::{Quintic, Reference};
pub use riccati::{
    care_residual, dare_residual, solve_care, solve_dare, RiccatiSolution, MAX_DOUBLINGS,
    REFINE_STEPS, RESIDUAL_TOL,
};
pub use sampled_loop::{
    locked_beam, sampled_loop, sampled_loop_after_stop, AfterStopFilter, Feedback, SampledLoop,
};
pub use smc::{SlidingMode, SlowOutput, SmcController};
pub use spectrum::{
    eigenvalues, spectral_abscissa, spectral_radius, uncontrollable_modes, Domain,
    UncontrollableMode, PBH_TOL, STAB_MARGIN,
};
