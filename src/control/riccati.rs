//! Algebraic Riccati equations by the structured doubling algorithm (SDA).
//!
//! Discrete (DARE), for `x⁺ = A x + B u`, cost `Σ xᵀQx + uᵀRu`:
//!
//! `AᵀPA − P − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q = 0`
//!
//! Continuous (CARE), for `ẋ = A x + B u`, cost `∫ xᵀQx + uᵀRu dt`:
//!
//! `AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0`
//!
//! Both are solved for the stabilising solution `P = Pᵀ ⪰ 0` (closed loop `A − BK` stable).
//!
//! # Method
//! 1. Checks: `R = Rᵀ ≻ 0` and `Q = Qᵀ ⪰ 0` (else [`Error::InvalidParameter`], keys
//!    `control.lqr.r` / `control.lqr.q`); stabilisability of `(A, B)` by the PBH test
//!    (else [`Error::NotStabilisable`] naming each unreachable unstable eigenvalue, its index
//!    in the eigen decomposition of A and its dominant state, see
//!    [`uncontrollable_modes`](super::uncontrollable_modes)).
//! 2. SDA on the symplectic pencil in standard form `(A₀, G₀, H₀)`:
//!    `A_{k+1} = A_k (I + G_k H_k)⁻¹ A_k`, `G_{k+1} = G_k + A_k (I + G_k H_k)⁻¹ G_k A_kᵀ`,
//!    `H_{k+1} = H_k + A_kᵀ H_k (I + G_k H_k)⁻¹ A_k`; `H_k → P` quadratically, with error
//!    `O(ρ(A − BK)^{2^{k+1}})`. No ordered Schur form is needed.
//!    - DARE: `A₀ = A`, `G₀ = B R⁻¹ Bᵀ`, `H₀ = Q`.
//!    - CARE: Cayley transform `λ ↦ (λ + γ)/(λ − γ)` (γ > 0) of the Hamiltonian
//!      `[[A, −G], [−Q, −Aᵀ]]`, `G = B R⁻¹ Bᵀ`: with `A_γ = A − γI`,
//!      `W = A_γ + G A_γ⁻ᵀ Q`: `A₀ = I + 2γ W⁻¹`, `G₀ = 2γ W⁻¹ G A_γ⁻ᵀ`,
//!      `H₀ = 2γ W⁻ᵀ Q A_γ⁻¹`. γ minimises the largest mapped modulus over the
//!      Hamiltonian's stable eigenvalues (64 log-spaced candidates); a Hamiltonian eigenvalue
//!      on the imaginary axis means a boundary mode that Q does not see (no stabilising
//!      solution, [`Error::NotStabilisable`]).
//! 3. Up to [`REFINE_STEPS`] Newton steps on the residual (Kleinman for the CARE:
//!    `A_cᵀ Δ + Δ A_c + Res = 0`; Hewer for the DARE: `A_cᵀ Δ A_c − Δ + Res = 0`), kept only
//!    while they reduce the residual.
//! 4. Acceptance: relative residual `‖Res‖_F / Σ‖term‖_F` below [`RESIDUAL_TOL`] (= 1e-9,
//!    docs/control.md#riccati-equation-and-gain) and a strictly stable closed loop; else [`Error::RiccatiNoConvergence`] /
//!    [`Error::NotStabilisable`].
//!
//! # References
//! - E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, "A structure-preserving doubling algorithm for
//!   continuous-time algebraic Riccati equations", Linear Algebra Appl. 396, 2005, 55–80.
//! - E. K.-W. Chu, H.-Y. Fan, W.-W. Lin, C.-S. Wang, "Structure-preserving algorithms for
//!   periodic discrete-time algebraic Riccati equations", Int. J. Control 77(8), 2004.
//! - D. L. Kleinman, "On an iterative technique for Riccati equation computations",
//!   IEEE Trans. Autom. Control 13(1), 1968, 114–115; G. Hewer, ibid. 16(4), 1971, 382–384.
#![allow(non_snake_case)]

use nalgebra::{Complex, DMatrix};

use super::gramian::{solve_stein, solve_sylvester_transposed, symmetrised};
use super::spectrum::{check_stabilisable, eigenvalues, Domain, STAB_MARGIN};
use crate::{Error, Result};

