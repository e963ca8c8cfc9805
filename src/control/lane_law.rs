//! The `smc` and `composite` laws on [`Lane`]s: one sample of several candidates' laws at
//! once, for lockstep runs (docs/simulation.md#lockstep-runs).
//!
//! The arithmetic is the single law's own ([`slow_law`], [`fast_part`] instantiated on
//! lanes), so each lane's command is bit for bit the one its [`Controller`] would give
//! for that lane's state; [`Controller::lane_terms`] hands over a law's parameters.

use super::composite::{fast_part, FastOutput};
use super::controller::Controller;
use super::lanes::{Lane, LANES};
use super::smc::{slow_law, SlidingMode};
use super::Reference;
use crate::model::SmcSettings;

/// What a [`LaneLaw`] takes of one candidate's controller: its slow law and, for the
/// composite law, the fast part.
#[derive(Debug, Clone, Copy)]
pub struct LaneTerms<'a> {
    /// The slow law.
    pub slow: &'a SlidingMode,
    /// The composite fast part, if any.
    pub fast: Option<FastTerms<'a>>,
}

/// The composite fast part of one candidate.
#[derive(Debug, Clone, Copy)]
pub struct FastTerms<'a> {
    /// Quasi-static deflection per unit slow torque (n).
    pub q_bar: &'a [f64],
    /// Modal gain rows, row-major (`2n` columns; the torque first, then the pairs).
    pub rows: &'a [f64],
    /// Rigid gain rows `[θ̃, θ̃']`, one per input.
    pub rigid: &'a [[f64; 2]],
}

/// The composite fast part of all lanes.
#[derive(Debug, Clone)]
struct LaneFast {
    modes: usize,
    q_bar: Vec<Lane>,
    rows: Vec<Lane>,
    rigid: Vec<[Lane; 2]>,
}

/// One sample's command of all lanes (the fields of [`super::Command`]).
#[derive(Debug, Clone, Default)]
pub struct LaneCommand {
    /// Total torque τ (N m).
    pub tau: Lane,
    /// Slow torque τ_s (N m).
    pub tau_s: Lane,
    /// Fast torque τ_f (N m).
    pub tau_f: Lane,
    /// Pair voltages (V).
    pub u: Vec<Lane>,
    /// Sliding variable s (rad/s).
    pub s: Lane,
    /// Switching gain ψ (rad/s²).
    pub psi: Lane,
}

impl FastOutput<Lane> for LaneCommand {
    #[inline(always)]
    fn set_tau_f(&mut self, v: Lane) {
        self.tau_f = v;
    }
    #[inline(always)]
    fn set_u(&mut self, i: usize, v: Lane) {
        self.u[i] = v;
    }
    #[inline(always)]
    fn pairs(&self) -> usize {
        self.u.len()
    }
}

/// The laws of up to [`LANES`] candidates (all `smc`, or all `composite` of the same mode
/// and pair counts, with the same slow settings and period), with their memory.
#[derive(Debug, Clone)]
pub struct LaneLaw {
    settings: SmcSettings,
    period: f64,
    j0: Lane,
    fast: Option<LaneFast>,
    s_prev: Option<Lane>,
}

