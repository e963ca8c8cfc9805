//! Lyapunov and Stein equations, controllability Gramians and the Hac–Liu index.
//!
//! - Continuous Lyapunov `A X + X Aᵀ + Q = 0` ([`solve_lyapunov`]): real Bartels–Stewart.
//!   With the real Schur form `A = U T Uᵀ` (T upper quasi-triangular, 1×1 and 2×2 diagonal
//!   blocks) and `C = Uᵀ Q U`, `Y = Uᵀ X U` solves `T Y + Y Tᵀ = −C`, swept block by block
//!   from the bottom right: `T_ii Y_ij + Y_ij T_jjᵀ = −C_ij − Σ_{k>i} T_ik Y_kj − Σ_{k>j} Y_ik T_jkᵀ`,
//!   each a Kronecker system of at most 4 unknowns. Cost O(n³), memory O(n²); chosen over a
//!   Kronecker solve (n² unknowns: 1600 for 40 states) and over sign/Smith iterations (whose
//!   accuracy degrades with the conditioning of A). Unique solution iff `λ_i + λ_j ≠ 0`.
//! - Discrete Lyapunov (Stein) `A X Aᵀ − X + Q = 0` ([`solve_stein`]): Smith's doubling
//!   `X ← X + A_k X A_kᵀ`, `A_{k+1} = A_k²` for `ρ(A) < 1` (quadratic convergence).
//! - Controllability Gramian `W_c = ∫_0^∞ e^{At} B Bᵀ e^{Aᵀt} dt`, i.e. `A W + W Aᵀ + B Bᵀ = 0`.
//! - Hac–Liu index on the damped modal model (`ẋ = A x + B u`, `x = [q; q']` of n modes,
//!   `A = [[0, I], [−Ω², −2ZΩ]]`, `B = [[0], [g_q]]`):
//!   `index = (Σ λ_i(W_c)) · (Π λ_i(W_c))^{1/(2n)}` — the sum rewards overall authority,
//!   the geometric mean penalises a mode that is barely reached. The modal structure makes
//!   the Gramian's 2×2 blocks `W_ij = (g_i · g_j) S_ij` with `S_ij` depending only on
//!   `(ω_i, ζ_i, ω_j, ζ_j)` ([`ModalGramian`]), so a placement sweep pays O(n²) per layout plus
//!   one symmetric eigen decomposition.
//!
//! # References
//! - R. H. Bartels, G. W. Stewart, "Solution of the matrix equation AX + XB = C",
//!   Comm. ACM 15(9), 1972, 820–826.
//! - R. A. Smith, "Matrix equation XA + BX = C", SIAM J. Appl. Math. 16(1), 1968, 198–201.
//! - A. Hać, L. Liu, "Sensor and actuator location in motion control of flexible
//!   structures", J. Sound Vib. 167(2), 1993, 239–261.

use nalgebra::{DMatrix, Matrix4, Schur, Vector4};

use super::spectrum::spectral_abscissa;
use crate::{Error, Result};

/// Iteration cap of the Schur QR iteration, per unit of dimension.
const QR_ITERS_PER_DIM: usize = 300;
/// Doubling cap of Smith's iteration (2^60 terms of the series: ρ up to 1 − 1e-16).
const SMITH_MAX_DOUBLINGS: usize = 60;

/// Solves the continuous Lyapunov equation `A X + X Aᵀ + Q = 0` for `X` (real
/// Bartels–Stewart, see the module docs). `A` must be Hurwitz (all `Re λ < 0`); then for a
/// symmetric `Q ⪰ 0` the solution is symmetric positive semidefinite and is returned
/// symmetrised.
///
/// Panics on dimension mismatch. Errors: [`Error::Numerical`] if `A` is not Hurwitz, has
/// non-finite entries, or the Schur iteration fails.
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::solve_lyapunov;
/// // Scalar: 2 a x + q = 0 → x = −q / (2a).
/// let x = solve_lyapunov(&DMatrix::from_element(1, 1, -2.0), &DMatrix::from_element(1, 1, 3.0))?;
/// assert!((x[(0, 0)] - 0.75).abs() < 1e-15);
/// # Ok::<(), sfm_place::Error>(())
/// ```
#[track_caller]
pub fn solve_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    check_square_pair(a, q);
    let abscissa = spectral_abscissa(a);
    if abscissa.is_nan() || abscissa >= 0.0 {
        return Err(Error::Numerical(format!(
            "Lyapunov equation: A is not Hurwitz (spectral abscissa {abscissa:e})"
        )));
    }
    let x = solve_sylvester_transposed(a, q)?;
    Ok(symmetrised(&x))
}

