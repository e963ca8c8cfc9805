//! Right-hand sides of the simulated plant (SPEC §4, §6).

use super::integrator::Rhs;
use super::trajectory::Quintic;
use crate::dynamics::ReducedModel;

/// The plant `[θ, q, θ', q']' = [θ', q', θ'', q'']` under held inputs (ZOH).
///
/// With `braked`, the hub is locked: θ' = θ'' = 0 and `q'' = g_q U − D q' − K q`.
#[derive(Debug, Clone, Copy)]
pub struct PlantRhs<'a> {
    /// The reduced model (plant modes).
    pub model: &'a ReducedModel,
    /// Held hub torque τ (N m).
    pub tau: f64,
    /// Held pair voltages U (p, V).
    pub u: &'a [f64],
    /// Hub locked.
    pub braked: bool,
}

impl PlantRhs<'_> {
    #[inline]
    fn eval_plant(&self, x: &[f64], dx: &mut [f64]) {
        let n = self.model.modes();
        dx[..n + 1].copy_from_slice(&x[n + 1..2 * n + 2]);
        let (head, qdd) = dx.split_at_mut(n + 2);
        if self.braked {
            head[0] = 0.0;
            head[n + 1] = 0.0;
            self.model.accelerations_braked(x, self.u, &mut qdd[..n]);
        } else {
            head[n + 1] = self.model.accelerations(x, self.tau, self.u, &mut qdd[..n]);
        }
    }
}

impl Rhs for PlantRhs<'_> {
    fn dim(&self) -> usize {
        self.model.state_len()
    }
    fn eval(&self, _t: f64, x: &[f64], dx: &mut [f64]) {
        self.eval_plant(x, dx);
    }
}

/// Number of integral states appended to the plant state by [`LoopRhs`].
pub(crate) const INTEGRALS: usize = 4;

/// The plant plus the run integrals as extra states (SPEC §6):
/// `[x, J_vib, J_res, ∫e² dt, ∫w_L² dt]` with integrands `½(q'ᵀq' + qᵀKq)`,
/// the same when `residual` is set (the step lies in t ≥ t_e), `(θ_d − θ)²`, `w_L²`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LoopRhs<'a> {
    pub plant: PlantRhs<'a>,
    pub trajectory: &'a Quintic,
    pub residual: bool,
}

impl Rhs for LoopRhs<'_> {
    fn dim(&self) -> usize {
        self.plant.model.state_len() + INTEGRALS
    }
    #[inline]
    fn eval(&self, t: f64, x: &[f64], dx: &mut [f64]) {
        let m = self.plant.model;
        let ns = m.state_len();
        self.plant.eval_plant(x, dx);
        let ev = m.vibration_energy(x);
        let e = self.trajectory.at(t).angle - x[0];
        let w = m.tip_deflection(x);
        dx[ns] = ev;
        dx[ns + 1] = if self.residual { ev } else { 0.0 };
        dx[ns + 2] = e * e;
        dx[ns + 3] = w * w;
    }
}
