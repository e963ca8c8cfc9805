//! Shift-invert Lanczos with full M-reorthogonalisation for the few lowest eigenpairs of
//! `K φ = λ M φ`.
//!
//! The operator `Op = (K − σM)⁻¹ M` is self-adjoint in the M-inner product and has the
//! eigenvalues `θ = 1/(λ − σ)`, largest for the λ nearest above σ. Lanczos builds an
//! M-orthonormal basis `Q` and the tridiagonal `T = Qᵀ M Op Q`: each new vector gets the
//! three-term recurrence and then one classical Gram–Schmidt pass against all previous
//! ones, repeated only when that pass cancels more than half of the squared M-norm
//! (Kahan–Parlett, "twice is enough"). The Ritz pair `(θ_i, Q s_i)` has the residual
//! `‖Op y − θ y‖_M = |β_m s_{m,i}|`, which is the convergence test (relative to θ_i),
//! made every step or less often when the observed convergence rate says it cannot yet
//! pass. Each step costs one banded solve, one banded product and O(m N) for the
//! reorthogonalisation: O(N) for a few modes.
//!
//! # References
//! - B. N. Parlett, *The Symmetric Eigenvalue Problem*, SIAM 1998, ch. 13 (Lanczos).
//! - T. Ericsson, A. Ruhe, "The spectral transformation Lanczos method", Math. Comp. 35
//!   (1980) 1251–1268.
//! - Implicit QL for the tridiagonal matrix: Press et al., *Numerical Recipes*, §11.3.

use crate::error::{Error, Result};

/// Workspace of the Lanczos iteration (reused between solves: no allocation once warm).
#[derive(Debug, Clone, Default)]
pub(crate) struct Lanczos {
    q: Vec<f64>,
    p: Vec<f64>,
    w: Vec<f64>,
    u: Vec<f64>,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    d: Vec<f64>,
    e: Vec<f64>,
    z: Vec<f64>,
    order: Vec<usize>,
    /// Wanted eigenvectors of `T_m`, row k for the k-th wanted θ.
    s: Vec<f64>,
    /// Workspace of the inverse iteration.
    lu: Vec<f64>,
    /// Gram–Schmidt coefficients of the current step.
    coef: Vec<f64>,
    /// Start vector (kept while the dimension is unchanged).
    start: Vec<f64>,
    /// Extra (repeated) Gram–Schmidt passes in the last run.
    pub(crate) second_passes: usize,
    /// Convergence tests (tridiagonal eigensolves) in the last run.
    pub(crate) checks: usize,
    /// Wanted Ritz values θ, descending.
    pub(crate) theta: Vec<f64>,
    /// Lanczos steps taken in the last run.
    pub(crate) steps: usize,
    dim: usize,
}