/// Solves `A X + X Aᵀ + Q = 0` without the Hurwitz check (needs only `λ_i + λ_j ≠ 0`);
/// the result is not symmetrised.
pub(crate) fn solve_sylvester_transposed(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    check_square_pair(a, q);
    let n = a.nrows();
    if n == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    if a.iter().chain(q.iter()).any(|v| !v.is_finite()) {
        return Err(Error::Numerical(
            "Lyapunov equation: non-finite entries".into(),
        ));
    }
    let (u, t) = Schur::try_new(a.clone(), f64::EPSILON, QR_ITERS_PER_DIM * n)
        .ok_or_else(|| {
            Error::Numerical(format!(
                "Schur decomposition of a {n}×{n} matrix did not converge"
            ))
        })?
        .unpack();
    let c = u.transpose() * q * &u;
    // Diagonal blocks of T: (start, size).
    let mut blocks = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        let size = if i + 1 < n && t[(i + 1, i)].abs() > 0.0 {
            2
        } else {
            1
        };
        blocks.push((i, size));
        i += size;
    }
    let mut y = DMatrix::<f64>::zeros(n, n);
    for &(i0, si) in blocks.iter().rev() {
        let i1 = i0 + si;
        for &(j0, sj) in blocks.iter().rev() {
            let j1 = j0 + sj;
            // F = −C_ij − T[i, i1..] Y[i1.., j] − Y[i, j1..] T[j, j1..]ᵀ
            let mut f = -c.view((i0, j0), (si, sj)).into_owned();
            if i1 < n {
                f -= t.view((i0, i1), (si, n - i1)) * y.view((i1, j0), (n - i1, sj));
            }
            if j1 < n {
                f -= y.view((i0, j1), (si, n - j1)) * t.view((j0, j1), (sj, n - j1)).transpose();
            }
            // (I_sj ⊗ T_ii + T_jj ⊗ I_si) vec(Y_ij) = vec(F), column-major vec.
            let dim = si * sj;
            let mut k = Matrix4::<f64>::identity();
            let mut rhs = Vector4::<f64>::zeros();
            for col in 0..sj {
                for row in 0..si {
                    let r = col * si + row;
                    rhs[r] = f[(row, col)];
                    for col2 in 0..sj {
                        for row2 in 0..si {
                            let s = col2 * si + row2;
                            let mut v = 0.0;
                            if col == col2 {
                                v += t[(i0 + row, i0 + row2)];
                            }
                            if row == row2 {
                                v += t[(j0 + col, j0 + col2)];
                            }
                            k[(r, s)] = v;
                        }
                    }
                }
            }
            let kk = k.view((0, 0), (dim, dim)).into_owned();
            let sol = kk
                .lu()
                .solve(&rhs.rows(0, dim).into_owned())
                .ok_or_else(|| {
                    Error::Numerical(
                        "Lyapunov equation is singular: A has eigenvalues with λ_i + λ_j = 0"
                            .into(),
                    )
                })?;
            for col in 0..sj {
                for row in 0..si {
                    y[(i0 + row, j0 + col)] = sol[col * si + row];
                }
            }
        }
    }
    let x = &u * y * u.transpose();
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::Numerical(
            "Lyapunov equation: solution is not finite (A nearly has λ_i + λ_j = 0)".into(),
        ));
    }
    Ok(x)
}

