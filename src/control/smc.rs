//! Fuzzy sliding-mode slow controller (docs/control.md#sliding-mode-slow-law).
//!
//! ```text
//! e = θ_d − θ,   s = e' + λ e,   s' = (s_k − s_{k−1}) / T_c   (0 at the first sample)
//! ψ = k3 Ψ(clamp(k1 s), clamp(k2 s'))
//! τ_s = J_0 (θ_d'' + λ e' + ψ sat(s/φ) + δ s) − g_θ U_s,   U_s = 0
//! ```
//!
//! `sat(s/φ)` is the boundary-layer switching function; `φ = 0` gives the pure `sgn(s)`
//! (with `sgn(0) = 0`). Since `U_s = 0`, the `− g_θ U_s` term vanishes.

use super::controller::{Command, Controller, Observation};
use super::lanes::LawValue;
use super::Reference;
use crate::model::SmcSettings;

/// The [`Controller`] methods `reset`, `memory_len`, `memory` and `set_memory` of a
/// controller whose only memory is the previous s of its [`SlidingMode`] field `slow`.
macro_rules! slow_law_memory {
    () => {
        fn reset(&mut self) {
            self.slow.reset();
        }
        fn memory_len(&self) -> usize {
            1
        }
        fn memory(&self, out: &mut [f64]) {
            out[0] = self.slow.memory();
        }
        fn set_memory(&mut self, m: &[f64]) {
            self.slow.set_memory(m[0]);
        }
    };
}
pub(super) use slow_law_memory;

/// Output of the slow controller at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlowOutput {
    /// Sliding variable s (rad/s).
    pub s: f64,
    /// Switching gain ψ (rad/s²).
    pub psi: f64,
    /// Slow torque τ_s (N m), unsaturated.
    pub tau_s: f64,
}

/// The fuzzy sliding-mode law with its memory (the previous s).
#[derive(Debug, Clone, PartialEq)]
pub struct SlidingMode {
    settings: SmcSettings,
    j0: f64,
    period: f64,
    s_prev: Option<f64>,
}

impl SlidingMode {
    /// The law with the rigid inertia `j0` (kg m²) and the control period (s).
    pub fn new(settings: SmcSettings, j0: f64, period: f64) -> Self {
        SlidingMode {
            settings,
            j0,
            period,
            s_prev: None,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &SmcSettings {
        &self.settings
    }

    /// Forgets the previous s.
    pub fn reset(&mut self) {
        self.s_prev = None;
    }

    /// Previous s (0 when none), for linearisation.
    pub fn memory(&self) -> f64 {
        self.s_prev.unwrap_or(0.0)
    }

    /// Sets the previous s.
    pub fn set_memory(&mut self, s_prev: f64) {
        self.s_prev = Some(s_prev);
    }

    /// One sample of the law on the observation `obs`, written into `out` as the slow
    /// part of a command (`τ = τ_s`, `s`, `ψ`; the other entries are left as they are).
    #[inline]
    pub fn command(&mut self, obs: &Observation<'_>, out: &mut Command) -> SlowOutput {
        let o = self.update(&obs.reference, obs.theta(), obs.theta_rate());
        out.tau = o.tau_s;
        out.tau_s = o.tau_s;
        out.s = o.s;
        out.psi = o.psi;
        o
    }

    /// One sample: the law for reference `r` and hub angle/rate `theta`, `theta_rate`.
    #[inline]
    pub fn update(&mut self, r: &Reference, theta: f64, theta_rate: f64) -> SlowOutput {
        let (s, psi, tau_s) = slow_law(
            &self.settings,
            self.j0,
            self.period,
            r,
            theta,
            theta_rate,
            self.s_prev,
        );
        self.s_prev = Some(s);
        SlowOutput { s, psi, tau_s }
    }

    /// The rigid inertia J_0 (kg m²) and the control period (s) of the law.
    pub(crate) fn inertia_and_period(&self) -> (f64, f64) {
        (self.j0, self.period)
    }
}

/// The slow law's arithmetic on `T` (`f64`, or lanes: the same operations lane by lane):
/// `(s, ψ, τ_s)` of one sample for the reference `r`, the hub angle and rate, and the
/// previous s (`None` at the first sample: s' = 0).
#[inline(always)]
pub(crate) fn slow_law<T: LawValue>(
    c: &SmcSettings,
    j0: T,
    period: f64,
    r: &Reference,
    theta: T,
    theta_rate: T,
    s_prev: Option<T>,
) -> (T, T, T) {
    let k = T::splat;
    let e = k(r.angle) - theta;
    let ed = k(r.rate) - theta_rate;
    let s = ed + k(c.lambda) * e;
    let sd = match s_prev {
        Some(p) => (s - p) / k(period),
        None => k(0.0),
    };
    let psi = k(c.k3) * T::fuzzy(k(c.k1) * s, k(c.k2) * sd);
    let switching = T::switching(s, c.boundary_layer);
    let tau_s = j0 * (k(r.accel) + k(c.lambda) * ed + psi * switching + k(c.delta) * s);
    (s, psi, tau_s)
}

/// `smc`: the slow controller alone (τ = τ_s, U = 0); no torque once the hub is locked.
#[derive(Debug, Clone, PartialEq)]
pub struct SmcController {
    /// The slow law.
    pub slow: SlidingMode,
}

impl Controller for SmcController {
    fn name(&self) -> &'static str {
        "smc"
    }
    fn command(&mut self, obs: &Observation<'_>, out: &mut Command) {
        out.clear();
        if !obs.braked {
            self.slow.command(obs, out);
        }
    }
    fn lane_terms(&self) -> Option<super::LaneTerms<'_>> {
        Some(super::LaneTerms {
            slow: &self.slow,
            fast: None,
        })
    }
    slow_law_memory!();
}
