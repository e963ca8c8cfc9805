//! Linear–quadratic regulator gains (docs/control.md#fast-lqr, fast subsystem).
//!
//! - Discrete ([`dlqr`]): `x_{k+1} = A x_k + B u_k`, `u_k = −K x_k` minimising
//!   `Σ x_kᵀ Q x_k + u_kᵀ R u_k`: `K = (R + BᵀPB)⁻¹ BᵀPA` with P from the DARE.
//! - Continuous ([`lqr`]): `ẋ = A x + B u`, `u = −K x` minimising `∫ xᵀQx + uᵀRu dt`:
//!   `K = R⁻¹ Bᵀ P` with P from the CARE.
//!
//! Both solve the Riccati equation with [`solve_dare`] / [`solve_care`] (structured
//! doubling), so the errors are theirs.

use nalgebra::DMatrix;

use super::gramian::symmetrised;
use super::riccati::{dare_gain, solve_care, solve_dare};
use crate::{Error, Result};

/// An LQR design.
#[derive(Clone, Debug)]
pub struct LqrGain {
    /// State feedback gain `K` (m × n), `u = −K x` (input units per state unit).
    pub k: DMatrix<f64>,
    /// The Riccati solution `P` (n × n, symmetric positive semidefinite).
    pub p: DMatrix<f64>,
    /// Relative Riccati residual of `P` (see [`RiccatiSolution`](super::RiccatiSolution)).
    pub residual: f64,
}

/// Discrete LQR: `K = (R + BᵀPB)⁻¹ BᵀPA` with `P` the stabilising DARE solution.
///
/// Panics on dimension mismatch; errors as [`solve_dare`].
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::{dlqr, spectral_radius};
/// let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.005, 0.1]);
/// let lq = dlqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1))?;
/// assert!(spectral_radius(&(&a - &b * &lq.k)) < 1.0);
/// # Ok::<(), sfm_place::Error>(())
/// ```
#[track_caller]
pub fn dlqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrGain> {
    let sol = solve_dare(a, b, q, r)?;
    let k = dare_gain(a, b, r, &sol.p).ok_or(Error::RiccatiNoConvergence {
        iterations: sol.iterations,
        residual: sol.residual,
    })?;
    Ok(LqrGain {
        k,
        p: sol.p,
        residual: sol.residual,
    })
}

/// Continuous LQR: `K = R⁻¹ Bᵀ P` with `P` the stabilising CARE solution.
///
/// Panics on dimension mismatch; errors as [`solve_care`].
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::lqr;
/// // Double integrator, Q = I, R = 1: K = [1, √3].
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
/// let lq = lqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1))?;
/// assert!((lq.k[(0, 0)] - 1.0).abs() < 1e-12 && (lq.k[(0, 1)] - 3f64.sqrt()).abs() < 1e-12);
/// # Ok::<(), sfm_place::Error>(())
/// ```
#[track_caller]
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrGain> {
    let sol = solve_care(a, b, q, r)?;
    // R was checked positive definite by solve_care.
    let chol = symmetrised(r).cholesky().ok_or_else(|| {
        Error::invalid(
            "control.lqr.r",
            "R must be positive definite (Cholesky failed)",
        )
    })?;
    let k = chol.solve(&(b.transpose() * &sol.p));
    Ok(LqrGain {
        k,
        p: sol.p,
        residual: sol.residual,
    })
}
