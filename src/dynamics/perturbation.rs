//! Singular-perturbation split of the reduced model (docs/model.md#singular-perturbation-split).
//!
//! With `N = M(q = 0)⁻¹` partitioned as `N_θθ, N_θq, N_qθ, N_qq` (constants):
//!
//! - time scale `k_c = min_k K_qq[k,k]`, `ε = 1/√k_c` (= 1/ω_1);
//! - slow subsystem `θ'' = (τ_s + g_θ U_s)/J_0`;
//! - quasi-static deflection `q̄ = K_qq⁻¹ [N_qq⁻¹ N_qθ (τ_s + g_θ U_s) + g_q U_s]`
//!   (`= −K_qq⁻¹ m_θqᵀ τ_s / J_0` for `U_s = 0`, `g_θ = 0`);
//! - fast subsystem on `z = [q − q̄; q']`: `z' = A_z z + B_z u_f`,
//!   `A_z = [0 I; −N_qq K_qq 0]`, `B_z = [0 0; N_qθ  N_qθ g_θ + N_qq g_q]`,
//!   `u_f = [τ_f, U_f1 … U_fp]`, and in coordinates `x = S z`, `S = diag(S_1, S_2)`:
//!   `Â = S A_z S⁻¹`, `B̂ = S B_z`. Physical (tip-scaled) state: `S_1 = S_2 = Φ_L =
//!   diag(φ_k(L))` (m, m/s); literal fast-time-scale state: `S_1 = I/ε²`, `S_2 = I/ε`.

use super::ReducedModel;
use crate::model::FastState;
use nalgebra::{DMatrix, DVector};

/// Constants of the slow/fast split of a [`ReducedModel`] (docs/model.md#singular-perturbation-split).
#[derive(Debug, Clone, PartialEq)]
pub struct SlowFastSplit {
    /// `N_θθ` (1/(kg m²)).
    pub n_theta_theta: f64,
    /// `N_qθ` (n).
    pub n_q_theta: DVector<f64>,
    /// `N_qq` (n × n).
    pub n_qq: DMatrix<f64>,
    /// `ε = 1/√k_c` (s), `k_c` the smallest diagonal entry of `K_qq`.
    pub epsilon: f64,
    /// Quasi-static deflection per unit slow torque, `K_qq⁻¹ N_qq⁻¹ N_qθ` (n): with
    /// `U_s = 0`, `q̄ = c (τ_s + g_θ U_s) = c τ_s`.
    pub q_bar_per_torque: DVector<f64>,
}

impl SlowFastSplit {
    /// The split of `model` (its n modes).
    pub fn new(model: &ReducedModel) -> Self {
        model.assert_consistent();
        let n = model.modes();
        let minv = model
            .mass_at_rest()
            .try_inverse()
            .expect("M(0) of a validated reduced model is invertible");
        let n_qq = minv.view((1, 1), (n, n)).into_owned();
        let n_q_theta = minv.view((1, 0), (n, 1)).column(0).into_owned();
        let nqq_inv_nqt = n_qq
            .clone()
            .lu()
            .solve(&n_q_theta)
            .expect("N_qq is invertible");
        let q_bar_per_torque =
            DVector::from_fn(n, |k, _| nqq_inv_nqt[k] / (model.omega[k] * model.omega[k]));
        let k_c = model
            .omega
            .iter()
            .map(|w| w * w)
            .fold(f64::INFINITY, f64::min);
        SlowFastSplit {
            n_theta_theta: minv[(0, 0)],
            n_q_theta,
            n_qq,
            epsilon: 1.0 / k_c.sqrt(),
            q_bar_per_torque,
        }
    }

    /// Diagonals `(S_1, S_2)` of the coordinate scaling `x = S [q − q̄; q']`.
    pub fn scaling(&self, model: &ReducedModel, state: FastState) -> (DVector<f64>, DVector<f64>) {
        let n = model.modes();
        match state {
            FastState::Physical => (model.phi_tip.clone(), model.phi_tip.clone()),
            FastState::Scaled => (
                DVector::from_element(n, 1.0 / (self.epsilon * self.epsilon)),
                DVector::from_element(n, 1.0 / self.epsilon),
            ),
        }
    }

    /// Fast subsystem `(Â, B̂)` in the coordinates of `state` (2n × 2n, 2n × (1 + p)).
    pub fn fast_subsystem(
        &self,
        model: &ReducedModel,
        state: FastState,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = model.modes();
        let p = model.pairs();
        let (s1, s2) = self.scaling(model, state);
        let kq = DMatrix::from_diagonal(&model.omega.map(|w| w * w));
        let nk = &self.n_qq * kq;
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        for i in 0..n {
            a[(i, n + i)] = s1[i] / s2[i];
            for j in 0..n {
                a[(n + i, j)] = -s2[i] * nk[(i, j)] / s1[j];
            }
        }
        let bq_u = &self.n_q_theta * model.g_theta.transpose() + &self.n_qq * &model.g_q;
        let mut b = DMatrix::zeros(2 * n, 1 + p);
        for i in 0..n {
            b[(n + i, 0)] = s2[i] * self.n_q_theta[i];
            for j in 0..p {
                b[(n + i, 1 + j)] = s2[i] * bq_u[(i, j)];
            }
        }
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quasi_static_deflection_closed_form_works() {
        // docs/model.md#quasi-static-deflection: for U_s = 0, g_θ = 0, q̄ = −K⁻¹ m_θqᵀ τ_s / J_0.
        let m = ReducedModel::hand_made();
        let split = SlowFastSplit::new(&m);
        for k in 0..2 {
            let expected = -m.m_theta_q[k] / (m.j0 * m.omega[k] * m.omega[k]);
            assert!((split.q_bar_per_torque[k] - expected).abs() < 1e-12 * expected.abs());
        }
        assert!((split.epsilon - 1.0 / 42.0).abs() < 1e-15);
        // N_θθ = 1/(J_0 − |m|²) (Schur complement).
        let schur = m.j0 - m.m_theta_q.norm_squared();
        assert!((split.n_theta_theta - 1.0 / schur).abs() < 1e-9 / schur);
    }

    #[test]
    fn fast_subsystem_physical_and_scaled_are_similar_works() {
        // Both coordinates describe the same system: equal eigenvalues of Â, and the
        // physical Â has an identity upper-right block.
        let m = ReducedModel::hand_made();
        let split = SlowFastSplit::new(&m);
        let (ap, bp) = split.fast_subsystem(&m, FastState::Physical);
        let (as_, _) = split.fast_subsystem(&m, FastState::Scaled);
        assert!((ap[(0, 2)] - 1.0).abs() < 1e-15 && ap[(0, 3)].abs() < 1e-15);
        let mut ep: Vec<f64> = ap
            .complex_eigenvalues()
            .iter()
            .map(|c| c.im.abs())
            .collect();
        let mut es: Vec<f64> = as_
            .complex_eigenvalues()
            .iter()
            .map(|c| c.im.abs())
            .collect();
        ep.sort_by(f64::total_cmp);
        es.sort_by(f64::total_cmp);
        for (x, y) in ep.iter().zip(&es) {
            assert!((x - y).abs() < 1e-8 * y.max(1.0));
        }
        assert_eq!(bp.shape(), (4, 3));
        // Torque column: Φ_L N_qθ.
        assert!((bp[(2, 0)] - 3.5 * split.n_q_theta[0]).abs() < 1e-12);
    }
}
