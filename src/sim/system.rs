//! Right-hand sides of the simulated plant (docs/model.md#equations-of-motion, docs/simulation.md#sampling-and-integration).

use super::integrator::Rhs;
use crate::control::Quintic;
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

/// Constants of the plant's right-hand side, flattened out of a [`ReducedModel`] once per
/// run so that the sample loop reads plain slices (no nalgebra indexing, no
/// recomputation of `m_θq m_θqᵀ`, `ω²`, `2ζω`).
///
/// Under the zero-order hold the input terms are constant over a control period, so
/// [`Kernel::hold`] folds them once per period: `f_τ = τ + g_θ U`, `f_u = g_q U`.
#[derive(Debug, Clone, Default)]
pub(crate) struct Kernel {
    pub(super) n: usize,
    pub(super) j0: f64,
    /// `m_θq m_θqᵀ`.
    pub(super) mm: f64,
    /// `m_θq` (n).
    pub(super) m: Vec<f64>,
    /// `ω_k²` (n).
    pub(super) w2: Vec<f64>,
    /// `2 ζ_k ω_k` (n).
    pub(super) c: Vec<f64>,
    /// `φ_k(L)` (n).
    pub(super) phi: Vec<f64>,
    /// `g_q` row-major (n × p).
    pub(super) gq: Vec<f64>,
    /// `g_θ` (p).
    pub(super) gt: Vec<f64>,
    /// Held `τ + g_θ U`.
    pub(super) f_tau: f64,
    /// Held `g_q U` (n).
    pub(super) f_u: Vec<f64>,
    /// Hub locked for the held period.
    pub(super) braked: bool,
}

impl Kernel {
    /// Refills the constants from `model` (reuses the buffers' capacity).
    pub(crate) fn load(&mut self, model: &ReducedModel) {
        model.assert_consistent();
        let n = model.modes();
        let p = model.pairs();
        self.n = n;
        self.j0 = model.j0;
        self.mm = model.m_theta_q.norm_squared();
        let fill = |v: &mut Vec<f64>, it: &mut dyn Iterator<Item = f64>| {
            v.clear();
            v.extend(it);
        };
        fill(&mut self.m, &mut model.m_theta_q.iter().copied());
        fill(&mut self.w2, &mut model.omega.iter().map(|w| w * w));
        fill(
            &mut self.c,
            &mut model
                .omega
                .iter()
                .zip(&model.zeta)
                .map(|(w, z)| 2.0 * z * w),
        );
        fill(&mut self.phi, &mut model.phi_tip.iter().copied());
        fill(
            &mut self.gq,
            &mut (0..n * p).map(|j| model.g_q[(j / p, j % p)]),
        );
        fill(&mut self.gt, &mut model.g_theta.iter().copied());
        self.f_u.clear();
        self.f_u.resize(n, 0.0);
        self.f_tau = 0.0;
        self.braked = false;
    }

    /// Folds the held inputs of one period: `f_τ = τ + g_θ U`, `f_u = g_q U`.
    #[track_caller]
    pub(crate) fn hold(&mut self, tau: f64, u: &[f64], braked: bool) {
        let p = self.gt.len();
        assert_eq!(u.len(), p, "held voltages");
        match p {
            1 => self.hold_sized::<1>(tau, u),
            2 => self.hold_sized::<2>(tau, u),
            3 => self.hold_sized::<3>(tau, u),
            4 => self.hold_sized::<4>(tau, u),
            _ => self.hold_sized::<0>(tau, u),
        }
        self.braked = braked;
    }

    /// [`Kernel::hold`]'s sums for `P` pairs (0: the runtime count): each dot product
    /// starts from −0.0 and adds in pair order, as `Iterator::sum` does.
    #[inline(always)]
    fn hold_sized<const P: usize>(&mut self, tau: f64, u: &[f64]) {
        let p = if P == 0 { self.gt.len() } else { P };
        let dot = |g: &[f64]| {
            let mut v = -0.0;
            for (gj, uj) in g[..p].iter().zip(&u[..p]) {
                v += gj * uj;
            }
            v
        };
        self.f_tau = tau + dot(&self.gt);
        for (k, f) in self.f_u.iter_mut().enumerate() {
            *f = dot(&self.gq[k * p..]);
        }
    }

    /// Tip deflection `φ(L) q` of the state `x`.
    #[inline]
    pub(crate) fn tip(&self, x: &[f64]) -> f64 {
        self.phi
            .iter()
            .zip(&x[1..=self.n])
            .map(|(p, q)| p * q)
            .sum()
    }
}

/// The plant plus the run integrals as extra states (docs/simulation.md#sampling-and-integration):
/// `[x, J_vib, J_res, ∫e² dt, ∫w_L² dt]` with integrands `½(q'ᵀq' + qᵀKq)`,
/// the same when `residual` is set (the step lies in t ≥ t_e), `(θ_d − θ)²`, `w_L²`.
///
/// The same equations as [`ReducedModel::accelerations`] (Schur complement on the θ row),
/// fused with the integrands in one pass over the modes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LoopRhs<'a> {
    pub kernel: &'a Kernel,
    pub trajectory: &'a Quintic,
    pub residual: bool,
}

