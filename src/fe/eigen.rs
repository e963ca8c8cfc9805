//! Shift-invert Lanczos with full M-reorthogonalisation for the few lowest eigenpairs of
//! `K φ = λ M φ`.
//!
//! The operator `Op = (K − σM)⁻¹ M` is self-adjoint in the M-inner product and has the
//! eigenvalues `θ = 1/(λ − σ)`, largest for the λ nearest above σ. Lanczos builds an
//! M-orthonormal basis `Q` (each new vector is Gram–Schmidt'ed twice against all previous
//! ones, "twice is enough") and the tridiagonal `T = Qᵀ M Op Q`; the Ritz pair `(θ_i, Q s_i)`
//! has the residual `‖Op y − θ y‖_M = |β_m s_{m,i}|`, which is the convergence test
//! (relative to θ_i). Each step costs one banded solve and one banded product: O(N).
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
    /// Wanted Ritz values θ, descending.
    pub(crate) theta: Vec<f64>,
    /// Lanczos steps taken in the last run.
    pub(crate) steps: usize,
    dim: usize,
}

impl Lanczos {
    /// Runs Lanczos until the `want` largest Ritz values of `Op` have relative residual
    /// `≤ tol`. `solve(x)` overwrites `x` by `(K − σM)⁻¹ x`; `mass(x, y)` sets `y = M x`.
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
        self.alpha.clear();
        self.beta.clear();
        // Deterministic pseudo-random start vector (LCG), so that no mode is missed.
        let mut seed = 0x853c_49e6_748f_ea9bu64;
        for wi in self.w.iter_mut() {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            *wi = ((seed >> 11) as f64 / (1u64 << 53) as f64) + 0.5;
        }
        mass(&self.w, &mut self.u);
        let nrm = dot(&self.w, &self.u).sqrt();
        for k in 0..dim {
            self.q[k] = self.w[k] / nrm;
            self.p[k] = self.u[k] / nrm;
        }
        let mut worst = f64::INFINITY;
        let mut j = 0;
        loop {
            // w = Op q_j = (K − σM)⁻¹ M q_j, with M q_j = p_j stored.
            self.w.copy_from_slice(&self.p[j * dim..(j + 1) * dim]);
            solve(&mut self.w);
            let a = dot(&self.p[j * dim..(j + 1) * dim], &self.w);
            self.alpha.push(a);
            // Full reorthogonalisation (classical Gram–Schmidt, twice), which also
            // removes the α q_j and β q_{j−1} terms of the three-term recurrence.
            for _pass in 0..2 {
                for i in 0..=j {
                    let c = dot(&self.p[i * dim..(i + 1) * dim], &self.w);
                    axpy(-c, &self.q[i * dim..(i + 1) * dim], &mut self.w);
                }
            }
            mass(&self.w, &mut self.u);
            let b = dot(&self.w, &self.u).max(0.0).sqrt();
            self.beta.push(b);
            let m = j + 1;
            let exhausted = m == max_steps || b <= 1e-14 * a.abs();
            if m >= want {
                worst = self.check(m, want, b)?;
                if worst <= tol || (m == dim && b <= 1e-14 * a.abs()) {
                    break;
                }
            }
            if exhausted {
                return Err(Error::EigenNoConvergence {
                    converged: self.count_converged(want, tol, b),
                    wanted: want,
                    iterations: m,
                    residual: worst,
                });
            }
            let (qn, pn) = (
                &mut self.q[m * dim..(m + 1) * dim],
                &mut self.p[m * dim..(m + 1) * dim],
            );
            for k in 0..dim {
                qn[k] = self.w[k] / b;
                pn[k] = self.u[k] / b;
            }
            j += 1;
        }
        self.steps = j + 1;
        self.finish(self.steps, want)
    }

    /// Eigenvalues of `T_m` and the last components of its eigenvectors; returns the worst
    /// relative residual `|β s_{m,i}|/θ_i` over the `want` largest θ.
    fn check(&mut self, m: usize, want: usize, b: f64) -> Result<f64> {
        self.tridiag(m, false)?;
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
    /// matrix if `!full`, the whole m×m row-major matrix if `full`); `order` sorts `d`
    /// descending. Errors when QL does not converge (only with non-finite entries).
    fn tridiag(&mut self, m: usize, full: bool) -> Result<()> {
        self.d.clear();
        self.d.extend_from_slice(&self.alpha[..m]);
        self.e.clear();
        self.e.extend_from_slice(&self.beta[..m]);
        self.e[m - 1] = 0.0;
        let rows = if full { m } else { 1 };
        self.z.clear();
        self.z.resize(rows * m, 0.0);
        if full {
            for i in 0..m {
                self.z[i * m + i] = 1.0;
            }
        } else {
            self.z[m - 1] = 1.0;
        }
        if !tql(&mut self.d, &mut self.e, &mut self.z, rows) {
            return Err(Error::EigenNoConvergence {
                converged: 0,
                wanted: m,
                iterations: m,
                residual: f64::NAN,
            });
        }
        self.order.clear();
        self.order.extend(0..m);
        let d = &self.d;
        self.order.sort_unstable_by(|&a, &b| d[b].total_cmp(&d[a]));
        Ok(())
    }

    fn finish(&mut self, m: usize, want: usize) -> Result<()> {
        self.tridiag(m, true)?;
        self.theta.clear();
        for &i in self.order.iter().take(want) {
            self.theta.push(self.d[i]);
        }
        Ok(())
    }

    /// Ritz vector `y = Q s` of the i-th wanted value (descending θ) into `out`.
    pub(crate) fn ritz_vector(&self, i: usize, out: &mut [f64]) {
        let (m, dim) = (self.steps, self.dim);
        assert!(out.len() == dim);
        let col = self.order[i];
        out.fill(0.0);
        for r in 0..m {
            axpy(self.z[r * m + col], &self.q[r * dim..(r + 1) * dim], out);
        }
    }
}

/// Dot product.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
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
            let mut r = g.hypot(1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut underflow = false;
            let mut i = m;
            while i > l {
                i -= 1;
                let f = s * e[i];
                let b = c * e[i];
                r = f.hypot(g);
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