/// Solves the discrete Lyapunov (Stein) equation `A X Aᵀ − X + Q = 0`, `X = Σ_k A^k Q (Aᵀ)^k`,
/// by Smith's doubling. Requires `ρ(A) < 1`.
///
/// Panics on dimension mismatch. Errors: [`Error::Numerical`] if the series does not converge
/// (ρ(A) ≥ 1) or the entries are not finite.
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::solve_stein;
/// // Scalar: a² x − x + q = 0 → x = q / (1 − a²).
/// let x = solve_stein(&DMatrix::from_element(1, 1, 0.5), &DMatrix::from_element(1, 1, 3.0))?;
/// assert!((x[(0, 0)] - 4.0).abs() < 1e-14);
/// # Ok::<(), sfm_place::Error>(())
/// ```
#[track_caller]
pub fn solve_stein(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    check_square_pair(a, q);
    if a.iter().chain(q.iter()).any(|v| !v.is_finite()) {
        return Err(Error::Numerical(
            "Stein equation: non-finite entries".into(),
        ));
    }
    let mut x = q.clone();
    let mut ak = a.clone();
    for _ in 0..SMITH_MAX_DOUBLINGS {
        let term = &ak * &x * ak.transpose();
        x += &term;
        let (tn, xn) = (term.norm(), x.norm());
        if !xn.is_finite() {
            break;
        }
        if tn <= f64::EPSILON * xn {
            return Ok(x);
        }
        ak = &ak * &ak;
    }
    Err(Error::Numerical(
        "Stein equation: Smith iteration did not converge (ρ(A) ≥ 1?)".into(),
    ))
}

/// Controllability Gramian `W_c` of a stable `ẋ = A x + B u`: `A W + W Aᵀ + B Bᵀ = 0`.
///
/// Panics on dimension mismatch. Errors as [`solve_lyapunov`] (A must be Hurwitz).
#[track_caller]
pub fn controllability_gramian(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    assert_eq!(
        b.nrows(),
        a.nrows(),
        "B has {} rows, A has {}",
        b.nrows(),
        a.nrows()
    );
    solve_lyapunov(a, &(b * b.transpose()))
}

/// Hac–Liu index of the damped modal model with `n` modes (see the module docs):
/// `(Σ λ_i(W_c)) · (Π λ_i(W_c))^{1/(2n)}`, with `W_c` the Gramian of
/// `A = [[0, I], [−Ω², −2ZΩ]]`, `B = [[0], [g_q]]`, states `[q; q']`.
///
/// `omega`: natural frequencies ω_k (rad/s), `zeta`: damping ratios ζ_k, `g_q`: modal input
/// matrix (n × p, one column per actuator pair, modal force per volt). Units of the index:
/// those of `g_q⁴ s⁵`-ish (use for ranking only). A Gramian eigenvalue `≤ 0` (a mode no pair
/// reaches, up to round-off) gives a geometric mean and an index of 0.
///
/// Panics if the lengths do not match. Errors: [`Error::InvalidParameter`] with key
/// `damping.ratio` if any ζ ≤ 0 (the Gramian of an undamped mode is infinite), or key
/// `modes.frequency` if any ω ≤ 0 or is not finite.
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::hac_liu_index;
/// // One mode: W = g²/(4ζω³) diag(1, ω²), index = (w11 + w22) √(w11 w22).
/// let (w, z, g) = (10.0_f64, 0.02_f64, 0.5_f64);
/// let idx = hac_liu_index(&[w], &[z], &DMatrix::from_element(1, 1, g))?;
/// let w11 = g * g / (4.0 * z * w.powi(3));
/// let w22 = w11 * w * w;
/// assert!((idx / ((w11 + w22) * (w11 * w22).sqrt()) - 1.0).abs() < 1e-12);
/// # Ok::<(), sfm_place::Error>(())
/// ```
#[track_caller]
pub fn hac_liu_index(omega: &[f64], zeta: &[f64], g_q: &DMatrix<f64>) -> Result<f64> {
    Ok(ModalGramian::new(omega, zeta)?.hac_liu_index(g_q))
}

/// Controllability Gramian of the damped modal model for any modal input matrix, with the
/// layout-independent part precomputed.
///
/// For modes i, j the 2×2 block of `W_c` (rows `[q_i, q_i']`, columns `[q_j, q_j']`) is
/// `W_ij = (g_i · g_j) S_ij`, where `g_i` is row i of `g_q` and `S_ij` solves
/// `A_i S + S A_jᵀ + e₂ e₂ᵀ = 0`, `A_k = [[0, 1], [−ω_k², −2ζ_k ω_k]]` (4 unknowns each).
/// `S_ii = diag(1/(4ζω³), 1/(4ζω))`.
#[derive(Clone, Debug)]
pub struct ModalGramian {
    n: usize,
    /// Column-major `S_ij` blocks, index `i * n + j`.
    s: Vec<[f64; 4]>,
}