impl Rhs for LoopRhs<'_> {
    fn dim(&self) -> usize {
        2 * self.kernel.n + 2 + INTEGRALS
    }
    #[inline]
    fn eval(&self, t: f64, x: &[f64], dx: &mut [f64]) {
        // Constant mode counts (1 to 4) get unrolled instances.
        match self.kernel.n {
            1 => self.eval_sized::<1>(t, x, dx),
            2 => self.eval_sized::<2>(t, x, dx),
            3 => self.eval_sized::<3>(t, x, dx),
            4 => self.eval_sized::<4>(t, x, dx),
            _ => self.eval_sized::<0>(t, x, dx),
        }
    }
}

impl LoopRhs<'_> {
    /// [`Rhs::eval`] for `N` modes (0: the runtime count); the same operations in the
    /// same order for every `N`.
    #[inline(always)]
    fn eval_sized<const N: usize>(&self, t: f64, x: &[f64], dx: &mut [f64]) {
        let kn = self.kernel;
        let n = if N == 0 { kn.n } else { N };
        let ns = 2 * n + 2;
        let x = &x[..ns];
        let (dx, dxi) = dx[..ns + INTEGRALS].split_at_mut(ns);
        let q = &x[1..=n];
        let thd = x[n + 1];
        let qd = &x[n + 2..];
        // Element-wise (a runtime-length copy_from_slice calls memmove).
        for (d, v) in dx[..=n].iter_mut().zip(&x[n + 1..]) {
            *d = *v;
        }
        let (head, qdd) = dx.split_at_mut(n + 2);
        let (f_u, c, w2s, m, phi) = (
            &kn.f_u[..n],
            &kn.c[..n],
            &kn.w2[..n],
            &kn.m[..n],
            &kn.phi[..n],
        );
        let (mut qq, mut qqd, mut mf, mut ev, mut w) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let th2 = if kn.braked { 0.0 } else { thd * thd };
        for k in 0..n {
            let (qk, qdk, w2) = (q[k], qd[k], w2s[k]);
            let fk = f_u[k] + th2 * qk - c[k] * qdk - w2 * qk;
            qdd[k] = fk;
            mf += m[k] * fk;
            qq += qk * qk;
            qqd += qk * qdk;
            ev += qdk * qdk + w2 * qk * qk;
            w += phi[k] * qk;
        }
        if kn.braked {
            head[0] = 0.0;
            head[n + 1] = 0.0;
        } else {
            let thdd = (kn.f_tau - 2.0 * thd * qqd - mf) / (kn.j0 + qq - kn.mm);
            head[n + 1] = thdd;
            for (a, mk) in qdd.iter_mut().zip(m) {
                *a -= mk * thdd;
            }
        }
        let ev = 0.5 * ev;
        let e = self.trajectory.angle(t) - x[0];
        dxi[0] = ev;
        dxi[1] = if self.residual { ev } else { 0.0 };
        dxi[2] = e * e;
        dxi[3] = w * w;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    #[test]
    fn loop_rhs_matches_plant_rhs_works() {
        // The fused kernel evaluates the same equations as ReducedModel::accelerations
        // (independent code path): agreement to round-off.
        let m = ReducedModel {
            zeta: DVector::from_vec(vec![0.01, 0.02]),
            g_theta: DVector::from_vec(vec![2.5e-4, 2.5e-4]),
            ..ReducedModel::hand_made()
        };
        let traj = Quintic {
            theta0: 0.0,
            theta_end: 1.0,
            t_end: 0.5,
        };
        let x = [0.3, 0.002, -0.0004, 1.2, 0.05, -0.3, 0.0, 0.0, 0.0, 0.0];
        let u = [12.0, -40.0];
        for braked in [false, true] {
            let mut k = Kernel::default();
            k.load(&m);
            k.hold(0.07, &u, braked);
            let rhs = LoopRhs {
                kernel: &k,
                trajectory: &traj,
                residual: true,
            };
            let mut dx = [0.0; 10];
            rhs.eval(0.2, &x, &mut dx);
            let plant = PlantRhs {
                model: &m,
                tau: 0.07,
                u: &u,
                braked,
            };
            let mut dp = [0.0; 6];
            plant.eval(0.2, &x[..6], &mut dp);
            for i in 0..6 {
                assert!((dx[i] - dp[i]).abs() < 1e-12 * dp[i].abs().max(1.0), "{i}");
            }
            let ev = m.vibration_energy(&x);
            assert!((dx[6] - ev).abs() < 1e-15 && (dx[7] - ev).abs() < 1e-15);
            let e = traj.at(0.2).angle - x[0];
            assert!((dx[8] - e * e).abs() < 1e-15);
            let w = m.tip_deflection(&x);
            assert!((dx[9] - w * w).abs() < 1e-18 && (k.tip(&x) - w).abs() < 1e-18);
        }
    }
}