/// Largest accepted relative residual of a Riccati solution (docs/control.md#riccati-equation-and-gain).
pub const RESIDUAL_TOL: f64 = 1e-9;
/// Maximum number of doubling steps (each squares the error factor: 60 steps cover a
/// closed-loop spectral radius up to 1 − 1e-16).
pub const MAX_DOUBLINGS: usize = 60;
/// Maximum number of Newton refinement steps after the doubling.
pub const REFINE_STEPS: usize = 3;
/// The doubling stops when `‖H_{k+1} − H_k‖_F ≤ SDA_STEP_TOL ‖H_{k+1}‖_F`.
const SDA_STEP_TOL: f64 = 1e-14;
/// Residual below which refinement is skipped (round-off level).
const REFINE_BELOW: f64 = 1e-14;

/// A solution of an algebraic Riccati equation.
#[derive(Clone, Debug)]
pub struct RiccatiSolution {
    /// The stabilising solution `P = Pᵀ ⪰ 0` (units: cost per state², e.g. J/m² for a
    /// quadratic cost in metres).
    pub p: DMatrix<f64>,
    /// Relative residual `‖Res(P)‖_F / (sum of the Frobenius norms of the equation's terms)`.
    pub residual: f64,
    /// Doubling steps plus Newton refinement steps taken.
    pub iterations: usize,
}

/// Relative DARE residual of `P`:
/// `‖AᵀPA − P − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q‖_F / (‖AᵀPA‖ + ‖P‖ + ‖AᵀPB(R+BᵀPB)⁻¹BᵀPA‖ + ‖Q‖)`.
/// Returns `+∞` if `R + BᵀPB` is singular. Panics on dimension mismatch.
#[track_caller]
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    check_dims(a, b, q, r);
    dare_residual_matrix(a, b, q, r, p).map_or(f64::INFINITY, |(_, rel)| rel)
}

/// Relative CARE residual of `P`:
/// `‖AᵀP + PA − PBR⁻¹BᵀP + Q‖_F / (‖AᵀP‖ + ‖PA‖ + ‖PBR⁻¹BᵀP‖ + ‖Q‖)`.
/// Returns `+∞` if `R` is singular. Panics on dimension mismatch.
#[track_caller]
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    check_dims(a, b, q, r);
    match r.clone().cholesky() {
        Some(ch) => {
            let g = b * ch.solve(&b.transpose());
            care_residual_matrix(a, &g, q, p).1
        }
        None => f64::INFINITY,
    }
}

/// Solves the discrete algebraic Riccati equation
/// `AᵀPA − P − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q = 0` for the stabilising `P` (see the module docs).
///
/// `A` n×n, `B` n×m, `Q` n×n symmetric ⪰ 0, `R` m×m symmetric ≻ 0. Panics on dimension
/// mismatch. Errors: [`Error::InvalidParameter`] (R not positive definite, Q not symmetric
/// positive semidefinite, non-finite data), [`Error::NotStabilisable`],
/// [`Error::RiccatiNoConvergence`].
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::solve_dare;
/// // Scalar a = 2, b = q = r = 1: P² − 4P − 1 = 0 → P = 2 + √5.
/// let one = DMatrix::from_element(1, 1, 1.0);
/// let sol = solve_dare(&DMatrix::from_element(1, 1, 2.0), &one, &one, &one)?;
/// assert!((sol.p[(0, 0)] - (2.0 + 5f64.sqrt())).abs() < 1e-12 && sol.residual < 1e-9);
/// # Ok::<(), sfm_place::Error>(())
/// ```
#[track_caller]
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution> {
    check_dims(a, b, q, r);
    let r_chol = check_weights(a, b, q, r)?;
    check_stabilisable(a, b, Domain::Discrete)?;
    let g = symmetrised(&(b * r_chol.solve(&b.transpose())));
    let (p, doublings) = sda(a.clone(), g.clone(), q.clone())?;
    let residual_of = |p: &DMatrix<f64>| dare_residual_matrix(a, b, q, r, p);
    // Hewer–Newton step: A_cᵀ Δ A_c − Δ + Res(P) = 0, A_c = A − BK(P).
    let hewer = |p: &DMatrix<f64>, res: &DMatrix<f64>| {
        let k = dare_gain(a, b, r, p)?;
        let ac = a - b * &k;
        solve_stein(&ac.transpose(), res).ok()
    };
    let mut sol = refine(p, doublings, REFINE_STEPS, residual_of, hewer);
    if !dare_closed_loop_stable(a, b, r, &sol.p) {
        // SDA from H₀ = Q finds the stabilising solution only when (Q, A) is detectable.
        // Otherwise (a stable-but-unweighted or an unstable-but-unweighted mode) start from
        // the stabilising solution of a regularised problem, Q + δI, and run Hewer's Newton
        // iteration on the original one: it keeps the closed loop stable and converges to
        // the stabilising solution when one exists.
        let q_reg = regularised(a, &g, q);
        let (p0, d0) = sda(a.clone(), g, q_reg)?;
        sol = refine(
            p0,
            doublings + d0,
            FALLBACK_NEWTON_STEPS,
            residual_of,
            hewer,
        );
    }
    let sol = converged(sol)?;
    let k = dare_gain(a, b, r, &sol.p).ok_or_else(|| no_convergence(&sol))?;
    check_closed_loop(&(a - b * k), Domain::Discrete)?;
    Ok(sol)
}