impl ModalGramian {
    /// Precomputes the blocks for modes `omega` (rad/s) and damping ratios `zeta`.
    ///
    /// Panics if the lengths differ. Errors as [`hac_liu_index`].
    #[track_caller]
    pub fn new(omega: &[f64], zeta: &[f64]) -> Result<Self> {
        assert_eq!(
            omega.len(),
            zeta.len(),
            "{} frequencies, {} damping ratios",
            omega.len(),
            zeta.len()
        );
        for (k, (&w, &z)) in omega.iter().zip(zeta).enumerate() {
            if !(w.is_finite() && w > 0.0) {
                return Err(Error::invalid(
                    "modes.frequency",
                    format!("mode {} has ω = {w} rad/s; the Gramian needs ω > 0", k + 1),
                ));
            }
            if !(z.is_finite() && z > 0.0) {
                return Err(Error::invalid(
                    "damping.ratio",
                    format!(
                        "mode {} has ζ = {z}; the controllability criterion needs ζ > 0 \
                         (an undamped mode's Gramian is infinite)",
                        k + 1
                    ),
                ));
            }
        }
        let n = omega.len();
        let mut s = Vec::with_capacity(n * n);
        for i in 0..n {
            let ai = [
                [0.0, 1.0],
                [-omega[i] * omega[i], -2.0 * zeta[i] * omega[i]],
            ];
            for j in 0..n {
                let aj = [
                    [0.0, 1.0],
                    [-omega[j] * omega[j], -2.0 * zeta[j] * omega[j]],
                ];
                // (I ⊗ A_i + A_j ⊗ I) vec(S) = −vec(e₂e₂ᵀ), column-major vec.
                let mut k = Matrix4::<f64>::zeros();
                for c in 0..2 {
                    for r in 0..2 {
                        for c2 in 0..2 {
                            for r2 in 0..2 {
                                let mut v = 0.0;
                                if c == c2 {
                                    v += ai[r][r2];
                                }
                                if r == r2 {
                                    v += aj[c][c2];
                                }
                                k[(c * 2 + r, c2 * 2 + r2)] = v;
                            }
                        }
                    }
                }
                let rhs = Vector4::new(0.0, 0.0, 0.0, -1.0);
                // Nonsingular: λ(A_i) + λ(A_j) has real part −ζ_iω_i − ζ_jω_j < 0.
                let sol = k.lu().solve(&rhs).ok_or_else(|| {
                    Error::Numerical(format!("modal Gramian block ({i}, {j}) is singular"))
                })?;
                s.push([sol[0], sol[1], sol[2], sol[3]]);
            }
        }
        Ok(ModalGramian { n, s })
    }

    /// Number of modes n (the Gramian is 2n × 2n).
    pub fn modes(&self) -> usize {
        self.n
    }

    /// The Gramian `W_c` (2n × 2n, states `[q; q']`) for the modal input matrix `g_q` (n × p).
    #[track_caller]
    pub fn gramian(&self, g_q: &DMatrix<f64>) -> DMatrix<f64> {
        let n = self.n;
        assert_eq!(g_q.nrows(), n, "g_q has {} rows for {n} modes", g_q.nrows());
        let mut w = DMatrix::<f64>::zeros(2 * n, 2 * n);
        for i in 0..n {
            for j in 0..n {
                let gij = g_q.row(i).dot(&g_q.row(j));
                let s = &self.s[i * n + j];
                w[(i, j)] = gij * s[0];
                w[(n + i, j)] = gij * s[1];
                w[(i, n + j)] = gij * s[2];
                w[(n + i, n + j)] = gij * s[3];
            }
        }
        symmetrised(&w)
    }

    /// Hac–Liu index `(Σ λ_i(W_c)) · (Π λ_i(W_c))^{1/(2n)}` for `g_q` (see [`hac_liu_index`]).
    /// The product is taken as `exp(mean ln λ_i)` so it neither under- nor overflows.
    #[track_caller]
    pub fn hac_liu_index(&self, g_q: &DMatrix<f64>) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let eig = self.gramian(g_q).symmetric_eigenvalues();
        let sum: f64 = eig.iter().sum();
        if eig.iter().any(|&l| l <= 0.0) {
            return 0.0;
        }
        let mean_log = eig.iter().map(|l| l.ln()).sum::<f64>() / eig.len() as f64;
        sum * mean_log.exp()
    }
}

/// `(X + Xᵀ)/2`.
pub(crate) fn symmetrised(x: &DMatrix<f64>) -> DMatrix<f64> {
    (x + x.transpose()) * 0.5
}

