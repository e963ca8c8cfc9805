//! Matrix exponential and zero-order-hold discretisation.
//!
//! `expm(A) = e^A` by scaling and squaring with diagonal Padé approximants `r_m`,
//! `m ∈ {3, 5, 7, 9, 13}` (Higham 2005, Algorithm 2.3): pick the smallest `m` whose bound
//! `θ_m` covers `‖A‖₁`, else scale `A/2^s` so that `‖A‖₁/2^s ≤ θ_13`, evaluate
//! `r_13 = (V − U)⁻¹ (V + U)` and square `s` times. The backward error is below the unit
//! roundoff in exact arithmetic of the Padé step.
//!
//! Zero-order hold (input held constant over each period `Δt`):
//! `x_{k+1} = A_d x_k + B_d u_k` with `A_d = e^{A Δt}`, `B_d = ∫_0^{Δt} e^{A s} ds B`, both read
//! off one exponential: `exp([[A, B], [0, 0]] Δt) = [[A_d, B_d], [0, I]]` (Van Loan 1978).
//!
//! # References
//! - N. J. Higham, "The scaling and squaring method for the matrix exponential revisited",
//!   SIAM J. Matrix Anal. Appl. 26(4), 2005, 1179–1193.
//! - C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE Trans.
//!   Autom. Control 23(3), 1978, 395–404.

use nalgebra::DMatrix;

/// `θ_m` of Higham (2005), Table 2.3: largest `‖A‖₁` for which `r_m` is accurate to `u = 2⁻⁵³`.
const THETA: [(usize, f64); 5] = [
    (3, 1.495_585_217_958_292e-2),
    (5, 2.539_398_330_063_23e-1),
    (7, 9.504_178_996_162_932e-1),
    (9, 2.097_847_961_257_068),
    (13, 5.371_920_351_148_152),
];

/// Padé coefficients `b_0 … b_m` of `r_m` (Higham 2005, after eq. 2.5).
fn pade_coefficients(m: usize) -> &'static [f64] {
    match m {
        3 => &[120.0, 60.0, 12.0, 1.0],
        5 => &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
        7 => &[
            17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
        ],
        9 => &[
            17643225600.0,
            8821612800.0,
            2075673600.0,
            302702400.0,
            30270240.0,
            2162160.0,
            110880.0,
            3960.0,
            90.0,
            1.0,
        ],
        13 => &[
            64764752532480000.0,
            32382376266240000.0,
            7771770303897600.0,
            1187353796428800.0,
            129060195264000.0,
            10559470521600.0,
            670442572800.0,
            33522128640.0,
            1323241920.0,
            40840800.0,
            960960.0,
            16380.0,
            182.0,
            1.0,
        ],
        _ => unreachable!("no Padé degree {m}"),
    }
}

/// Matrix 1-norm (largest absolute column sum).
fn norm1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Matrix exponential `e^A` (scaling and squaring with Padé approximants, Higham 2005).
///
/// Panics if `a` is not square. Non-finite input gives non-finite output.
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::expm;
/// // Rotation generator: e^{[[0, −t], [t, 0]]} = [[cos t, −sin t], [sin t, cos t]].
/// let t = 0.7_f64;
/// let e = expm(&DMatrix::from_row_slice(2, 2, &[0.0, -t, t, 0.0]));
/// assert!((e[(0, 0)] - t.cos()).abs() < 1e-15 && (e[(1, 0)] - t.sin()).abs() < 1e-15);
/// ```
#[track_caller]
pub fn expm(a: &DMatrix<f64>) -> DMatrix<f64> {
    assert!(a.is_square(), "expm: matrix is {}×{}", a.nrows(), a.ncols());
    let n = a.nrows();
    if n == 0 {
        return a.clone();
    }
    let eye = DMatrix::<f64>::identity(n, n);
    let norm = norm1(a);
    if !norm.is_finite() {
        return DMatrix::from_element(n, n, f64::NAN);
    }
    let a2 = a * a;
    // Degrees 3–9: no scaling needed when ‖A‖₁ ≤ θ_m.
    for &(m, theta) in &THETA[..4] {
        if norm <= theta {
            let b = pade_coefficients(m);
            // U = A Σ_k b_{2k+1} A^{2k}, V = Σ_k b_{2k} A^{2k}.
            let mut pow = eye.clone();
            let mut u = &eye * b[1];
            let mut v = &eye * b[0];
            for k in 1..=m / 2 {
                pow = &pow * &a2;
                u += &pow * b[2 * k + 1];
                v += &pow * b[2 * k];
            }
            let u = a * u;
            return pade_quotient(&u, &v);
        }
    }
    // Degree 13 with scaling A ← A / 2^s.
    let theta13 = THETA[4].1;
    let s = if norm > theta13 {
        (norm / theta13).log2().ceil().max(0.0) as i32
    } else {
        0
    };
    let scale = 2f64.powi(-s);
    let a1 = a * scale;
    let a2 = &a2 * (scale * scale);
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let b = pade_coefficients(13);
    let inner_u = &a6 * b[13] + &a4 * b[11] + &a2 * b[9];
    let u = &a1 * (&a6 * inner_u + &a6 * b[7] + &a4 * b[5] + &a2 * b[3] + &eye * b[1]);
    let inner_v = &a6 * b[12] + &a4 * b[10] + &a2 * b[8];
    let v = &a6 * inner_v + &a6 * b[6] + &a4 * b[4] + &a2 * b[2] + &eye * b[0];
    let mut r = pade_quotient(&u, &v);
    for _ in 0..s {
        r = &r * &r;
    }
    r
}