/// Solves the continuous algebraic Riccati equation `AᵀP + PA − PBR⁻¹BᵀP + Q = 0` for the
/// stabilising `P` (SDA after a Cayley transform, then Newton–Kleinman refinement; see the
/// module docs).
///
/// Dimensions, panics and errors as [`solve_dare`].
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::solve_care;
/// // Double integrator, Q = I, R = 1: P = [[√3, 1], [1, √3]].
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
/// let sol = solve_care(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1))?;
/// assert!((sol.p[(0, 0)] - 3f64.sqrt()).abs() < 1e-12 && (sol.p[(0, 1)] - 1.0).abs() < 1e-12);
/// # Ok::<(), sfm_place::Error>(())
/// ```
#[track_caller]
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution> {
    check_dims(a, b, q, r);
    let n = a.nrows();
    let r_chol = check_weights(a, b, q, r)?;
    check_stabilisable(a, b, Domain::Continuous)?;
    let g = symmetrised(&(b * r_chol.solve(&b.transpose())));
    if n == 0 {
        return Ok(RiccatiSolution {
            p: DMatrix::zeros(0, 0),
            residual: 0.0,
            iterations: 0,
        });
    }
    let (p, doublings) = care_sda(a, &g, q)?;
    let residual_of = |p: &DMatrix<f64>| Some(care_residual_matrix(a, &g, q, p));
    // Newton–Kleinman step: A_cᵀ Δ + Δ A_c + Res(P) = 0, A_c = A − GP.
    let kleinman = |p: &DMatrix<f64>, res: &DMatrix<f64>| {
        let ac = a - &g * p;
        solve_sylvester_transposed(&ac.transpose(), res).ok()
    };
    let mut sol = refine(p, doublings, REFINE_STEPS, residual_of, kleinman);
    if !spectral_abscissa_below_boundary(&(a - &g * &sol.p)) {
        // (Q, A) not detectable: see solve_dare.
        let (p0, d0) = care_sda(a, &g, &regularised(a, &g, q))?;
        sol = refine(
            p0,
            doublings + d0,
            FALLBACK_NEWTON_STEPS,
            residual_of,
            kleinman,
        );
    }
    let sol = converged(sol)?;
    check_closed_loop(&(a - &g * &sol.p), Domain::Continuous)?;
    Ok(sol)
}

/// Maximum number of Newton steps from a regularised start (undetectable `(Q, A)`).
const FALLBACK_NEWTON_STEPS: usize = 60;

/// The weight `Q + δI` of the regularised start, δ = 1e-6 of the natural scale of the
/// quadratic term, `‖Q‖ + (1 + ‖A‖)² / ‖G‖` (P ~ ‖A‖/‖G‖ makes `PGP ~ ‖A‖²/‖G‖`).
fn regularised(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    let an = a.norm();
    let gn = g.norm().max(f64::MIN_POSITIVE);
    let delta = 1e-6 * (q.norm() + (1.0 + an) * (1.0 + an) / gn);
    q + DMatrix::identity(a.nrows(), a.nrows()) * delta
}

