//! Eigenvalues of small nonsymmetric matrices, spectral radius, and the
//! Popov–Belevitch–Hautus (PBH) stabilisability test.
//!
//! Eigenvalues come from nalgebra's real Schur decomposition of the balanced matrix
//! `D⁻¹ A D` (Parlett–Reinsch diagonal scaling by powers of 2: exact, and it evens out
//! modal states whose position and velocity rows differ by ω², so round-off is relative to
//! the balanced norm). The systems here are small (n ≤ ~40). A mode `λ` of `A` is *uncontrollable* when
//! `rank [A − λ I, B] < n`; the pair `(A, B)` is *stabilisable* when every uncontrollable
//! mode is stable (`Re λ < 0` in continuous time, `|λ| < 1` in discrete time).

use nalgebra::{Complex, DMatrix, Schur, SVD};

use crate::{Error, Result};

/// Iteration cap of the QR (Schur) and SVD iterations, per unit of dimension.
const QR_ITERS_PER_DIM: usize = 300;

/// Relative PBH rank tolerance: a mode counts as unreachable when
/// `σ_min[Â − λI, B̃] ≤ PBH_TOL · ‖[Â, B̃]‖_F`, with `Â = D⁻¹AD` the balanced A and `B̃` the
/// column-normalised `D⁻¹B`.
///
/// Balancing makes the test independent of the state units (m and m/s, or modal
/// coordinates with ω² between rows), column normalisation of the input units (a volt and
/// a newton metre); the level 1e-11 ≈ 5·10⁴ ε is well above the backward error of the
/// computed (non-defective) eigenvalues, and far below any coupling a usable actuator has.
pub const PBH_TOL: f64 = 1e-11;

/// Margin of the stability boundary: in continuous time modes with `Re λ ≥ −STAB_MARGIN·max(1,|λ|)`,
/// in discrete time modes with `|λ| ≥ 1 − STAB_MARGIN`, are treated as not stable (an
/// undamped oscillator's computed eigenvalues lie at `Re λ ≈ ±1e-16 |λ|`).
pub const STAB_MARGIN: f64 = 1e-10;

/// Time domain of a linear system: decides which eigenvalues are stable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Domain {
    /// `ẋ = A x + B u`: stable means `Re λ < 0`.
    Continuous,
    /// `x⁺ = A x + B u`: stable means `|λ| < 1`.
    Discrete,
}

impl Domain {
    /// True when `λ` is safely inside the stability region (see [`STAB_MARGIN`]).
    pub fn is_stable(self, lambda: Complex<f64>) -> bool {
        match self {
            Domain::Continuous => lambda.re < -STAB_MARGIN * lambda.norm().max(1.0),
            Domain::Discrete => lambda.norm() < 1.0 - STAB_MARGIN,
        }
    }
}

/// Eigenvalues of a real square matrix, in the order of its real Schur form (complex pairs
/// adjacent, `Im > 0` first).
///
/// Errors: [`Error::Numerical`] if the matrix has non-finite entries or the QR iteration does
/// not converge.
#[track_caller]
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex<f64>>> {
    assert!(
        a.is_square(),
        "eigenvalues: matrix is {}×{}",
        a.nrows(),
        a.ncols()
    );
    if a.iter().any(|v| !v.is_finite()) {
        return Err(Error::Numerical(
            "eigenvalues: matrix has non-finite entries".into(),
        ));
    }
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    let (balanced, _) = balanced(a);
    let schur =
        Schur::try_new(balanced, f64::EPSILON, QR_ITERS_PER_DIM * n.max(1)).ok_or_else(|| {
            Error::Numerical(format!(
                "Schur decomposition of a {n}×{n} matrix did not converge"
            ))
        })?;
    let (_, t) = schur.unpack();
    Ok(quasi_triangular_eigenvalues(&t))
}