impl Lanczos {
    /// Runs Lanczos until the `want` largest Ritz values of `Op` have relative residual
    /// `≤ tol`. `solve(x)` overwrites `x` by `(K − σM)⁻¹ x`; `mass(x, y)` sets `y = M x`.
    ///
    /// Reorthogonalisation: after the three-term recurrence, one classical Gram–Schmidt
    /// pass against all previous vectors, and another one only when a pass cancelled more
    /// than half of the squared M-norm (`‖w'‖² < ‖w‖²/2`, Kahan–Parlett "twice is
    /// enough"; `‖w‖² = ‖w'‖² + Σ c_i²` by Pythagoras, so the test costs nothing).
    pub(crate) fn run(
        &mut self,
        dim: usize,
        want: usize,
        tol: f64,
        mut solve: impl FnMut(&mut [f64]),
        mut mass: impl FnMut(&[f64], &mut [f64]),
    ) -> Result<()> {
        assert!(
            want >= 1 && want <= dim,
            "Lanczos: want {want} of dim {dim}"
        );
        let max_steps = dim.min((3 * want + 30).max(40));
        self.dim = dim;
        self.q.resize(max_steps * dim, 0.0);
        self.p.resize(max_steps * dim, 0.0);
        self.w.resize(dim, 0.0);
        self.u.resize(dim, 0.0);
        self.coef.resize(max_steps, 0.0);
        self.alpha.clear();
        self.beta.clear();
        self.second_passes = 0;
        self.checks = 0;
        if self.start.len() != dim {
            // Deterministic pseudo-random start vector (LCG), so that no mode is missed.
            self.start.clear();
            let mut seed = 0x853c_49e6_748f_ea9bu64;
            self.start.extend((0..dim).map(|_| {
                seed = seed
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                ((seed >> 11) as f64 / (1u64 << 53) as f64) + 0.5
            }));
        }
        self.w.copy_from_slice(&self.start);
        mass(&self.w, &mut self.u);
        let nrm = dot(&self.w, &self.u).sqrt();
        for k in 0..dim {
            self.q[k] = self.w[k] / nrm;
            self.p[k] = self.u[k] / nrm;
        }
        let mut worst = f64::INFINITY;
        // Convergence is tested at `next_check` (see `steps_to_next_check`).
        let mut next_check = want;
        let mut last_check: Option<(usize, f64)> = None;
        let mut j = 0;
        loop {
            // w = Op q_j = (K − σM)⁻¹ M q_j, with M q_j = p_j stored.
            self.w.copy_from_slice(&self.p[j * dim..(j + 1) * dim]);
            solve(&mut self.w);
            // Three-term recurrence w −= α q_j + β_{j−1} q_{j−1}, α = q_jᵀ M w = p_jᵀ w,
            // which removes most of w ...
            let a = dot(&self.p[j * dim..(j + 1) * dim], &self.w);
            self.alpha.push(a);
            axpy(-a, &self.q[j * dim..(j + 1) * dim], &mut self.w);
            if j > 0 {
                let bp = self.beta[j - 1];
                axpy(-bp, &self.q[(j - 1) * dim..j * dim], &mut self.w);
            }
            // ... then full reorthogonalisation against all of Q (classical Gram–Schmidt),
            // repeated only if it cancels more than half of ‖w‖²_M (Kahan–Parlett).
            let mut c2 = self.gram_schmidt(j);
            mass(&self.w, &mut self.u);
            let mut b2 = dot(&self.w, &self.u);
            let mut passes = 1;
            while b2 < c2 {
                if passes == 3 {
                    // Still cancelling: w lies in the span of Q (numerically invariant).
                    b2 = 0.0;
                    break;
                }
                self.second_passes += 1;
                passes += 1;
                c2 = self.gram_schmidt(j);
                mass(&self.w, &mut self.u);
                b2 = dot(&self.w, &self.u);
            }
            let b = b2.max(0.0).sqrt();
            self.beta.push(b);
            let m = j + 1;
            let exhausted = m == max_steps || b <= 1e-14 * a.abs();
            if m >= next_check || exhausted {
                worst = self.check(m, want, b)?;
                if m >= want && (worst <= tol || (m == dim && b <= 1e-14 * a.abs())) {
                    break;
                }
                next_check = m + steps_to_next_check(last_check, m, worst, tol);
                last_check = Some((m, worst));
            }
            if exhausted {
                return Err(Error::EigenNoConvergence {
                    converged: self.count_converged(want, tol, b),
                    wanted: want,
                    iterations: m,
                    residual: worst,
                });
            }
            let inv = 1.0 / b;
            let (qn, pn) = (
                &mut self.q[m * dim..(m + 1) * dim],
                &mut self.p[m * dim..(m + 1) * dim],
            );
            for ((qk, pk), (wk, uk)) in qn.iter_mut().zip(pn).zip(self.w.iter().zip(&self.u)) {
                *qk = wk * inv;
                *pk = uk * inv;
            }
            j += 1;
        }
        self.steps = j + 1;
        self.finish(self.steps, want)
    }

    /// One classical Gram–Schmidt pass of `w` against `q_0 … q_j` in the M-inner product
    /// (`c_i = p_iᵀ w`, `w −= Σ c_i q_i`); leaves `c` in `coef` and returns `Σ c_i²`.
    fn gram_schmidt(&mut self, j: usize) -> f64 {
        let dim = self.dim;
        let mut c2 = 0.0;
        for i in 0..=j {
            let c = dot(&self.p[i * dim..(i + 1) * dim], &self.w);
            self.coef[i] = c;
            c2 += c * c;
        }
        for i in 0..=j {
            axpy(-self.coef[i], &self.q[i * dim..(i + 1) * dim], &mut self.w);
        }
        c2
    }