impl LaneLaw {
    /// The laws of `terms` (lanes past them copy the first); `None` unless they are all
    /// of one kind and shape (then run the controllers themselves).
    pub fn new(terms: &[LaneTerms<'_>]) -> Option<Self> {
        let first = terms.first()?;
        let (settings, period) = (*first.slow.settings(), first.slow.inertia_and_period().1);
        let shape =
            |t: &LaneTerms<'_>| t.fast.map(|f| (f.q_bar.len(), f.rows.len(), f.rigid.len()));
        let same = terms.iter().all(|t| {
            *t.slow.settings() == settings
                && t.slow.inertia_and_period().1.to_bits() == period.to_bits()
                && shape(t) == shape(first)
        });
        if terms.len() > LANES
            || !same
            || shape(first).is_some_and(|(n, _, _)| !(1..=4).contains(&n))
        {
            return None;
        }
        let term = |l: usize| &terms[if l < terms.len() { l } else { 0 }];
        let lanes = |f: &dyn Fn(&LaneTerms<'_>) -> f64| Lane(std::array::from_fn(|l| f(term(l))));
        let j0 = lanes(&|t| t.slow.inertia_and_period().0);
        let fast = first.fast.map(|f0| {
            let parts: Vec<_> = (0..LANES)
                .map(|l| term(l).fast.expect("composite"))
                .collect();
            let entry = |pick: &dyn Fn(usize) -> f64| Lane(std::array::from_fn(pick));
            LaneFast {
                modes: f0.q_bar.len(),
                q_bar: (0..f0.q_bar.len())
                    .map(|i| entry(&|l| parts[l].q_bar[i]))
                    .collect(),
                rows: (0..f0.rows.len())
                    .map(|i| entry(&|l| parts[l].rows[i]))
                    .collect(),
                rigid: (0..f0.rigid.len())
                    .map(|i| {
                        [
                            entry(&|l| parts[l].rigid[i][0]),
                            entry(&|l| parts[l].rigid[i][1]),
                        ]
                    })
                    .collect(),
            }
        });
        Some(LaneLaw {
            settings,
            period,
            j0,
            fast,
            s_prev: None,
        })
    }

    /// Forgets the memory (start of a run).
    pub fn reset(&mut self) {
        self.s_prev = None;
    }

    /// Lane `l`'s previous s, if a sample with the hub free has been taken.
    pub fn memory(&self, l: usize) -> Option<f64> {
        self.s_prev.map(|s| s.0[l])
    }

    /// Sets lane `l`'s previous s to 0 (a lane that stops: keeps its values finite).
    pub fn forget(&mut self, l: usize) {
        if let Some(s) = &mut self.s_prev {
            s.0[l] = 0.0;
        }
    }

    /// One sample of every lane for the reference `r` and the plant states `x` (plant of
    /// `NP` modes, state `NS = 2 NP + 2` entries, lane-interleaved), into `out` (whose `u`
    /// has one entry per pair): the [`Controller::command`] of each lane's law.
    #[inline]
    pub fn command<const NP: usize, const NS: usize>(
        &mut self,
        r: &Reference,
        x: &[Lane; NS],
        braked: bool,
        out: &mut LaneCommand,
    ) {
        let zero = Lane::splat(0.0);
        if braked {
            (out.tau, out.tau_s, out.tau_f, out.s, out.psi) = (zero, zero, zero, zero, zero);
            match &self.fast {
                Some(f) => self.fast_sized::<NP, NS>(f, x, None, zero, out),
                None => out.u.iter_mut().for_each(|u| *u = zero),
            }
            return;
        }
        let (theta, rate) = (x[0], x[NP + 1]);
        let c = &self.settings;
        let (s, psi, tau_s) = slow_law(c, self.j0, self.period, r, theta, rate, self.s_prev);
        self.s_prev = Some(s);
        (out.tau, out.tau_s, out.s, out.psi) = (tau_s, tau_s, s, psi);
        match &self.fast {
            Some(f) => {
                let relative = (theta - Lane::splat(r.angle), rate - Lane::splat(r.rate));
                self.fast_sized::<NP, NS>(f, x, Some(relative), tau_s, out);
                out.tau = tau_s + out.tau_f;
            }
            None => {
                out.tau_f = zero;
                out.u.iter_mut().for_each(|u| *u = zero);
            }
        }
    }

    /// [`fast_part`] on lanes for the controller's mode count.
    #[inline(always)]
    fn fast_sized<const NP: usize, const NS: usize>(
        &self,
        f: &LaneFast,
        x: &[Lane; NS],
        relative: Option<(Lane, Lane)>,
        tau_s: Lane,
        out: &mut LaneCommand,
    ) {
        macro_rules! sized {
            ($n:literal, $m:literal) => {{
                let q: [Lane; $n] = std::array::from_fn(|k| x[1 + k]);
                let qd: [Lane; $n] = std::array::from_fn(|k| x[NP + 2 + k]);
                fast_part::<Lane, $n, $m>(q, qd, &f.q_bar, &f.rows, &f.rigid, relative, tau_s, out)
            }};
        }
        match f.modes {
            1 => sized!(1, 2),
            2 => sized!(2, 4),
            3 => sized!(3, 6),
            4 => sized!(4, 8),
            n => unreachable!("lane law of {n} controller modes"),
        }
    }
}

/// The [`LaneTerms`] of `controllers` if all have them.
pub fn lane_terms<'a>(
    controllers: impl Iterator<Item = &'a dyn Controller>,
) -> Option<Vec<LaneTerms<'a>>> {
    controllers.map(|c| c.lane_terms()).collect()
}