/// The eigenvalues of a real quasi-upper-triangular matrix `T` (a real Schur form): its
/// 1×1 diagonal entries and the eigenvalues of its 2×2 diagonal blocks `[[p, r], [s, w]]`
/// (`s ≠ 0`), `(p + w)/2 ± √d` with `d = ((p − w)/2)² + r s`. A block with `d ≥ 0` (two real
/// eigenvalues the QR iteration did not split) gives two real ones; `d < 0` a complex pair,
/// `Im > 0` first. (The Schur form's own eigenvalue list assumes `d < 0` in every block and
/// returns `NaN` for such a block.)
fn quasi_triangular_eigenvalues(t: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let n = t.nrows();
    let mut out = Vec::with_capacity(n);
    let mut m = 0;
    while m < n {
        // The QR iteration sets a deflated subdiagonal entry to exactly zero.
        if m + 1 == n || t[(m + 1, m)].abs() < f64::MIN_POSITIVE {
            out.push(Complex::new(t[(m, m)], 0.0));
            m += 1;
            continue;
        }
        let (p, r, s, w) = (t[(m, m)], t[(m, m + 1)], t[(m + 1, m)], t[(m + 1, m + 1)]);
        let half_trace = 0.5 * (p + w);
        let half_diff = 0.5 * (p - w);
        let d = half_diff * half_diff + r * s;
        if d >= 0.0 {
            // Real pair: the larger-magnitude root first, the other from the determinant
            // (no cancellation).
            let root = half_trace + half_trace.signum() * d.sqrt();
            let other = if root.abs() > 0.0 {
                (p * w - r * s) / root
            } else {
                half_trace - half_trace.signum() * d.sqrt()
            };
            out.push(Complex::new(root, 0.0));
            out.push(Complex::new(other, 0.0));
        } else {
            let im = (-d).sqrt();
            out.push(Complex::new(half_trace, im));
            out.push(Complex::new(half_trace, -im));
        }
        m += 2;
    }
    out
}

/// `(D⁻¹ A D, d)`: Parlett–Reinsch balancing by powers of 2 (exact in floating point).
fn balanced(a: &DMatrix<f64>) -> (DMatrix<f64>, nalgebra::DVector<f64>) {
    let mut m = a.clone();
    let d = nalgebra::linalg::balancing::balance_parlett_reinsch(&mut m);
    (m, d)
}

/// Spectral radius `max_i |λ_i(A)|` of a real square (nonsymmetric) matrix.
///
/// Returns `+∞` if the eigenvalues cannot be computed (non-finite entries, QR failure): a
/// conservative answer, read as "not known to be stable". Panics if `a` is not square.
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::spectral_radius;
/// let rot = DMatrix::from_row_slice(2, 2, &[0.0, -2.0, 2.0, 0.0]); // λ = ±2i
/// assert!((spectral_radius(&rot) - 2.0).abs() < 1e-14);
/// ```
#[track_caller]
pub fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    match eigenvalues(a) {
        Ok(ev) => ev.iter().map(|l| l.norm()).fold(0.0, f64::max),
        Err(_) => f64::INFINITY,
    }
}

/// Spectral abscissa `max_i Re λ_i(A)` (continuous-time stability margin; `< 0`: Hurwitz).
///
/// Returns `+∞` if the eigenvalues cannot be computed. Panics if `a` is not square.
#[track_caller]
pub fn spectral_abscissa(a: &DMatrix<f64>) -> f64 {
    match eigenvalues(a) {
        Ok(ev) => ev.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max),
        Err(_) => f64::INFINITY,
    }
}

/// A mode of `A` that fails the PBH test and is not stable: no input reaches it, and it does
/// not decay by itself.
#[derive(Clone, Debug)]
pub struct UncontrollableMode {
    /// Index of the eigenvalue in [`eigenvalues`]`(A)` (Schur order).
    pub index: usize,
    /// The eigenvalue `λ` (rad/s in continuous time; dimensionless in discrete time).
    pub eigenvalue: Complex<f64>,
    /// `σ_min[Â − λI, B̃] / ‖[Â, B̃]‖_F` (balanced A, column-normalised B, see [`PBH_TOL`]):
    /// the relative distance to reachability.
    pub relative_sigma: f64,
    /// The state with the largest component in the left null vector `w` of the balanced
    /// system (`wᴴ[Â − λI, B̃] ≈ 0`): for a modal state `[q; q']` of n modes, state `k`
    /// belongs to mode `k mod n`.
    pub dominant_state: usize,
}