/// `sol` if its residual is below [`RESIDUAL_TOL`], else [`Error::RiccatiNoConvergence`].
fn converged(sol: RiccatiSolution) -> Result<RiccatiSolution> {
    if sol.residual.is_nan() || sol.residual >= RESIDUAL_TOL {
        return Err(no_convergence(&sol));
    }
    Ok(sol)
}

/// [`Error::RiccatiNoConvergence`] with the iterations and residual of `sol`.
fn no_convergence(sol: &RiccatiSolution) -> Error {
    Error::RiccatiNoConvergence {
        iterations: sol.iterations,
        residual: sol.residual,
    }
}

fn spectral_abscissa_below_boundary(ac: &DMatrix<f64>) -> bool {
    eigenvalues(ac).is_ok_and(|ev| ev.iter().all(|&l| Domain::Continuous.is_stable(l)))
}

fn dare_closed_loop_stable(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> bool {
    dare_gain(a, b, r, p).is_some_and(|k| {
        eigenvalues(&(a - b * k)).is_ok_and(|ev| ev.iter().all(|&l| Domain::Discrete.is_stable(l)))
    })
}

/// Newton refinement of `P`: at most `steps` steps `P ← sym(P + Δ)`, `Δ = step(P, Res(P))`,
/// stopping at round-off level ([`REFINE_BELOW`]), when `residual_of` (`(Res, relative
/// residual)`) or `step` fails, or when a step does not reduce the relative residual.
/// `iterations` counts the steps taken on top of the given ones.
fn refine(
    p: DMatrix<f64>,
    mut iterations: usize,
    steps: usize,
    residual_of: impl Fn(&DMatrix<f64>) -> Option<(DMatrix<f64>, f64)>,
    step: impl Fn(&DMatrix<f64>, &DMatrix<f64>) -> Option<DMatrix<f64>>,
) -> RiccatiSolution {
    let mut p = symmetrised(&p);
    let mut current = residual_of(&p);
    let mut residual = current.as_ref().map_or(f64::INFINITY, |(_, rel)| *rel);
    for _ in 0..steps {
        if residual <= REFINE_BELOW {
            break;
        }
        let Some((res, _)) = current.take() else {
            break;
        };
        let Some(delta) = step(&p, &res) else {
            break;
        };
        let candidate = symmetrised(&(&p + delta));
        let next = residual_of(&candidate);
        let cand_res = next.as_ref().map_or(f64::INFINITY, |(_, rel)| *rel);
        if cand_res < residual {
            p = candidate;
            residual = cand_res;
            current = next;
            iterations += 1;
        } else {
            break;
        }
    }
    RiccatiSolution {
        p,
        residual,
        iterations,
    }
}

/// CARE by SDA after the Cayley transform: Hamiltonian check, shift, start, doubling.
fn care_sda(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<(DMatrix<f64>, usize)> {
    let n = a.nrows();
    // Hamiltonian spectrum: detectability check and the Cayley shift.
    let mut ham = DMatrix::<f64>::zeros(2 * n, 2 * n);
    ham.view_mut((0, 0), (n, n)).copy_from(a);
    ham.view_mut((0, n), (n, n)).copy_from(&(-g));
    ham.view_mut((n, 0), (n, n)).copy_from(&(-q));
    ham.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let ham_eig = eigenvalues(&ham)?;
    if let Some(l) = ham_eig
        .iter()
        .find(|l| l.re.abs() <= STAB_MARGIN * l.norm().max(1.0))
    {
        return Err(Error::NotStabilisable {
            reason: format!(
                "the Hamiltonian has the eigenvalue {:.6e} {:+.6e}i on the imaginary axis: a mode \
                 of A on the imaginary axis is not seen by Q (not detectable)",
                l.re, l.im
            ),
        });
    }
    let stable: Vec<Complex<f64>> = ham_eig.into_iter().filter(|l| l.re < 0.0).collect();
    let mut gamma = cayley_shift(&stable);
    let eye = DMatrix::<f64>::identity(n, n);
    for _ in 0..4 {
        if let Some((a0, g0, h0)) = cayley_start(a, g, q, gamma, &eye) {
            return sda(a0, g0, h0);
        }
        gamma *= 1.37; // A − γI or W singular for this γ: move off it.
    }
    Err(Error::RiccatiNoConvergence {
        iterations: 0,
        residual: f64::INFINITY,
    })
}

/// The discrete LQR gain `K = (R + BᵀPB)⁻¹ BᵀPA`, `None` if `R + BᵀPB` is not positive definite.
pub(crate) fn dare_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let bp = b.transpose() * p;
    let s = symmetrised(&(r + &bp * b));
    Some(s.cholesky()?.solve(&(bp * a)))
}

/// `(Res, relative residual)` of the DARE; `None` if `R + BᵀPB` is singular.
fn dare_residual_matrix(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Option<(DMatrix<f64>, f64)> {
    let at_p = a.transpose() * p;
    let at_p_a = &at_p * a;
    let at_p_b = &at_p * b;
    let s = r + b.transpose() * p * b;
    let gain = s.lu().solve(&at_p_b.transpose())?; // (R + BᵀPB)⁻¹ BᵀPA
    let coupling = &at_p_b * gain;
    let res = &at_p_a - p - &coupling + q;
    let denom = at_p_a.norm() + p.norm() + coupling.norm() + q.norm();
    let rel = if denom > 0.0 { res.norm() / denom } else { 0.0 };
    rel.is_finite().then_some((symmetrised(&res), rel))
}

/// `(Res, relative residual)` of the CARE with `G = B R⁻¹ Bᵀ`.
fn care_residual_matrix(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> (DMatrix<f64>, f64) {
    let at_p = a.transpose() * p;
    let p_a = p * a;
    let pgp = p * g * p;
    let res = &at_p + &p_a - &pgp + q;
    let denom = at_p.norm() + p_a.norm() + pgp.norm() + q.norm();
    let rel = if denom > 0.0 { res.norm() / denom } else { 0.0 };
    (
        symmetrised(&res),
        if rel.is_finite() { rel } else { f64::INFINITY },
    )
}

/// The structured doubling iteration on `(A₀, G₀, H₀)`; returns `(lim H_k, steps)`.
fn sda(
    mut ak: DMatrix<f64>,
    mut gk: DMatrix<f64>,
    mut hk: DMatrix<f64>,
) -> Result<(DMatrix<f64>, usize)> {
    let n = ak.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut change = f64::INFINITY;
    for k in 1..=MAX_DOUBLINGS {
        let w = &eye + &gk * &hk;
        let lu = w.lu();
        let (Some(w_a), Some(w_g)) = (lu.solve(&ak), lu.solve(&gk)) else {
            return Err(Error::RiccatiNoConvergence {
                iterations: k,
                residual: change,
            });
        };
        let h_next = symmetrised(&(&hk + ak.transpose() * &hk * &w_a));
        let g_next = symmetrised(&(&gk + &ak * w_g * ak.transpose()));
        let a_next = &ak * w_a;
        let h_norm = h_next.norm();
        change = (&h_next - &hk).norm() / h_norm.max(f64::MIN_POSITIVE);
        if !h_norm.is_finite() || !change.is_finite() {
            return Err(Error::RiccatiNoConvergence {
                iterations: k,
                residual: f64::INFINITY,
            });
        }
        hk = h_next;
        gk = g_next;
        ak = a_next;
        if change <= SDA_STEP_TOL {
            return Ok((hk, k));
        }
    }
    // Not converged by the step test: the caller's residual check decides.
    Ok((hk, MAX_DOUBLINGS))
}

/// The Cayley shift γ > 0 minimising `max_i |(λ_i + γ)/(λ_i − γ)|` over the stable
/// Hamiltonian eigenvalues λ_i (searched on 64 log-spaced points in `[min|λ|, max|λ|]`).
fn cayley_shift(stable: &[Complex<f64>]) -> f64 {
    let lo = stable
        .iter()
        .map(|l| l.norm())
        .fold(f64::INFINITY, f64::min);
    let hi = stable.iter().map(|l| l.norm()).fold(0.0, f64::max);
    if !(lo.is_finite() && lo > 0.0 && hi > 0.0) {
        return 1.0;
    }
    let worst = |gamma: f64| {
        stable
            .iter()
            .map(|&l| ((l + gamma) / (l - gamma)).norm())
            .fold(0.0, f64::max)
    };
    let (mut best, mut best_val) = (lo, worst(lo));
    let steps = 64;
    for i in 1..=steps {
        let gamma = lo * (hi / lo).powf(i as f64 / steps as f64);
        let val = worst(gamma);
        if val < best_val {
            best = gamma;
            best_val = val;
        }
    }
    best
}

/// SDA start `(A₀, G₀, H₀)` for the CARE at shift γ; `None` if `A − γI` or `W` is singular.
fn cayley_start(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    gamma: f64,
    eye: &DMatrix<f64>,
) -> Option<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
    let a_g = a - eye * gamma;
    let a_g_lu = a_g.clone().lu();
    let a_gt_lu = a_g.transpose().lu();
    let agt_inv_q = a_gt_lu.solve(q)?; // A_γ⁻ᵀ Q
    let ag_inv_g = a_g_lu.solve(g)?; // A_γ⁻¹ G, so G A_γ⁻ᵀ = (A_γ⁻¹ G)ᵀ
    let w = &a_g + g * &agt_inv_q;
    let w_inv = w.lu().try_inverse()?;
    let a0 = eye + &w_inv * (2.0 * gamma);
    let g0 = symmetrised(&(&w_inv * ag_inv_g.transpose() * (2.0 * gamma)));
    let h0 = symmetrised(&(w_inv.transpose() * agt_inv_q.transpose() * (2.0 * gamma)));
    let finite = a0
        .iter()
        .chain(g0.iter())
        .chain(h0.iter())
        .all(|v| v.is_finite());
    finite.then_some((a0, g0, h0))
}

/// Closed loop must be strictly stable; otherwise no stabilising solution was found.
fn check_closed_loop(ac: &DMatrix<f64>, domain: Domain) -> Result<()> {
    let eig = eigenvalues(ac)?;
    if let Some((i, l)) = eig.iter().enumerate().find(|(_, &l)| !domain.is_stable(l)) {
        return Err(Error::NotStabilisable {
            reason: format!(
                "closed-loop eigenvalue #{i}, λ = {:.6e} {:+.6e}i, is not stable: a mode on the \
                 stability boundary is not seen by Q (not detectable)",
                l.re, l.im
            ),
        });
    }
    Ok(())
}

#[track_caller]
fn check_dims(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) {
    let n = a.nrows();
    let m = b.ncols();
    assert!(a.is_square(), "A is {}×{}", a.nrows(), a.ncols());
    assert_eq!(b.nrows(), n, "B has {} rows, A is {n}×{n}", b.nrows());
    assert!(
        q.nrows() == n && q.ncols() == n,
        "Q is {}×{}, expected {n}×{n}",
        q.nrows(),
        q.ncols()
    );
    assert!(
        r.nrows() == m && r.ncols() == m,
        "R is {}×{}, expected {m}×{m}",
        r.nrows(),
        r.ncols()
    );
}

/// Validates the weights; returns the Cholesky factor of R.
fn check_weights(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "control.lqr",
            "the system matrices A, B have non-finite entries",
        ));
    }
    let sym_tol = |m: &DMatrix<f64>| 1e-12 * m.norm().max(f64::MIN_POSITIVE);
    if r.iter().any(|v| !v.is_finite()) || (r - r.transpose()).norm() > sym_tol(r) {
        return Err(Error::invalid(
            "control.lqr.r",
            "R must be finite and symmetric",
        ));
    }
    if q.iter().any(|v| !v.is_finite()) || (q - q.transpose()).norm() > sym_tol(q) {
        return Err(Error::invalid(
            "control.lqr.q",
            "Q must be finite and symmetric",
        ));
    }
    if q.nrows() > 0 {
        let min_q = symmetrised(q).symmetric_eigenvalues().min();
        if min_q < -1e-12 * q.norm() {
            return Err(Error::invalid(
                "control.lqr.q",
                format!("Q must be positive semidefinite (smallest eigenvalue {min_q:e})"),
            ));
        }
    }
    let chol = symmetrised(r).cholesky().ok_or_else(|| {
        Error::invalid(
            "control.lqr.r",
            "R must be positive definite (Cholesky failed)",
        )
    })?;
    Ok(chol)
}
