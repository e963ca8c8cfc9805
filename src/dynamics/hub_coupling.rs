//! Hub coupling of the assumed modes: the rigid-body mass data of the hub boundary
//! projected on the clamped beam modes.
//!
//! With the hub angle θ and the beam deflection `w(x, t) = Σ φ_k(x) q_k(t)` measured in
//! the rotating frame, the kinetic energy of hub, beam and tip holds the terms
//! `½ J_0 θ'² + θ' Σ m_θq[k] q_k'`; the two coefficients are integrated exactly element
//! by element with the cubic Hermite shape functions of the FE mesh the modes live on.

use crate::fe::{dot, elements, Modes};
use crate::model::Arm;

/// Rigid-body mass data of the hub boundary projected on clamped modes.
#[derive(Debug, Clone, PartialEq)]
pub struct HubCoupling {
    /// `J_0 = M_θθ` (kg m²).
    pub j0: f64,
    /// `m_θq[k] = M_θw φ_k` (kg m per unit modal coordinate).
    pub m_theta_q: Vec<f64>,
}

/// `J_0 = M_θθ = J_h + ∫ m (r+x)² dx + m_L (r+L)² + J_L` and
/// `m_θq[k] = M_θw φ_k = ∫ m (r+x) φ_k dx + m_L (r+L) φ_k(L) + J_L φ_k'(L)`, integrated
/// exactly element by element with the Hermite shape functions. Meant for clamped modes
/// (the assumed modes).
pub fn hub_coupling(arm: &Arm, modes: &Modes) -> HubCoupling {
    let mesh = &modes.mesh;
    let r = arm.hub.radius;
    let l = arm.beam.length;
    let (ml, jl) = (arm.tip.mass, arm.tip.rotary_inertia);
    let mut j0 = arm.hub.inertia + ml * (r + l) * (r + l) + jl;
    let mut m_theta_q = vec![0.0; modes.count()];
    for e in 0..mesh.elements() {
        let (xa, xb) = (mesh.nodes[e], mesh.nodes[e + 1]);
        let (c, jj) = elements::hub_coupling(mesh.sections[e], xb - xa, r + xa);
        j0 += jj;
        for (k, mq) in m_theta_q.iter_mut().enumerate() {
            *mq += dot(&c, &modes.nodal(k)[2 * e..2 * e + 4]);
        }
    }
    let last = 2 * mesh.elements();
    for (k, mq) in m_theta_q.iter_mut().enumerate() {
        let v = modes.nodal(k);
        *mq += ml * (r + l) * v[last] + jl * v[last + 1];
    }
    HubCoupling { j0, m_theta_q }
}
