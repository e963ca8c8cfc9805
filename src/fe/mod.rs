//! Euler–Bernoulli beam finite elements with PZT pair sections, modal solution (docs/model.md#beam-finite-elements).
//!
//! # Model
//! Hermite cubic elements (DOFs `w, w'` per node), consistent mass; each element is bare
//! (`EI_b`, `m_b`) or fully under a pair (composite `EI`, `m`, see [`crate::model`]). The
//! generalized eigenproblem `K φ = λ M φ`, `λ = ω²`, has banded K, M (half-bandwidth 3).
//! Tip mass `m_L` on `w(L)`, rotary inertia `J_L` on `w'(L)`.
//!
//! Boundaries: [`Boundary::Clamped`](crate::model::Boundary): `w(0) = w'(0) = 0`;
//! [`Boundary::Hub`](crate::model::Boundary): the hub angle θ is an extra DOF with
//! `M_θθ = J_h + ∫ m (r+x)² dx + m_L (r+L)² + J_L`,
//! `M_θw = ∫ m (r+x) N dx + m_L (r+L) N(L) + J_L N'(L)`, no stiffness; the rigid mode
//! (λ = 0) is not a vibration mode: θ is condensed out, which leaves exactly the λ ≠ 0.
//!
//! # Solvers
//! - [`ModalSolver`]: shift-invert Lanczos (σ = 0) on `K⁻¹ M`, with `K⁻¹` applied by the
//!   flexibility sweeps of the clamped beam (`K = Bᵀ D B`, no assembled or factored K) and
//!   θ condensed out of M for the hub; O(N) per candidate, lowest eigenvalues to rounding
//!   level up to the finest meshes; residual and M-orthonormality checked.
//! - [`exact::frequencies`]: transfer-matrix solution of the stepped beam, the FE's
//!   independent reference (a scan and bisection, one solve at a time).
//! - [`TransferSolver`]: the same transfer-matrix model, orthonormalised for conditioning,
//!   with a Wittrick–Williams mode count that certifies each root and a warm start from
//!   the previous layout: the sweeps' default frequency method (≈ µs per layout).
//! - [`crate::linalg::dense_generalized_eigen`]: dense faer solve, a loose cross-check.
//!
//! Main types: [`Mesh`], [`Modes`], [`ShapeValue`], [`ModalSolver`], [`TransferSolver`].

mod assembly;
mod eigen;
mod element;
pub mod exact;
mod flexibility;
mod mesh;
mod modal;
mod transfer;

pub use assembly::Assembled;
pub(crate) use eigen::dot;
pub use mesh::{Mesh, MAX_ELEMENTS};
pub use modal::{modal_checks, ModalChecks, ModalSolver, Modes, ShapeValue, MAX_MODES};
pub use transfer::TransferSolver;

/// Element matrices and Hermite shape functions (re-exported for tests and other modules).
pub mod elements {
    pub use super::element::{hub_coupling, mass, shape, stiffness};
}
