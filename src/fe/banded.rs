//! Banded LDLᵀ factorisation (half-bandwidth 3, no pivoting) of a symmetric positive
//! definite matrix, and the bordered solve for the hub DOF by a Schur complement.
//!
//! Bordered system `[a cᵀ; c B] [t; x] = [f; g]` with banded SPD `B`:
//! `z = B⁻¹ c`, `s = a − cᵀ z` (once per factorisation), then
//! `x₀ = B⁻¹ g`, `t = (f − cᵀ x₀)/s`, `x = x₀ − z t`. Cost O(N) per solve.

use super::assembly::BAND;
use crate::error::{Error, Result};

/// Workspace and factor of `B = L D Lᵀ` (plus the border's Schur data).
#[derive(Debug, Clone, Default)]
pub(crate) struct BandedLdlt {
    n: usize,
    /// `f[4i] = D_i`, `f[4i + d] = L[i][i−d]` (d = 1…3).
    f: Vec<f64>,
    /// `1 / D_i`.
    dinv: Vec<f64>,
    bordered: bool,
    z: Vec<f64>,
    c: Vec<f64>,
    schur: f64,
}

impl BandedLdlt {
    /// Factors the banded `a` (`4n` entries). Error on a pivot `≤ 1e-14 |a_ii|`.
    pub(crate) fn factor(&mut self, a: &[f64], what: &'static str) -> Result<()> {
        let n = a.len() / 4;
        assert!(a.len() == 4 * n);
        self.n = n;
        self.bordered = false;
        self.f.clear();
        self.f.extend_from_slice(a);
        let f = &mut self.f;
        for i in 0..n {
            // Off-diagonal L[i][j], j = i−d, from the farthest to the nearest.
            for d in (1..=BAND.min(i)).rev() {
                let j = i - d;
                let mut v = f[4 * i + d];
                // Σ_k L[i][k] D_k L[j][k] over k < j with i − k ≤ 3.
                for k in (i.saturating_sub(BAND))..j {
                    v -= f[4 * i + (i - k)] * f[4 * k] * f[4 * j + (j - k)];
                }
                f[4 * i + d] = v / f[4 * j];
            }
            let mut di = f[4 * i];
            for k in (i.saturating_sub(BAND))..i {
                let lik = f[4 * i + (i - k)];
                di -= lik * lik * f[4 * k];
            }
            if di.is_nan() || di <= 1e-14 * a[4 * i].abs() {
                return Err(Error::NotPositiveDefinite {
                    what,
                    pivot: i,
                    value: di,
                });
            }
            f[4 * i] = di;
        }
        self.dinv.clear();
        self.dinv.extend((0..n).map(|i| 1.0 / self.f[4 * i]));
        Ok(())
    }

    /// Adds the border row `[a, cᵀ]` (θ first): computes `z = B⁻¹ c` and the Schur
    /// complement `s = a − cᵀ z`, which must be positive.
    pub(crate) fn set_border(&mut self, a: f64, c: &[f64], what: &'static str) -> Result<()> {
        assert!(c.len() == self.n);
        self.c.clear();
        self.c.extend_from_slice(c);
        self.z.clear();
        self.z.extend_from_slice(c);
        let mut z = std::mem::take(&mut self.z);
        self.solve_band(&mut z);
        let s = a - c.iter().zip(&z).map(|(x, y)| x * y).sum::<f64>();
        self.z = z;
        if s.is_nan() || s <= 1e-14 * a.abs() {
            return Err(Error::NotPositiveDefinite {
                what,
                pivot: 0,
                value: s,
            });
        }
        self.schur = s;
        self.bordered = true;
        Ok(())
    }

    /// Solves `B x = g` in place (banded part only): `L y = g`, then `Lᵀ x = D⁻¹ y`
    /// (`D⁻¹` stored). The interior rows run without branches.
    fn solve_band(&self, x: &mut [f64]) {
        let n = self.n;
        assert!(x.len() == n && self.f.len() == 4 * n && self.dinv.len() == n);
        let f = &self.f;
        let dinv = &self.dinv;
        let head = BAND.min(n);
        for i in 0..head {
            let mut v = x[i];
            for d in 1..=i {
                v -= f[4 * i + d] * x[i - d];
            }
            x[i] = v;
        }
        for i in head..n {
            let r = &f[4 * i..4 * i + 4];
            let xs = &x[i - BAND..i];
            let s = r[3] * xs[0] + r[2] * xs[1] + r[1] * xs[2];
            x[i] -= s;
        }
        // Backward: x_i = y_i / D_i − Σ_d L[i+d][i] x_{i+d}.
        let tail = n.saturating_sub(BAND);
        for i in (tail..n).rev() {
            let mut v = x[i] * dinv[i];
            for d in 1..n - i {
                v -= f[4 * (i + d) + d] * x[i + d];
            }
            x[i] = v;
        }
        for i in (0..tail).rev() {
            let r = &f[4 * i..4 * i + 16];
            let xs = &x[i + 1..i + 1 + BAND];
            let s = r[5] * xs[0] + r[10] * xs[1] + r[15] * xs[2];
            x[i] = x[i] * dinv[i] - s;
        }
    }

    /// Solves the full (bordered if a border is set, θ first) system in place.
    pub(crate) fn solve(&self, x: &mut [f64]) {
        if self.bordered {
            let (t, g) = x.split_at_mut(1);
            self.solve_band(g);
            let ct: f64 = self.c.iter().zip(g.iter()).map(|(a, b)| a * b).sum();
            let th = (t[0] - ct) / self.schur;
            for (gi, zi) in g.iter_mut().zip(&self.z) {
                *gi -= zi * th;
            }
            t[0] = th;
        } else {
            self.solve_band(x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::assembly::band_mul;

    #[test]
    fn banded_ldlt_works() {
        // A random diagonally dominant banded SPD matrix, bordered by a row.
        let n = 11;
        let mut a = vec![0.0; 4 * n];
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for i in 0..n {
            a[4 * i] = 4.0 + rnd();
            for d in 1..=3.min(i) {
                a[4 * i + d] = 0.5 * rnd();
            }
        }
        let c: Vec<f64> = (0..n).map(|_| 0.3 * rnd()).collect();
        let mut f = BandedLdlt::default();
        f.factor(&a, "test").unwrap();
        f.set_border(5.0, &c, "test").unwrap();
        let sol: Vec<f64> = (0..=n).map(|i| (i as f64).sin()).collect();
        // rhs = [a cᵀ; c B] sol
        let mut rhs = vec![0.0; n + 1];
        band_mul(&a, &sol[1..], &mut rhs[1..]);
        rhs[0] = 5.0 * sol[0];
        for i in 0..n {
            rhs[0] += c[i] * sol[i + 1];
            rhs[i + 1] += c[i] * sol[0];
        }
        f.solve(&mut rhs);
        // Well-conditioned (diagonally dominant) system: error at rounding level.
        for (x, y) in rhs.iter().zip(&sol) {
            assert!((x - y).abs() < 1e-13);
        }
        a[4 * 3] = -10.0;
        assert!(matches!(
            f.factor(&a, "test"),
            Err(Error::NotPositiveDefinite { pivot: 3, .. })
        ));
    }
}