impl std::fmt::Display for UncontrollableMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "eigenvalue #{} of A, λ = {:.6e} {} {:.6e}i, is not reached by any input \
             (PBH: σ_min[A − λI, B]/‖[A, B]‖ = {:.1e}; mostly state {})",
            self.index,
            self.eigenvalue.re,
            if self.eigenvalue.im < 0.0 { '-' } else { '+' },
            self.eigenvalue.im.abs(),
            self.relative_sigma,
            self.dominant_state
        )
    }
}

/// The modes of `A` that are neither reachable from `B` nor stable (PBH test with the
/// tolerance [`PBH_TOL`]; stability per [`Domain::is_stable`]). Of a complex pair, only the
/// eigenvalue with `Im ≥ 0` is reported. An empty list means `(A, B)` is stabilisable.
///
/// Panics if the dimensions do not match. Errors: [`Error::Numerical`] if an eigenvalue or
/// SVD computation fails.
#[track_caller]
pub fn uncontrollable_modes(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    domain: Domain,
) -> Result<Vec<UncontrollableMode>> {
    let n = a.nrows();
    assert!(a.is_square(), "A is {}×{}", a.nrows(), a.ncols());
    assert_eq!(b.nrows(), n, "B has {} rows, A is {n}×{n}", b.nrows());
    let m = b.ncols();
    // Balanced A = D⁻¹AD with B → D⁻¹B (same PBH rank), then column-normalised B (a zero
    // column reaches nothing and stays zero).
    let (a, d) = balanced(a);
    let a = &a;
    let mut bn = b.clone();
    for (i, mut row) in bn.row_iter_mut().enumerate() {
        row /= d[i];
    }
    for mut col in bn.column_iter_mut() {
        let norm = col.norm();
        if norm > 0.0 {
            col /= norm;
        }
    }
    let scale = (a.norm_squared() + bn.norm_squared())
        .sqrt()
        .max(f64::MIN_POSITIVE);
    let mut out = Vec::new();
    for (index, &lambda) in eigenvalues(a)?.iter().enumerate() {
        // (eigenvalues() balances again: a balanced matrix is its own balancing, so the
        // order is that of eigenvalues(A).)
        if domain.is_stable(lambda) || lambda.im < -STAB_MARGIN * lambda.norm() {
            continue;
        }
        let mut pbh = DMatrix::<Complex<f64>>::zeros(n, n + m);
        for j in 0..n {
            for i in 0..n {
                pbh[(i, j)] = Complex::new(a[(i, j)], 0.0);
            }
            pbh[(j, j)] -= lambda;
        }
        for j in 0..m {
            for i in 0..n {
                pbh[(i, n + j)] = Complex::new(bn[(i, j)], 0.0);
            }
        }
        let svd = SVD::try_new(pbh, true, false, f64::EPSILON, QR_ITERS_PER_DIM * (n + m))
            .ok_or_else(|| Error::Numerical("SVD of the PBH matrix did not converge".into()))?;
        let sigma = &svd.singular_values;
        let k = sigma.len() - 1; // sorted descending: the smallest is last
        let relative_sigma = sigma[k] / scale;
        if relative_sigma <= PBH_TOL {
            let u = svd.u.as_ref().expect("U was requested");
            let dominant_state = (0..n)
                .max_by(|&i, &j| u[(i, k)].norm().total_cmp(&u[(j, k)].norm()))
                .unwrap_or(0);
            out.push(UncontrollableMode {
                index,
                eigenvalue: lambda,
                relative_sigma,
                dominant_state,
            });
        }
    }
    Ok(out)
}