    /// Eigenvalues of `T_m` and the last components of its eigenvectors; returns the worst
    /// relative residual `|β s_{m,i}|/θ_i` over the `want` largest θ.
    fn check(&mut self, m: usize, want: usize, b: f64) -> Result<f64> {
        self.checks += 1;
        self.tridiag(m)?;
        let mut worst: f64 = 0.0;
        for &i in self.order.iter().take(want) {
            worst = worst.max((b * self.z[i]).abs() / self.d[i].abs());
        }
        Ok(worst)
    }

    fn count_converged(&self, want: usize, tol: f64, b: f64) -> usize {
        self.order
            .iter()
            .take(want)
            .filter(|&&i| (b * self.z[i]).abs() <= tol * self.d[i].abs())
            .count()
    }

    /// Diagonalises `T_m` into `d` (eigenvalues) and `z` (last row of the eigenvector
    /// matrix); `order` sorts `d` descending. Errors when QL does not converge (only with
    /// non-finite entries).
    fn tridiag(&mut self, m: usize) -> Result<()> {
        // Scaled by a power of two (exact) to ‖T‖_max ≈ 1, so that the rotations may use
        // plain √(a² + b²) without overflow or underflow.
        let big = self.alpha[..m]
            .iter()
            .chain(&self.beta[..m - 1])
            .fold(0.0f64, |acc, v| acc.max(v.abs()));
        let unscale = if big > 0.0 && big.is_finite() {
            2f64.powi(big.log2().round() as i32)
        } else {
            1.0
        };
        let scale = 1.0 / unscale;
        self.d.clear();
        self.d.extend(self.alpha[..m].iter().map(|a| a * scale));
        self.e.clear();
        self.e.extend(self.beta[..m].iter().map(|b| b * scale));
        self.e[m - 1] = 0.0;
        self.z.clear();
        self.z.resize(m, 0.0);
        self.z[m - 1] = 1.0;
        if !tql(&mut self.d, &mut self.e, &mut self.z, 1) {
            return Err(Error::EigenNoConvergence {
                converged: 0,
                wanted: m,
                iterations: m,
                residual: f64::NAN,
            });
        }
        self.d.iter_mut().for_each(|v| *v *= unscale);
        self.order.clear();
        self.order.extend(0..m);
        let d = &self.d;
        self.order.sort_unstable_by(|&a, &b| d[b].total_cmp(&d[a]));
        Ok(())
    }

    /// Wanted Ritz values and their eigenvectors of `T_m`. The eigenvalues are those of
    /// the convergence test just made at step m (`d`, `order`); each wanted eigenvector
    /// comes from inverse iteration on `T_m − θ I` (O(m) per vector instead of the O(m³)
    /// of accumulating all QL rotations). The Lanczos θ of a beam are simple and far apart
    /// (θ_k ∝ k⁻⁴), so two iterations reach rounding level; the caller's Rayleigh-quotient
    /// consistency and M-orthonormality checks would catch a bad vector.
    fn finish(&mut self, m: usize, want: usize) -> Result<()> {
        debug_assert!(self.d.len() == m && self.order.len() == m);
        self.theta.clear();
        for &i in self.order.iter().take(want) {
            self.theta.push(self.d[i]);
        }
        self.s.clear();
        self.s.resize(want * m, 0.0);
        let norm = self.alpha[..m]
            .iter()
            .zip(&self.beta[..m])
            .fold(0.0f64, |acc, (a, b)| acc.max(a.abs() + 2.0 * b.abs()));
        for k in 0..want {
            let out = &mut self.s[k * m..(k + 1) * m];
            inverse_iteration(
                &self.alpha[..m],
                &self.beta[..m],
                self.theta[k],
                norm,
                &mut self.lu,
                out,
            );
        }
        Ok(())
    }

    /// Ritz vector `y = Q s` of the i-th wanted value (descending θ) into `out`.
    pub(crate) fn ritz_vector(&self, i: usize, out: &mut [f64]) {
        let (m, dim) = (self.steps, self.dim);
        assert!(out.len() == dim);
        let s = &self.s[i * m..(i + 1) * m];
        out.fill(0.0);
        for (r, &c) in s.iter().enumerate() {
            axpy(c, &self.q[r * dim..(r + 1) * dim], out);
        }
    }
}

