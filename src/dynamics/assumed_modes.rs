//! Building the reduced model from the finite-element clamped modes (docs/model.md#modal-input-of-a-pair, docs/model.md#assumed-modes).
//!
//! - `J_0 = M_θθ`, `m_θq = M_θw Φ` from [`super::hub_coupling`];
//! - `K_qq = diag(ω_k²)`, `D_qq = diag(2 ζ ω_k)`, `M_qq = I` (mass-normalised modes);
//! - `g_q[k,i] = κ (φ_k'(x_1) − φ_k'(x_0))` on the pair's active span
//!   `[x_0, x_1]` = [`Arm::active_span`]`(a_i, δ)`: the geometric span `[a_i, a_i + L_p]`
//!   for δ = 0, shortened by the end loss δ at each free patch end; [`ReducedModel::from_fe`]
//!   takes δ from the arm (`Actuator::end_loss`, study key `actuator.end_loss`),
//!   [`ReducedModel::from_fe_with_end_loss`] takes it as an argument;
//! - `g_θ[i] = 0` (`consistent`) or `κ` (`paper`);
//! - `φ_k(L)`, `r + L`, `h_b/2` for the outputs.

use super::hub_coupling;
use super::ReducedModel;
use crate::error::{Error, Result};
use crate::fe::Modes;
use crate::model::{Arm, Boundary, Layout, PiezoHubCoupling};
use nalgebra::{DMatrix, DVector};

impl ReducedModel {
    /// The reduced model of `arm` with pairs `layout`, from its clamped `modes` (all of
    /// them are used), pair input on the hub by `coupling`, modal damping ratio `zeta`,
    /// the pair moments on the active spans of the arm's end loss
    /// (`arm.actuator.end_loss`; 0: the geometric spans).
    ///
    /// Errors: modes that are not clamped modes, a negative or non-finite `zeta`, an end
    /// loss that leaves no active length, or a reduced mass matrix that is not positive
    /// definite.
    pub fn from_fe(
        arm: &Arm,
        layout: &Layout,
        modes: &Modes,
        coupling: PiezoHubCoupling,
        zeta: f64,
    ) -> Result<Self> {
        Self::from_fe_with_end_loss(arm, layout, modes, coupling, zeta, arm.actuator.end_loss)
    }

    /// [`ReducedModel::from_fe`] with the pair moments on the active spans
    /// [`Arm::active_span`]`(a_i, end_loss)` (e.g. `end_loss =`
    /// [`crate::model::Actuator::reference_end_loss`]), whatever `arm.actuator.end_loss` is.
    ///
    /// Errors: as `from_fe`, and an end loss that is negative, non-finite, or leaves no
    /// active length (`2 δ ≥ L_p`).
    pub fn from_fe_with_end_loss(
        arm: &Arm,
        layout: &Layout,
        modes: &Modes,
        coupling: PiezoHubCoupling,
        zeta: f64,
        end_loss: f64,
    ) -> Result<Self> {
        if !(end_loss.is_finite() && end_loss >= 0.0 && 2.0 * end_loss < arm.actuator.length) {
            return Err(Error::invalid(
                "actuator.end_loss",
                format!(
                    "must be finite, ≥ 0 and below half the patch length {} m, got {end_loss}",
                    arm.actuator.length
                ),
            ));
        }
        if modes.boundary != Boundary::Clamped {
            return Err(Error::invalid(
                "mesh.boundary",
                "the assumed modes of the reduced model are the clamped modes",
            ));
        }
        if !(zeta.is_finite() && zeta >= 0.0) {
            return Err(Error::invalid(
                "damping.ratio",
                format!("must be finite and ≥ 0, got {zeta}"),
            ));
        }
        let n = modes.count();
        let p = layout.pairs();
        let kappa = arm.kappa();
        let l = arm.beam.length;
        let hc = hub_coupling(arm, modes);
        let g_q = DMatrix::from_fn(n, p, |k, i| {
            let (x0, x1) = arm.active_span(layout.starts()[i], end_loss);
            kappa * (modes.shape_at(k, x1).slope - modes.shape_at(k, x0).slope)
        });
        let g_theta = DVector::from_element(
            p,
            match coupling {
                PiezoHubCoupling::Consistent => 0.0,
                PiezoHubCoupling::Paper => kappa,
            },
        );
        let model = ReducedModel {
            j0: hc.j0,
            m_theta_q: DVector::from_vec(hc.m_theta_q),
            omega: DVector::from_vec(modes.omega.clone()),
            zeta: DVector::from_element(n, zeta),
            g_q,
            g_theta,
            kappa,
            phi_tip: DVector::from_fn(n, |k, _| modes.shape_at(k, l).w),
            tip_radius: arm.hub.radius + l,
            half_thickness: 0.5 * arm.beam.thickness,
        };
        model.validate()?;
        Ok(model)
    }
}