#[track_caller]
fn check_square_pair(a: &DMatrix<f64>, q: &DMatrix<f64>) {
    assert!(a.is_square(), "A is {}×{}", a.nrows(), a.ncols());
    assert!(
        q.nrows() == a.nrows() && q.ncols() == a.ncols(),
        "Q is {}×{}, A is {}×{}",
        q.nrows(),
        q.ncols(),
        a.nrows(),
        a.ncols()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative residual ‖A X + X Aᵀ + Q‖ / (2‖A‖‖X‖ + ‖Q‖).
    fn lyap_residual(a: &DMatrix<f64>, x: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
        let r = a * x + x * a.transpose() + q;
        r.norm() / (2.0 * a.norm() * x.norm() + q.norm())
    }

    fn lcg_matrix(seed: &mut u64, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
    }

    #[test]
    fn lyapunov_random_hurwitz_works() {
        // A = M − (ρ(M) + 0.5) I is Hurwitz with complex eigenvalues (2×2 Schur blocks).
        // Tolerance 1e-13 relative: Bartels–Stewart is backward stable (residual ~ n ε).
        let mut seed = 7u64;
        for n in [1, 2, 3, 5, 8, 13, 40] {
            let m = lcg_matrix(&mut seed, n, n);
            let shift = crate::control::spectral_radius(&m) + 0.5;
            let a = &m - DMatrix::identity(n, n) * shift;
            let bq = lcg_matrix(&mut seed, n, 2);
            let q = &bq * bq.transpose();
            let x = solve_lyapunov(&a, &q).unwrap();
            let res = lyap_residual(&a, &x, &q);
            assert!(res < 1e-13, "n = {n}: residual {res:e}");
            // X ⪰ 0 for Q ⪰ 0.
            let min_eig = x.symmetric_eigenvalues().min();
            assert!(min_eig > -1e-12 * x.norm(), "n = {n}: min eig {min_eig:e}");
        }
    }

    #[test]
    fn lyapunov_captures_errors() {
        let a = DMatrix::from_row_slice(2, 2, &[0.1, 1.0, 0.0, -1.0]);
        assert!(solve_lyapunov(&a, &DMatrix::identity(2, 2)).is_err());
        let rot = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
        assert!(solve_lyapunov(&rot, &DMatrix::identity(2, 2)).is_err());
        assert!(solve_stein(&DMatrix::from_element(1, 1, 1.5), &DMatrix::identity(1, 1)).is_err());
    }

    #[test]
    fn stein_matches_series_works() {
        // Stein residual below 1e-13 relative for random stable A (ρ = 0.95).
        let mut seed = 11u64;
        for n in [1, 3, 6] {
            let m = lcg_matrix(&mut seed, n, n);
            let a = &m * (0.95 / crate::control::spectral_radius(&m));
            let q = DMatrix::identity(n, n);
            let x = solve_stein(&a, &q).unwrap();
            let r = &a * &x * a.transpose() - &x + &q;
            let rel = r.norm() / (a.norm().powi(2) * x.norm() + x.norm() + q.norm());
            assert!(rel < 1e-13, "n = {n}: {rel:e}");
        }
    }

    #[test]
    fn modal_gramian_matches_bartels_stewart_works() {
        // Three modes, two inputs: the structured blocks against the general solver on the
        // assembled (A, B). Tolerance 1e-11 relative to ‖W‖ (the general solve's residual is
        // ~1e-15, amplified by cond(A) ~ ω_max²/ω_min² ~ 1e3 here).
        let omega = [3.0, 17.0, 55.0];
        let zeta = [0.01, 0.05, 0.2];
        let g = DMatrix::from_row_slice(3, 2, &[0.3, -1.2, 0.8, 0.1, -0.5, 2.0]);
        let n = 3;
        let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
        let mut b = DMatrix::<f64>::zeros(2 * n, 2);
        for k in 0..n {
            a[(k, n + k)] = 1.0;
            a[(n + k, k)] = -omega[k] * omega[k];
            a[(n + k, n + k)] = -2.0 * zeta[k] * omega[k];
            b[(n + k, 0)] = g[(k, 0)];
            b[(n + k, 1)] = g[(k, 1)];
        }
        let general = controllability_gramian(&a, &b).unwrap();
        let modal = ModalGramian::new(&omega, &zeta).unwrap().gramian(&g);
        let err = (&general - &modal).norm() / general.norm();
        assert!(err < 1e-11, "relative difference {err:e}");
    }
}
