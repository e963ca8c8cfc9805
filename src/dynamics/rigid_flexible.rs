//! The nonlinear rigid–flexible equations of motion of docs/model.md#equations-of-motion on a [`ReducedModel`].
//!
//! State layout used throughout the crate (plant with n modes), `x` of length `2n + 2`:
//!
//! ```text
//! x = [θ, q_1 … q_n, θ', q_1' … q_n']
//! ```
//!
//! Equations of motion (mass-normalised modes, `M_qq = I`):
//!
//! ```text
//! [ J_0 + qᵀq   m_θq ] [θ'']   [ 2 θ' qᵀ q'              ]   [ τ + g_θ U ]
//! [ m_θqᵀ       I    ] [q'' ] + [ −θ'² q + D q' + K q     ] = [ g_q U     ]
//! ```
//!
//! The Coriolis term `2 θ' qᵀ q'` is counted once, in the θ row. The system is solved by
//! the Schur complement on the θ row: with `f_θ = τ + g_θ U − 2 θ' qᵀq'` and
//! `f_q = g_q U + θ'² q − D q' − K q`,
//!
//! ```text
//! θ'' = (f_θ − m_θq f_q) / (J_0 + qᵀq − m_θq m_θqᵀ),   q'' = f_q − m_θqᵀ θ''
//! ```
//!
//! which needs no heap allocation. The energy
//! `E = ½ [θ' q']ᵀ M(q) [θ' q'] + ½ qᵀ K q` is conserved for τ = U = 0 and ζ = 0.
//!
//! Braked hub (docs/model.md#hub-lock): θ' = 0 and θ fixed, `q'' + D q' + K q = g_q U`; the lock itself is
//! impulsive with the flexible momentum continuous, `q'⁺ = q'⁻ + m_θqᵀ θ'⁻`.

// Numeric kernel: several arrays indexed in parallel by mode/pair.
#![allow(clippy::needless_range_loop)]

use super::ReducedModel;
use crate::error::{Error, Result};

impl ReducedModel {
    /// Length `2n + 2` of the mechanical state `[θ, q, θ', q']`.
    pub fn state_len(&self) -> usize {
        2 * self.modes() + 2
    }

    /// Checks the data: finite entries, ω_k > 0, and a positive-definite mass matrix at
    /// rest (`J_0 − m_θq m_θqᵀ > 0`, the Schur complement of `M_qq = I`).
    pub fn validate(&self) -> Result<()> {
        self.assert_consistent();
        let finite = self.j0.is_finite()
            && self.m_theta_q.iter().all(|v| v.is_finite())
            && self.omega.iter().all(|v| v.is_finite() && *v > 0.0)
            && self.zeta.iter().all(|v| v.is_finite() && *v >= 0.0)
            && self.g_q.iter().all(|v| v.is_finite())
            && self.g_theta.iter().all(|v| v.is_finite());
        if !finite {
            return Err(Error::Numerical(
                "reduced model has a non-finite entry, a non-positive frequency or a negative damping ratio"
                    .to_string(),
            ));
        }
        let schur = self.j0 - self.m_theta_q.norm_squared();
        if schur <= 0.0 {
            return Err(Error::NotPositiveDefinite {
                what: "mass matrix at rest of the reduced model",
                pivot: 0,
                value: schur,
            });
        }
        Ok(())
    }

    /// Tip deflection `w_L = φ(L) q` (m) of the state `x`.
    #[inline]
    pub fn tip_deflection(&self, x: &[f64]) -> f64 {
        let n = self.modes();
        (0..n).map(|k| self.phi_tip[k] * x[1 + k]).sum()
    }

    /// Tip angle `θ_tip = θ + w_L / (r + L)` (rad) of the state `x`.
    #[inline]
    pub fn tip_angle(&self, x: &[f64]) -> f64 {
        x[0] + self.tip_deflection(x) / self.tip_radius
    }

    /// Accelerations of the free hub: writes q'' into `qdd` (n) and returns θ''.
    ///
    /// `x` is `[θ, q, θ', q']` (2n + 2), `tau` the hub torque (N m), `u` the pair voltages
    /// (p, V). No allocation.
    #[track_caller]
    #[inline]
    pub fn accelerations(&self, x: &[f64], tau: f64, u: &[f64], qdd: &mut [f64]) -> f64 {
        let n = self.modes();
        let p = self.pairs();
        assert!(
            x.len() >= 2 * n + 2 && qdd.len() == n && u.len() == p,
            "state/input sizes"
        );
        let q = &x[1..=n];
        let thd = x[n + 1];
        let qd = &x[n + 2..2 * n + 2];
        let mut qq = 0.0;
        let mut qqd = 0.0;
        for k in 0..n {
            qq += q[k] * q[k];
            qqd += q[k] * qd[k];
        }
        let mut f0 = tau - 2.0 * thd * qqd;
        for i in 0..p {
            f0 += self.g_theta[i] * u[i];
        }
        let mut mf = 0.0;
        let mut mm = 0.0;
        for k in 0..n {
            let w = self.omega[k];
            let mut fk = thd * thd * q[k] - 2.0 * self.zeta[k] * w * qd[k] - w * w * q[k];
            for i in 0..p {
                fk += self.g_q[(k, i)] * u[i];
            }
            qdd[k] = fk;
            mf += self.m_theta_q[k] * fk;
            mm += self.m_theta_q[k] * self.m_theta_q[k];
        }
        let thdd = (f0 - mf) / (self.j0 + qq - mm);
        for k in 0..n {
            qdd[k] -= self.m_theta_q[k] * thdd;
        }
        thdd
    }

