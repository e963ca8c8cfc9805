//! The reduced model linearised at rest (`q = 0`, `θ' = q' = 0`, any θ).
//!
//! The velocity-dependent terms `2θ' qᵀq'` and `−θ'² q` and the `qᵀq` in the inertia are of
//! second order at rest, so
//!
//! ```text
//! M(0) [θ''; q''] + diag(0, D) [θ'; q'] + diag(0, K) [θ; q] = G u,
//! G = [[1, g_θᵀ], [0, g_q]],  u = [τ, U_1 … U_p]
//! ```
//!
//! and on the plant state `x = [θ, q, θ', q']`: `ẋ = A x + B u` with
//! `A = [[0, I], [−M(0)⁻¹ diag(0, K), −M(0)⁻¹ diag(0, D)]]`, `B = [[0], [M(0)⁻¹ G]]`.

use super::ReducedModel;
use nalgebra::DMatrix;

impl ReducedModel {
    /// `(A, B)` of the model linearised at rest, state `[θ, q, θ', q']` (2n + 2), inputs
    /// `[τ, U]` (1 + p) (see the module docs).
    pub fn linearised_at_rest(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        self.assert_consistent();
        let n = self.modes();
        let p = self.pairs();
        let m = n + 1;
        let minv = self
            .mass_at_rest()
            .try_inverse()
            .expect("M(0) of a validated reduced model is invertible");
        let mut kk = DMatrix::zeros(m, m);
        let mut dd = DMatrix::zeros(m, m);
        for k in 0..n {
            let w = self.omega[k];
            kk[(k + 1, k + 1)] = w * w;
            dd[(k + 1, k + 1)] = 2.0 * self.zeta[k] * w;
        }
        let mut g = DMatrix::zeros(m, 1 + p);
        g[(0, 0)] = 1.0;
        for i in 0..p {
            g[(0, 1 + i)] = self.g_theta[i];
            for k in 0..n {
                g[(k + 1, 1 + i)] = self.g_q[(k, i)];
            }
        }
        let mut a = DMatrix::zeros(2 * m, 2 * m);
        a.view_mut((0, m), (m, m)).fill_with_identity();
        a.view_mut((m, 0), (m, m)).copy_from(&(-&minv * kk));
        a.view_mut((m, m), (m, m)).copy_from(&(-&minv * dd));
        let mut b = DMatrix::zeros(2 * m, 1 + p);
        b.view_mut((m, 0), (m, 1 + p)).copy_from(&(&minv * g));
        (a, b)
    }
}