/// `r = (V − U)⁻¹ (V + U)`; `V − U` is well conditioned for ‖A‖₁ ≤ θ_m (Higham 2005, §2).
fn pade_quotient(u: &DMatrix<f64>, v: &DMatrix<f64>) -> DMatrix<f64> {
    let p = v + u;
    let q = v - u;
    q.lu()
        .solve(&p)
        .unwrap_or_else(|| DMatrix::from_element(u.nrows(), u.ncols(), f64::NAN))
}

/// Zero-order-hold discretisation of `ẋ = A x + B u` at period `dt` (s):
/// returns `(A_d, B_d)` with `A_d = e^{A dt}`, `B_d = ∫_0^{dt} e^{A s} ds · B`, read off
/// `exp([[A, B], [0, 0]] dt)` (Van Loan 1978).
///
/// Panics on dimension mismatch or a non-positive / non-finite `dt` (a caller bug: periods are
/// validated where they are set).
///
/// # Examples
/// ```
/// # use nalgebra::DMatrix;
/// # use sfm_place::control::zoh;
/// // Double integrator: A_d = [[1, h], [0, 1]], B_d = [h²/2, h].
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
/// let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
/// let (ad, bd) = zoh(&a, &b, 0.1);
/// assert!((ad[(0, 1)] - 0.1).abs() < 1e-15 && (bd[(0, 0)] - 0.005).abs() < 1e-15);
/// ```
#[track_caller]
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    assert!(a.is_square(), "zoh: A is {}×{}", a.nrows(), a.ncols());
    assert_eq!(b.nrows(), n, "zoh: B has {} rows, A is {n}×{n}", b.nrows());
    assert!(
        dt.is_finite() && dt > 0.0,
        "zoh: period dt = {dt} must be positive"
    );
    let m = b.ncols();
    let mut big = DMatrix::<f64>::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    big.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = expm(&big);
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_small_norms_use_each_degree() {
        // Diagonal: e^{diag(d)} = diag(e^d), for norms hitting every Padé degree (3..13) and
        // the scaled branch. Tolerance: 8 ε (1 + |d|) relative per entry: the relative
        // condition number of e^x is |x|, and the backward error of the method is ~u.
        for d in [1e-3, 0.1, 0.5, 1.5, 4.0, 30.0, -30.0] {
            let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![d, -0.5 * d]));
            let e = expm(&a);
            for (i, di) in [d, -0.5 * d].iter().enumerate() {
                let exact = di.exp();
                assert!(
                    ((e[(i, i)] - exact) / exact).abs() < 8.0 * f64::EPSILON * (1.0 + d.abs()),
                    "d = {d}: {} vs {exact}",
                    e[(i, i)]
                );
            }
            assert!(e[(0, 1)].abs() < 1e-300 && e[(1, 0)].abs() < 1e-300);
        }
    }
}