    /// Accelerations with the hub locked (θ'' = 0): `q'' = g_q U − D q' − K q` into `qdd`.
    #[track_caller]
    #[inline]
    pub fn accelerations_braked(&self, x: &[f64], u: &[f64], qdd: &mut [f64]) {
        let n = self.modes();
        let p = self.pairs();
        assert!(
            x.len() >= 2 * n + 2 && qdd.len() == n && u.len() == p,
            "state/input sizes"
        );
        for k in 0..n {
            let w = self.omega[k];
            let mut fk = -2.0 * self.zeta[k] * w * x[n + 2 + k] - w * w * x[1 + k];
            for i in 0..p {
                fk += self.g_q[(k, i)] * u[i];
            }
            qdd[k] = fk;
        }
    }

    /// Mechanical energy `E = ½ [θ' q']ᵀ M(q) [θ' q'] + ½ qᵀ K q` (J) of the state `x`.
    #[track_caller]
    pub fn energy(&self, x: &[f64]) -> f64 {
        let n = self.modes();
        assert!(x.len() >= 2 * n + 2, "state size");
        let thd = x[n + 1];
        let mut qq = 0.0;
        let mut mqd = 0.0;
        let mut kin_q = 0.0;
        let mut pot = 0.0;
        for k in 0..n {
            let (qk, qdk, w) = (x[1 + k], x[n + 2 + k], self.omega[k]);
            qq += qk * qk;
            mqd += self.m_theta_q[k] * qdk;
            kin_q += qdk * qdk;
            pot += w * w * qk * qk;
        }
        0.5 * ((self.j0 + qq) * thd * thd + 2.0 * thd * mqd + kin_q) + 0.5 * pot
    }

    /// Vibration energy `½ (q'ᵀ q' + qᵀ K q)` (J) of the state `x` (the J_vib integrand).
    #[inline]
    pub fn vibration_energy(&self, x: &[f64]) -> f64 {
        let n = self.modes();
        let mut e = 0.0;
        for k in 0..n {
            let (qk, qdk, w) = (x[1 + k], x[n + 2 + k], self.omega[k]);
            e += qdk * qdk + w * w * qk * qk;
        }
        0.5 * e
    }

    /// Impulsive hub lock: `q'⁺ = q'⁻ + m_θqᵀ θ'⁻`, then θ' = 0 (θ and q unchanged).
    /// Returns the kinetic energy removed, `½ θ'⁻² (J_0 + qᵀq − m_θq m_θqᵀ)`.
    pub fn lock_hub(&self, x: &mut [f64]) -> f64 {
        let n = self.modes();
        let thd = x[n + 1];
        let before = self.energy(x);
        for k in 0..n {
            x[n + 2 + k] += self.m_theta_q[k] * thd;
        }
        x[n + 1] = 0.0;
        before - self.energy(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// [`ReducedModel::hand_made`] with modal damping ζ = [0.01, 0.02].
    pub(crate) fn sample() -> ReducedModel {
        ReducedModel {
            zeta: DVector::from_vec(vec![0.01, 0.02]),
            ..ReducedModel::hand_made()
        }
    }

    #[test]
    fn accelerations_solve_the_mass_system_works() {
        // Compare with a dense solve of M(q) [θ''; q''] = rhs (independent path).
        let m = sample();
        let x = [0.3, 0.002, -0.0004, 1.2, 0.05, -0.3];
        let u = [12.0, -40.0];
        let tau = 0.07;
        let mut qdd = [0.0; 2];
        let thdd = m.accelerations(&x, tau, &u, &mut qdd);
        let q = DVector::from_vec(vec![x[1], x[2]]);
        let qd = DVector::from_vec(vec![x[4], x[5]]);
        let mut mass = m.mass_at_rest();
        mass[(0, 0)] += q.norm_squared();
        let uv = DVector::from_vec(u.to_vec());
        let mut rhs = DVector::zeros(3);
        rhs[0] = tau + m.g_theta.dot(&uv) - 2.0 * x[3] * q.dot(&qd);
        let gu = &m.g_q * &uv;
        for k in 0..2 {
            let w = m.omega[k];
            rhs[k + 1] = gu[k] + x[3] * x[3] * q[k] - 2.0 * m.zeta[k] * w * qd[k] - w * w * q[k];
        }
        let sol = mass.lu().solve(&rhs).unwrap();
        // Round-off level: a 3×3 solve with condition number ≈ 1e2.
        assert!((sol[0] - thdd).abs() < 1e-10 * sol[0].abs().max(1.0));
        for k in 0..2 {
            assert!((sol[k + 1] - qdd[k]).abs() < 1e-10 * sol[k + 1].abs().max(1.0));
        }
    }

    #[test]
    fn lock_hub_removes_the_schur_kinetic_energy_works() {
        let m = sample();
        let mut x = [0.3, 0.002, -0.0004, 1.2, 0.05, -0.3];
        let (thd, qq) = (x[3], x[1] * x[1] + x[2] * x[2]);
        let expected = 0.5 * thd * thd * (m.j0 + qq - m.m_theta_q.norm_squared());
        let removed = m.lock_hub(&mut x);
        assert!((removed - expected).abs() < 1e-12 * expected);
        assert!(x[3].abs() < 1e-300);
    }

    #[test]
    fn validate_captures_errors() {
        let mut m = sample();
        assert!(m.validate().is_ok());
        m.j0 = 0.005;
        assert!(matches!(
            m.validate(),
            Err(Error::NotPositiveDefinite { .. })
        ));
    }
}
