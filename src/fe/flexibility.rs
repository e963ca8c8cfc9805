//! `K⁻¹ f` for the root-clamped beam without forming or factoring K (flexibility form).
//!
//! The Hermite element's strain energy is `2U = ∫ EI w''² dx = (EI/h)(ε₁² + 3 ε₂²)` with the
//! element strains `ε₁ = w'_b − w'_a` (rotation change, `h` times the mean curvature) and
//! `ε₂ = 2(w_a − w_b)/h + w'_a + w'_b` (`−h²/6` times the constant third derivative). So
//! `K = Bᵀ D B` with `D = diag(EI/h, 3EI/h)` per element and `B` square and block
//! bidiagonal (element e couples nodes e and e + 1, node 0 clamped), and
//! `K⁻¹ f = B⁻¹ D⁻¹ B⁻ᵀ f`:
//! - `Bᵀ s = f` from the tip to the root: the element "stresses" `s` are the sums of the
//!   loads outboard (equilibrium, shear and moment);
//! - `t = D⁻¹ s`;
//! - `B x = t` from the root to the tip: integrating the strains (compatibility).
//!
//! Both sweeps are sums of like terms, with no cancellation between the large entries of
//! K (`12 EI/h³` against `6 EI/h²` …): the assembled K and its LDLᵀ factor carry a
//! rounding error of `ε ‖K‖`, which is `ε κ(K) ∝ ε N⁴` relative to the lowest eigenvalue,
//! whereas this solve stays at a few `ε` per element. It is also cheaper (no
//! factorisation, about 12 flops per node).

use super::mesh::Mesh;

/// Per-element data of the flexibility solve (reused between solves).
#[derive(Debug, Clone, Default)]
pub(crate) struct Flexibility {
    /// `[h, 2/h, h/EI, h/(3 EI)]` per element.
    coef: Vec<[f64; 4]>,
}

impl Flexibility {
    /// Takes the element lengths and bending stiffnesses of `mesh`.
    pub(crate) fn setup(&mut self, mesh: &Mesh) {
        self.coef.clear();
        self.coef
            .extend(mesh.sections.iter().enumerate().map(|(e, s)| {
                let h = mesh.nodes[e + 1] - mesh.nodes[e];
                [h, 2.0 / h, h / s.ei, h / (3.0 * s.ei)]
            }));
    }

    /// Overwrites `x` (the free DOFs `[w_1, w'_1, …, w_N, w'_N]`, node 0 clamped) by
    /// `K⁻¹ x`. Panics if `x.len()` is not twice the element count.
    pub(crate) fn solve(&self, x: &mut [f64]) {
        let n = self.coef.len();
        assert!(
            x.len() == 2 * n,
            "flexibility solve: {} DOFs for {n} elements",
            x.len()
        );
        // Bᵀ s = f from the tip. Node e + 1 gets the element e on its left
        // (`[−(2/h) s₂, s₁ + s₂]`) and the element e + 1 on its right
        // (`[(2/h') s₂', s₂' − s₁']`, zero at the tip). t = D⁻¹ s overwrites f at node e + 1,
        // which is not needed again.
        let (mut s1n, mut s2n, mut r2n) = (0.0, 0.0, 0.0);
        for (c, xe) in self.coef.iter().zip(x.chunks_exact_mut(2)).rev() {
            let gw = xe[0] - r2n * s2n;
            let gt = xe[1] + s1n - s2n;
            let s2 = -0.5 * c[0] * gw;
            let s1 = gt - s2;
            xe[0] = s1 * c[2];
            xe[1] = s2 * c[3];
            (s1n, s2n, r2n) = (s1, s2, c[1]);
        }
        // B x = t from the root: w'_b = w'_a + ε₁, w_b = w_a + (h/2)(w'_a + w'_b − ε₂).
        let (mut wa, mut ra) = (0.0, 0.0);
        for (c, xe) in self.coef.iter().zip(x.chunks_exact_mut(2)) {
            let rb = ra + xe[0];
            let wb = wa + 0.5 * c[0] * (ra + rb - xe[1]);
            xe[0] = wb;
            xe[1] = rb;
            (wa, ra) = (wb, rb);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::assembly::band_mul;
    use crate::fe::Assembled;
    use crate::model::{Arm, Boundary, Layout};

    #[test]
    fn flexibility_solve_works() {
        // K (K⁻¹ f) = f with K assembled independently, on a stepped, non-uniform mesh.
        let arm = Arm::reference();
        let mesh = Mesh::build(&arm, &Layout::new(vec![0.0, 0.255]), 23).unwrap();
        let sys = Assembled::new(&arm, &mesh, Boundary::Clamped);
        let mut flex = Flexibility::default();
        flex.setup(&mesh);
        let n = 2 * mesh.elements();
        let f: Vec<f64> = (0..n).map(|i| (0.7 * i as f64).sin() + 0.2).collect();
        let mut x = f.clone();
        flex.solve(&mut x);
        let mut kx = vec![0.0; n];
        band_mul(&sys.kb, &x, &mut kx);
        // Backward error: |K x − f| ≤ c ε |K| |x| row by row (K x cancels heavily, so the
        // residual is only meaningful relative to |K| |x|).
        let kabs: Vec<f64> = sys.kb.iter().map(|v| v.abs()).collect();
        let xabs: Vec<f64> = x.iter().map(|v| v.abs()).collect();
        let mut kx_abs = vec![0.0; n];
        band_mul(&kabs, &xabs, &mut kx_abs);
        for i in 0..n {
            assert!(
                (kx[i] - f[i]).abs() <= 1e-14 * kx_abs[i],
                "row {i}: K x = {} vs f = {}, |K||x| = {}",
                kx[i],
                f[i],
                kx_abs[i]
            );
        }
        // And the solution itself against a dense LU solve (K is well conditioned at 23
        // elements).
        let dense = sys.stiffness_dense();
        let mut a = dense.clone();
        let mut b = f.clone();
        for c in 0..n {
            let p = (c..n)
                .max_by(|&i, &j| a[i * n + c].abs().total_cmp(&a[j * n + c].abs()))
                .unwrap();
            for k in 0..n {
                a.swap(c * n + k, p * n + k);
            }
            b.swap(c, p);
            for r in c + 1..n {
                let m = a[r * n + c] / a[c * n + c];
                for k in c..n {
                    a[r * n + k] -= m * a[c * n + k];
                }
                b[r] -= m * b[c];
            }
        }
        for r in (0..n).rev() {
            let mut v = b[r];
            for k in r + 1..n {
                v -= a[r * n + k] * b[k];
            }
            b[r] = v / a[r * n + r];
        }
        let xmax = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (u, v) in x.iter().zip(&b) {
            assert!((u - v).abs() <= 1e-9 * xmax, "{u} vs dense {v}");
        }
        // Tip load P on the bare uniform cantilever: w(L) = P L³/(3 EI), w'(L) = P L²/(2 EI)
        // (exact for cubic Hermite elements).
        let mesh = Mesh::build(&arm, &Layout::new(vec![]), 7).unwrap();
        flex.setup(&mesh);
        let mut x = vec![0.0; 14];
        x[12] = 2.0;
        flex.solve(&mut x);
        let (l, ei) = (arm.beam.length, arm.bare_section().ei);
        assert!((x[12] - 2.0 * l.powi(3) / (3.0 * ei)).abs() < 1e-14 * x[12].abs());
        assert!((x[13] - 2.0 * l * l / (2.0 * ei)).abs() < 1e-14 * x[13].abs());
    }
}