/// Unit eigenvector of the symmetric tridiagonal `T` (diagonal `alpha`, off-diagonal
/// `beta[i]` between i and i + 1; `beta[m−1]` unused) for its eigenvalue `theta`, by two
/// steps of inverse iteration with `T − θ I` factored by Gaussian elimination with partial
/// pivoting (LAPACK `dgttrf`/`dgtts2`); a zero pivot is replaced by `ε ‖T‖` (`norm`).
/// `lu` is workspace.
fn inverse_iteration(
    alpha: &[f64],
    beta: &[f64],
    theta: f64,
    norm: f64,
    lu: &mut Vec<f64>,
    out: &mut [f64],
) {
    let m = alpha.len();
    if m == 1 {
        out[0] = 1.0;
        return;
    }
    lu.clear();
    lu.resize(5 * m, 0.0);
    let (dl, rest) = lu.split_at_mut(m);
    let (d, rest) = rest.split_at_mut(m);
    let (du, rest) = rest.split_at_mut(m);
    // `swap[i] = 1` where rows i and i + 1 were interchanged.
    let (du2, swap) = rest.split_at_mut(m);
    for i in 0..m {
        d[i] = alpha[i] - theta;
        dl[i] = beta[i];
        du[i] = beta[i];
    }
    let tiny = f64::EPSILON * norm.max(f64::MIN_POSITIVE);
    for i in 0..m - 1 {
        if d[i].abs() >= dl[i].abs() {
            if d[i] == 0.0 {
                d[i] = tiny;
            }
            let fact = dl[i] / d[i];
            dl[i] = fact;
            d[i + 1] -= fact * du[i];
        } else {
            let fact = d[i] / dl[i];
            d[i] = dl[i];
            dl[i] = fact;
            let temp = du[i];
            du[i] = d[i + 1];
            d[i + 1] = temp - fact * d[i + 1];
            if i + 2 < m {
                du2[i] = du[i + 1];
                du[i + 1] *= -fact;
            }
            swap[i] = 1.0;
        }
    }
    if d[m - 1] == 0.0 {
        d[m - 1] = tiny;
    }
    // Pseudo-random start (LCG, in [0.5, 1.5)): a constant vector would be orthogonal to
    // the antisymmetric eigenvectors of a persymmetric T.
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    for v in out.iter_mut() {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        *v = ((seed >> 11) as f64 / (1u64 << 53) as f64) + 0.5;
    }
    for _ in 0..2 {
        // L: forward, with the interchanges.
        for i in 0..m - 1 {
            if swap[i] != 0.0 {
                let t = out[i];
                out[i] = out[i + 1];
                out[i + 1] = t - dl[i] * out[i];
            } else {
                out[i + 1] -= dl[i] * out[i];
            }
        }
        // U: backward (two superdiagonals).
        out[m - 1] /= d[m - 1];
        out[m - 2] = (out[m - 2] - du[m - 2] * out[m - 1]) / d[m - 2];
        for i in (0..m.saturating_sub(2)).rev() {
            out[i] = (out[i] - du[i] * out[i + 1] - du2[i] * out[i + 2]) / d[i];
        }
        let nrm = dot(out, out).sqrt();
        out.iter_mut().for_each(|v| *v /= nrm);
    }
}

/// Steps until the next convergence test after one at step `m` with worst relative
/// residual `worst` (the previous test, if any, in `last`): with the observed rate
/// `ρ = (worst/r₀)^{1/(m−m₀)}` per step, about `s = ln(tol/worst)/ln ρ` more steps are
/// needed; test again after `⌈s/2⌉` of them (at least 1). Lanczos converges faster than
/// geometrically, so the estimate is pessimistic and halving it avoids most of the
/// O(m²) tridiagonal eigensolves at the price of rarely one step more than needed.
fn steps_to_next_check(last: Option<(usize, f64)>, m: usize, worst: f64, tol: f64) -> usize {
    let Some((m0, r0)) = last else { return 1 };
    let rate = (worst / r0).powf(1.0 / (m - m0) as f64);
    if !(rate > 0.0 && rate < 1.0 && worst > tol) {
        return 1;
    }
    let s = (tol / worst).ln() / rate.ln();
    if s.is_finite() {
        ((0.5 * s).ceil() as usize).clamp(1, 64)
    } else {
        1
    }
}