/// [`Error::NotStabilisable`] naming every mode of [`uncontrollable_modes`], or `Ok(())`.
pub(crate) fn check_stabilisable(a: &DMatrix<f64>, b: &DMatrix<f64>, domain: Domain) -> Result<()> {
    let bad = uncontrollable_modes(a, b, domain)?;
    if bad.is_empty() {
        return Ok(());
    }
    let what = match domain {
        Domain::Continuous => "in the closed right half plane",
        Domain::Discrete => "on or outside the unit circle",
    };
    let list: Vec<String> = bad.iter().map(|mode| mode.to_string()).collect();
    Err(Error::NotStabilisable {
        reason: format!("{} mode(s) {what}: {}", bad.len(), list.join("; ")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_rotation_and_triangle_work() {
        // λ = 1 ± 2i: |λ| = √5. Tolerance: a few ε of the norm.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, -2.0, 2.0, 1.0]);
        assert!((spectral_radius(&a) - 5f64.sqrt()).abs() < 1e-14);
        assert!((spectral_abscissa(&a) - 1.0).abs() < 1e-14);
        // Upper triangle 3×3 with a 2×2 rotation block attached.
        let b = DMatrix::from_row_slice(3, 3, &[0.5, 1.0, 3.0, 0.0, 0.0, -3.0, 0.0, 3.0, 0.0]);
        let mut ev = eigenvalues(&b).unwrap();
        ev.sort_by(|x, y| x.im.total_cmp(&y.im));
        assert!((ev[0] - Complex::new(0.0, -3.0)).norm() < 1e-13);
        assert!((ev[1] - Complex::new(0.5, 0.0)).norm() < 1e-13);
        assert!((ev[2] - Complex::new(0.0, 3.0)).norm() < 1e-13);
    }

    #[test]
    fn spectral_radius_captures_errors() {
        let a = DMatrix::from_row_slice(2, 2, &[f64::NAN, 0.0, 0.0, 1.0]);
        assert!(spectral_radius(&a).is_infinite());
        assert!(eigenvalues(&a).is_err());
    }

    #[test]
    fn pbh_finds_the_unreached_oscillator() {
        // Two undamped oscillators (ω = 1, 3), states [q1 q2 q1' q2'], input on q1'' only:
        // mode 2 (λ = ±3i) is unreachable; its left null vector lives on states 1 and 3.
        let mut a = DMatrix::zeros(4, 4);
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        a[(2, 0)] = -1.0;
        a[(3, 1)] = -9.0;
        let mut b = DMatrix::zeros(4, 1);
        b[(2, 0)] = 1.0;
        let bad = uncontrollable_modes(&a, &b, Domain::Continuous).unwrap();
        assert_eq!(bad.len(), 1, "{bad:?}");
        assert!((bad[0].eigenvalue - Complex::new(0.0, 3.0)).norm() < 1e-12);
        assert_eq!(bad[0].dominant_state % 2, 1);
        // Reaching both modes fixes it.
        b[(3, 0)] = 1.0;
        assert!(uncontrollable_modes(&a, &b, Domain::Continuous)
            .unwrap()
            .is_empty());
    }

    #[test]
    fn pbh_is_scale_invariant_works() {
        // Stiff modal system (ω from 75 to 6100 rad/s, ω² up to 3.7e7 in A), inputs of very
        // different size (30 and 1.5e-3): all modes reachable. Removing the input entries of
        // mode 3 makes exactly that mode unreachable.
        let n = 5;
        let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
        let mut b = DMatrix::<f64>::zeros(2 * n, 2);
        for k in 0..n {
            let omega = 2.0 * std::f64::consts::PI * 12.0 * ((2 * k + 1) as f64).powi(2);
            a[(k, n + k)] = 1.0;
            a[(n + k, k)] = -omega * omega;
            b[(n + k, 0)] = 30.0;
            b[(n + k, 1)] = -1.5e-3;
        }
        assert!(uncontrollable_modes(&a, &b, Domain::Continuous)
            .unwrap()
            .is_empty());
        b[(n + 2, 0)] = 0.0;
        b[(n + 2, 1)] = 0.0;
        let bad = uncontrollable_modes(&a, &b, Domain::Continuous).unwrap();
        assert_eq!(bad.len(), 1, "{bad:?}");
        assert_eq!(bad[0].dominant_state % n, 2);
        let omega3 = 2.0 * std::f64::consts::PI * 12.0 * 25.0;
        assert!((bad[0].eigenvalue.im - omega3).abs() < 1e-9 * omega3);
    }

    #[test]
    fn unsplit_real_block_gives_finite_eigenvalues_works() {
        // A balanced 6×6 sampled-loop matrix (column-major) of a rig layout whose Schur form
        // keeps a 2×2 block with two real eigenvalues near 1: the Schur form's own list gives
        // λ = 1 + NaN i there. Checks: every eigenvalue finite; their sum is the trace and
        // each makes A − λI singular (σ_min ≤ 1e-9 ‖A‖: round-off of a 6×6 at eigenvalues
        // that are nearly double, whose sensitivity is √ε).
        let a = DMatrix::from_column_slice(
            6,
            6,
            &[
                1.0,
                0.002219768686647045,
                -0.004871279030672926,
                0.008,
                2.3705505558824443e-5,
                -0.00010412340123637163,
                0.0,
                0.9927600707936612,
                0.015394395572841293,
                -2.0213705925987416e-15,
                0.03192268452461658,
                0.00032905957052387205,
                0.0,
                0.004729181827993417,
                0.977929002474192,
                -1.599871803491789e-18,
                5.0543801277397874e-5,
                0.06352835075847879,
                0.0,
                0.5533046638887051,
                -1.2118848654062633,
                0.9999999999999998,
                0.008879074746588228,
                -0.038970232245382534,
                0.0,
                -0.4511848245620266,
                0.9574245238280537,
                -1.2618294555112157e-13,
                0.9927600707937034,
                0.03078879114568217,
                0.0,
                0.14706113787965233,
                -0.6867871521521441,
                -9.989392320071523e-17,
                0.0023645909140280383,
                0.9779290024744102,
            ],
        );
        let ev = eigenvalues(&a).unwrap();
        assert_eq!(ev.len(), 6);
        assert!(
            ev.iter().all(|l| l.re.is_finite() && l.im.is_finite()),
            "{ev:?}"
        );
        let sum: Complex<f64> = ev.iter().sum();
        assert!(
            (sum.re - a.trace()).abs() < 1e-12 && sum.im.abs() < 1e-12,
            "{sum}"
        );
        let norm = a.norm();
        for l in &ev {
            let mut m = a.map(|v| Complex::new(v, 0.0));
            for i in 0..6 {
                m[(i, i)] -= l;
            }
            let sv = m.singular_values();
            assert!(sv[5] <= 1e-9 * norm, "λ = {l}: σ_min = {:e}", sv[5]);
        }
    }

    #[test]
    fn real_two_by_two_block_works() {
        // [[p, r], [s, w]] with d > 0: the roots of λ² − (p+w)λ + (pw − rs) = 0, here
        // [[1, 2], [3, 4]]: (5 ± √33)/2, computed without cancellation.
        let t = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0]);
        let ev = quasi_triangular_eigenvalues(&t);
        let (hi, lo) = ((5.0 + 33f64.sqrt()) / 2.0, (5.0 - 33f64.sqrt()) / 2.0);
        assert!((ev[0].re - hi).abs() < 1e-14 && ev[0].im.abs() < f64::MIN_POSITIVE);
        assert!((ev[1].re - lo).abs() < 1e-14 && ev[1].im.abs() < f64::MIN_POSITIVE);
        // d < 0: [[1, −2], [2, 1]] → 1 ± 2i, Im > 0 first.
        let t = DMatrix::from_row_slice(2, 2, &[1.0, -2.0, 2.0, 1.0]);
        let ev = quasi_triangular_eigenvalues(&t);
        assert!((ev[0] - Complex::new(1.0, 2.0)).norm() < 1e-15);
        assert!((ev[1] - Complex::new(1.0, -2.0)).norm() < 1e-15);
    }
}
