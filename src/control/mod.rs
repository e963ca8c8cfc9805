//! Riccati equations, LQR, fuzzy switching gain, sliding-mode and composite controllers (SPEC §5).

mod discretise;
mod gramian;
mod lqr;
mod riccati;
mod spectrum;

pub use discretise::{expm, zoh};
pub use gramian::{
    controllability_gramian, hac_liu_index, solve_lyapunov, solve_stein, ModalGramian,
};
pub use lqr::{dlqr, lqr, LqrGain};
pub use riccati::{
    care_residual, dare_residual, solve_care, solve_dare, RiccatiSolution, MAX_DOUBLINGS,
    REFINE_STEPS, RESIDUAL_TOL,
};
pub use spectrum::{
    eigenvalues, spectral_abscissa, spectral_radius, uncontrollable_modes, Domain,
    UncontrollableMode, PBH_TOL, STAB_MARGIN,
};