/// Dot product (four interleaved partial sums, so the adds pipeline; the summation order
/// is fixed, hence the result deterministic).
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert!(
        a.len() == b.len(),
        "dot of lengths {} and {}",
        a.len(),
        b.len()
    );
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut s = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut t = (s[0] + s[2]) + (s[1] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// `y += a x`.
pub(crate) fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Implicit QL with Wilkinson shifts for a symmetric tridiagonal matrix (diagonal `d`,
/// off-diagonal `e[i]` between i and i+1, `e[n−1] = 0`). The rotations are applied to
/// the `rows` rows of `z` (row-major, n columns). Returns false if an eigenvalue needs more
/// than 100 QL sweeps, which happens only for non-finite entries (finite input converges in
/// a few sweeps per eigenvalue); `d`, `z` are then meaningless.
fn tql(d: &mut [f64], e: &mut [f64], z: &mut [f64], rows: usize) -> bool {
    let n = d.len();
    if d.iter().chain(e.iter()).any(|v| !v.is_finite()) {
        return false;
    }
    for l in 0..n {
        let mut iter = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            iter += 1;
            if iter > 100 {
                return false;
            }
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = (g * g + 1.0).sqrt();
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut underflow = false;
            let mut i = m;
            while i > l {
                i -= 1;
                let f = s * e[i];
                let b = c * e[i];
                r = (f * f + g * g).sqrt();
                e[i + 1] = r;
                if r.abs() < f64::MIN_POSITIVE {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    underflow = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                for k in 0..rows {
                    let f = z[k * n + i + 1];
                    z[k * n + i + 1] = s * z[k * n + i] + c * f;
                    z[k * n + i] = c * z[k * n + i] - s * f;
                }
            }
            if underflow {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tql_works() {
        // T = tridiag(−1, 2, −1) of size n: eigenvalues 2 − 2 cos(kπ/(n+1)).
        let n = 9;
        let mut d = vec![2.0; n];
        let mut e = vec![-1.0; n];
        e[n - 1] = 0.0;
        let mut z = vec![0.0; n * n];
        for i in 0..n {
            z[i * n + i] = 1.0;
        }
        assert!(tql(&mut d, &mut e, &mut z, n));
        let mut got = d.clone();
        got.sort_by(f64::total_cmp);
        for (k, g) in got.iter().enumerate() {
            let want = 2.0 - 2.0 * ((k + 1) as f64 * std::f64::consts::PI / 10.0).cos();
            assert!((g - want).abs() < 1e-14);
        }
        // Columns of z are eigenvectors: T z_j = d_j z_j.
        for j in 0..n {
            for i in 0..n {
                let mut t = 2.0 * z[i * n + j];
                if i > 0 {
                    t -= z[(i - 1) * n + j];
                }
                if i + 1 < n {
                    t -= z[(i + 1) * n + j];
                }
                assert!((t - d[j] * z[i * n + j]).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn inverse_iteration_works() {
        // tridiag(−1, 2, −1), n = 9: eigenvector k is sin(i k π/10), eigenvalue
        // 2 − 2 cos(kπ/10); also with a pivot that needs the row interchange (k = 5 has
        // d₀ − θ = 0 on the first row).
        let n = 9;
        let alpha = vec![2.0; n];
        let beta = vec![-1.0; n];
        let mut lu = Vec::new();
        let mut v = vec![0.0; n];
        for k in 1..=n {
            let t = k as f64 * std::f64::consts::PI / 10.0;
            inverse_iteration(&alpha, &beta, 2.0 - 2.0 * t.cos(), 4.0, &mut lu, &mut v);
            let want: Vec<f64> = (1..=n).map(|i| (i as f64 * t).sin()).collect();
            let nrm = dot(&want, &want).sqrt();
            let sign = if dot(&want, &v) < 0.0 { -1.0 } else { 1.0 };
            for (a, b) in v.iter().zip(&want) {
                assert!(
                    (sign * a - b / nrm).abs() < 1e-13,
                    "k {k}: {a} vs {}",
                    b / nrm
                );
            }
        }
    }

    #[test]
    fn tql_captures_errors() {
        // Non-finite entries are reported, not looped on or panicked over.
        for bad in [f64::NAN, f64::INFINITY] {
            let mut d = vec![2.0, bad, 2.0];
            let mut e = vec![-1.0, -1.0, 0.0];
            let mut z = vec![0.0, 0.0, 1.0];
            assert!(!tql(&mut d, &mut e, &mut z, 1));
        }
    }
}
