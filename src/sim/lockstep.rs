//! Lockstep closed loops: the runs of up to [`LANES`] plants (the candidates of a sweep)
//! advanced together, control period by control period (docs/simulation.md#lockstep-runs).
//!
//! Every candidate's run is the one of [`crate::sim::Simulator`] with full-state feedback,
//! the saturation stage (ideal drives) and ETDRK4 ([`crate::sim::Etdrk4`]): the same
//! sample loop (its books, extremes and blow-up tests are the driver's own functions),
//! the same controller calls, and the same ETDRK4 step. Only the memory layout of the
//! integration differs: each entry of the state, of the plant constants and of the
//! ETDRK4 coefficient matrices holds its value for all lanes side by side (`[f64; LANES]`),
//! and the step is written as one loop over the lanes whose body is the single-plant step.
//! That body performs, lane by lane, the same floating-point operations in the same order
//! as the single run, so every lane's result is bit for bit the single run's (tested); the
//! compiler turns the lane loop into vector instructions, so that one instruction advances
//! several candidates. Lanes that fail (a design the plant rejects, a blow-up) stop being
//! booked and report their error; the other lanes go on.
//!
//! The controller and actuator stages stay per candidate (`dyn` [`Controller`]), on a
//! contiguous copy of each lane's state.

// Numeric kernel: lane-interleaved arrays indexed in parallel.
#![allow(clippy::needless_range_loop)]

use super::actuator_stage::{observe, Saturation};
use super::exponential::{Etdrk4, H_TOL};
use super::metrics::Metrics;
use super::simulation::{
    check_state, finish, prepare_exponential, quasi_static_terms, Books, Integration, RunSettings,
    Tracker, TIME_TOL,
};
use super::system::{Kernel, INTEGRALS};
use super::validity::{RunExtremes, StrainProbes};
use crate::control::{lane_terms, Command, Controller, Lane, LaneCommand, LaneLaw, Quintic};
use crate::dynamics::ReducedModel;
use crate::error::Result;

/// Candidates advanced together by [`Lockstep::run`].
pub use crate::control::LANES;

/// One candidate of a lockstep run.
pub struct LockstepRun<'a> {
    /// The plant.
    pub plant: &'a ReducedModel,
    /// Its controller (reset before the run and left in its final state, as the single
    /// run leaves it for its loop radius: reset it after that).
    pub controller: &'a mut dyn Controller,
    /// Strain probes of the plant, if strain is tracked.
    pub probes: Option<&'a StrainProbes>,
}

/// One ETDRK4 coefficient set `(h, braked)` of all lanes, in the layouts of the
/// single-plant sets (column-major, flexible columns for `e`, `e2`, rates columns for
/// `p`, `f1`, `f2`, `f3`), entry by entry.
#[derive(Debug, Clone, Default)]
struct LaneSet {
    h: f64,
    braked: bool,
    e_rate: f64,
    e2_rate: f64,
    e: Entries<EXP_CAP>,
    e2: Entries<EXP_CAP>,
    p: Entries<RATES_CAP>,
    f1: Entries<RATES_CAP>,
    f2: Entries<RATES_CAP>,
    f3: Entries<RATES_CAP>,
}

/// Entries of `e^{hA}` on the flexible columns of the largest plant (four modes: 10 × 8).
const EXP_CAP: usize = 80;
/// Entries of a rates-column matrix of the largest plant (10 × 5).
const RATES_CAP: usize = 50;
/// Entries of the rates rows of `A` on the flexible columns of the largest plant (5 × 8).
const LINEAR_CAP: usize = 40;

/// The lane-interleaved entries of a matrix in a fixed-size array (of the largest plant's
/// size: with the plant's sizes constant, every index is then known in bounds).
#[derive(Debug, Clone)]
struct Entries<const C: usize>([Lane; C]);

impl<const C: usize> Default for Entries<C> {
    fn default() -> Self {
        Entries([Lane::default(); C])
    }
}

impl<const C: usize> Entries<C> {
    /// Interleaves the single-plant slices `src(l)` (the same length, at most `C`).
    fn interleave<'a>(&mut self, src: impl Fn(usize) -> &'a [f64]) {
        let len = src(0).len();
        assert!(len <= C, "matrix of {len} entries beyond {C}");
        for i in 0..len {
            self.0[i] = Lane(std::array::from_fn(|l| src(l)[i]));
        }
    }
}

/// The plant constants and held inputs of all lanes (see [`Kernel`]).
#[derive(Debug, Clone, Default)]
struct LaneKernel {
    j0: Lane,
    mm: Lane,
    m: Vec<Lane>,
    w2: Vec<Lane>,
    c: Vec<Lane>,
    phi: Vec<Lane>,
    /// `g_θ` (p).
    gt: Vec<Lane>,
    /// `g_q` row-major (n × p).
    gq: Vec<Lane>,
    /// Held torque and voltages of the period (scratch of [`Lockstep::segment`]).
    tau: Lane,
    u: Vec<Lane>,
    f_tau: Lane,
    f_u: Vec<Lane>,
}

/// Reusable buffers of lockstep runs (no allocation in the sample loop once sized).
#[derive(Debug, Clone, Default)]
pub struct Lockstep {
    etd: Vec<Etdrk4>,
    kernels: Vec<Kernel>,
    lanes: LaneKernel,
    sets: Vec<LaneSet>,
    av_free: Entries<LINEAR_CAP>,
    av_braked: Entries<LINEAR_CAP>,
    envelopes: Vec<Vec<(f64, f64)>>,
    cmds: Vec<Command>,
    qs: Vec<Vec<(f64, f64)>>,
    /// The lanes' command of a [`LaneLaw`].
    lane_cmd: LaneCommand,
    /// The step in 256-bit vector instructions (AVX2, detected at run time).
    avx2: bool,
    /// Never use AVX2 (tests of the baseline path).
    baseline_only: bool,
}

/// Lanes of `v` interleaved from the single-plant slices `src(l)` (the same length).
fn interleave<'a>(v: &mut Vec<Lane>, src: impl Fn(usize) -> &'a [f64]) {
    let len = src(0).len();
    v.clear();
    v.extend((0..len).map(|i| Lane(std::array::from_fn(|l| src(l)[i]))));
}

impl Lockstep {
    /// Empty buffers.
    pub fn new() -> Self {
        Lockstep::default()
    }

    /// Whether runs under `s` of `plants` go in lockstep: ETDRK4, one to [`LANES`]
    /// plants of one to four modes, all with the same mode and pair counts. (The caller
    /// also guarantees full-state feedback and the saturation stage.)
    pub fn supports(s: &RunSettings, plants: &[&ReducedModel]) -> bool {
        let Some(first) = plants.first() else {
            return false;
        };
        matches!(s.integration, Integration::Etdrk4 { per_period } if per_period >= 1)
            && plants.len() <= LANES
            && (1..=4).contains(&first.modes())
            && plants
                .iter()
                .all(|p| p.modes() == first.modes() && p.pairs() == first.pairs())
    }

    /// Runs the closed loops of `runs` under `s` ([`Lockstep::supports`] must hold) and
    /// returns each candidate's metrics (loop radii left at 0 and `None`) and extremes, or
    /// its error: the results of [`crate::sim::Simulator::run`] on each, bit for bit.
    #[track_caller]
    pub fn run(
        &mut self,
        runs: &mut [LockstepRun<'_>],
        s: &RunSettings,
    ) -> Vec<Result<(Metrics, RunExtremes)>> {
        let plants: Vec<&ReducedModel> = runs.iter().map(|r| r.plant).collect();
        assert!(Self::supports(s, &plants), "lockstep run not supported");
        #[cfg(target_arch = "x86_64")]
        {
            self.avx2 = !self.baseline_only && is_x86_feature_detected!("avx2");
        }
        match plants[0].modes() {
            1 => self.run_sized::<1, 4, 2>(runs, s),
            2 => self.run_sized::<2, 6, 3>(runs, s),
            3 => self.run_sized::<3, 8, 4>(runs, s),
            4 => self.run_sized::<4, 10, 5>(runs, s),
            n => unreachable!("lockstep run of {n} modes"),
        }
    }

    /// Sizes the per-lane buffers for `p` pairs.
    fn size(&mut self, p: usize) {
        self.etd.resize_with(LANES, Etdrk4::default);
        self.kernels.resize_with(LANES, Kernel::default);
        self.envelopes.resize_with(LANES, Vec::new);
        self.qs.resize_with(LANES, Vec::new);
        self.cmds.resize_with(LANES, Command::default);
        for l in 0..LANES {
            if self.cmds[l].u.len() != p {
                self.cmds[l] = Command::zeros(p);
            }
            self.envelopes[l].clear();
        }
    }

    /// Loads lane `l` from `plant` (the kernel, the ETDRK4 coefficients of the run's
    /// step lengths, the quasi-static floor).
    fn load(&mut self, l: usize, plant: &ReducedModel, s: &RunSettings) {
        self.kernels[l].load(plant);
        self.etd[l].load(plant, INTEGRALS);
        prepare_exponential(&mut self.etd[l], s, s.max_step());
        self.qs[l].clear();
        self.qs[l].extend(quasi_static_terms(plant));
    }

    /// Interleaves the lanes' constants and coefficient sets; lane `l` takes those of
    /// `src[l]` (a live lane: padding and failed lanes copy one).
    fn interleave(&mut self, src: &[usize; LANES]) {
        let k = &self.kernels;
        let lk = &mut self.lanes;
        lk.j0 = Lane(std::array::from_fn(|l| k[src[l]].j0));
        lk.mm = Lane(std::array::from_fn(|l| k[src[l]].mm));
        interleave(&mut lk.m, |l| &k[src[l]].m);
        interleave(&mut lk.w2, |l| &k[src[l]].w2);
        interleave(&mut lk.c, |l| &k[src[l]].c);
        interleave(&mut lk.phi, |l| &k[src[l]].phi);
        interleave(&mut lk.f_u, |l| &k[src[l]].f_u);
        interleave(&mut lk.gt, |l| &k[src[l]].gt);
        interleave(&mut lk.gq, |l| &k[src[l]].gq);
        lk.f_tau = Lane::default();
        lk.u.clear();
        lk.u.resize(lk.gt.len(), Lane::default());
        let etd = &self.etd;
        self.av_free.interleave(|l| etd[src[l]].rates_linear(false));
        self.av_braked
            .interleave(|l| etd[src[l]].rates_linear(true));
        let keys: Vec<(f64, bool)> = etd[src[0]].cached().collect();
        self.sets.resize_with(keys.len(), LaneSet::default);
        for (set, &(h, braked)) in self.sets.iter_mut().zip(&keys) {
            let view = |l: usize| {
                etd[src[l]]
                    .coefficients(h, braked)
                    .expect("every lane caches the run's step lengths")
            };
            let v0 = view(0);
            (set.h, set.braked, set.e_rate, set.e2_rate) = (h, braked, v0.e_rate, v0.e2_rate);
            set.e.interleave(|l| view(l).e);
            set.e2.interleave(|l| view(l).e2);
            set.p.interleave(|l| view(l).p);
            set.f1.interleave(|l| view(l).f1);
            set.f2.interleave(|l| view(l).f2);
            set.f3.interleave(|l| view(l).f3);
        }
    }

    /// The coefficient set of `(h, braked)` (as [`Etdrk4`] looks its sets up).
    fn set(&self, h: f64, braked: bool) -> usize {
        self.sets
            .iter()
            .position(|c| c.braked == braked && (c.h - h).abs() <= H_TOL * h.abs())
            .expect("coefficients of every step length of the run are prepared")
    }

    /// [`Lockstep::run`] for `N` modes (plant state `NS = 2N + 2`, half `NH = N + 1`).
    fn run_sized<const N: usize, const NS: usize, const NH: usize>(
        &mut self,
        runs: &mut [LockstepRun<'_>],
        s: &RunSettings,
    ) -> Vec<Result<(Metrics, RunExtremes)>> {
        let p = runs[0].plant.pairs();
        let mut out: Vec<Option<Result<(Metrics, RunExtremes)>>> =
            (0..runs.len()).map(|_| None).collect();
        self.size(p);
        // Set-up, as the single run: the plant's data, then the run settings.
        for (l, r) in runs.iter_mut().enumerate() {
            if let Err(e) = r.plant.validate().and_then(|()| s.substeps().map(|_| ())) {
                out[l] = Some(Err(e));
                continue;
            }
            if let Some(pr) = r.probes {
                assert_eq!(pr.modes(), N, "strain probes of another plant");
            }
            self.load(l, r.plant, s);
            r.controller.reset();
        }
        let alive = |out: &[Option<_>], l: usize| l < out.len() && out[l].is_none();
        let Some(first) = (0..runs.len()).find(|&l| alive(&out, l)) else {
            return out.into_iter().map(|r| r.expect("failed")).collect();
        };
        let mut src = [first; LANES];
        for (l, sl) in src.iter_mut().enumerate() {
            if alive(&out, l) {
                *sl = l;
            }
        }
        self.interleave(&src);
        // The laws on lanes where every controller hands its terms over.
        // (A new law starts with no memory, as the reset controllers.)
        let mut law =
            lane_terms(runs.iter().map(|r| &*r.controller)).and_then(|t| LaneLaw::new(&t));
        self.lane_cmd.u.clear();
        self.lane_cmd.u.resize(p, Lane::default());
        let mut live = [false; LANES];
        for (l, v) in live.iter_mut().enumerate() {
            *v = alive(&out, l);
        }
        // Initial states (dead lanes stay at rest) and trackers.
        let mut x = [Lane::default(); NS];
        let mut xi = [Lane::default(); INTEGRALS];
        let mut tr = LaneTracker::default();
        let mut books = LaneBooks::new(s, &self.qs, &src);
        let mut tip_radius = Lane::splat(f64::INFINITY);
        for l in (0..LANES).filter(|&l| live[l]) {
            let mut xl = [0.0; NS];
            xl[0] = s.trajectory.theta0;
            for (k, &v) in s.initial_q.iter().take(N).enumerate() {
                xl[1 + k] = v;
            }
            xl[N + 1] = s.initial_rate;
            scatter(&mut x, &xl, l);
            tr.set(l, &Tracker::start(s, runs[l].plant, &xl, runs[l].probes));
            tip_radius.0[l] = runs[l].plant.tip_radius;
        }
        let te = s.trajectory.t_end;
        let period = s.period();
        let samples = s.samples();
        let stage = Saturation {
            max_torque: s.max_torque,
            max_voltage: s.max_voltage,
        };
        let mut braked = false;
        for k in 0..samples {
            let t0 = k as f64 * period;
            let t1 = ((k + 1) as f64 * period).min(s.duration);
            if s.brake && !braked && t0 >= te - TIME_TOL * te {
                lock(runs, &live, &mut x);
                braked = true;
            }
            let reference = s.trajectory.at(t0);
            let lc = &mut self.lane_cmd;
            match &mut law {
                Some(law) => law.command::<N, NS>(&reference, &x, braked, lc),
                None => {
                    for l in (0..LANES).filter(|&l| live[l]) {
                        let xl = lane_state(&x, l);
                        let obs = observe(t0, reference, &xl, braked);
                        let c = &mut self.cmds[l];
                        runs[l].controller.command(&obs, c);
                        (lc.tau.0[l], lc.tau_s.0[l], lc.tau_f.0[l]) = (c.tau, c.tau_s, c.tau_f);
                        (lc.s.0[l], lc.psi.0[l]) = (c.s, c.psi);
                        for (ui, &ci) in lc.u.iter_mut().zip(&c.u) {
                            ui.0[l] = ci;
                        }
                    }
                }
            }
            // The applied input of the period: the lanes' held input.
            let lk = &mut self.lanes;
            let sat = saturate(&stage, lc, braked, &mut lk.tau, &mut lk.u);
            books.sample(k, s, braked, sat, lc, lk.tau, &lk.u, t1 - t0);
            let split = t0 < te - TIME_TOL * te && t1 > te + TIME_TOL * te;
            let (ta, tb) = (t0, if split { te } else { t1 });
            self.segment::<N, NS, NH>(runs, s, &live, braked, (ta, tb), &mut x, &mut xi, &mut tr);
            if split {
                if s.brake {
                    lock(runs, &live, &mut x);
                    braked = true;
                    self.lanes.tau = Lane::default();
                }
                self.segment::<N, NS, NH>(
                    runs,
                    s,
                    &live,
                    braked,
                    (te, t1),
                    &mut x,
                    &mut xi,
                    &mut tr,
                );
            }
            // The blow-up tests: their passing case on the lanes (the tip deflection of
            // the last sub-step, the state it left), the tests themselves where it fails.
            let mut fine = [true; LANES];
            for (i, xe) in x.iter().enumerate() {
                for l in 0..LANES {
                    let v = xe.0[l];
                    fine[l] &= v.is_finite() & (i != N + 1 || v.abs() <= 1e4);
                }
            }
            for l in 0..LANES {
                if !live[l] || (fine[l] & (tr.w.0[l] <= tip_radius.0[l])) {
                    continue;
                }
                let xl = lane_state(&x, l);
                if let Err(e) = check_state(runs[l].plant, &self.kernels[l], &xl, t1) {
                    out[l] = Some(Err(e));
                    live[l] = false;
                    // At rest with no input from here on (its values are no longer read).
                    scatter(&mut x, &[0.0; NS], l);
                    if let Some(law) = &mut law {
                        law.forget(l);
                    }
                }
            }
        }
        for l in (0..LANES).filter(|&l| live[l]) {
            let xil: [f64; INTEGRALS] = std::array::from_fn(|i| xi[i].0[l]);
            let tracked = runs[l].probes.is_some();
            let r = finish(
                s,
                &books.get(l),
                &tr.get(l),
                &self.envelopes[l],
                &xil,
                x[0].0[l],
                tracked,
            );
            // The controller's memory as the single run leaves it.
            if let Some(m) = law.as_ref().and_then(|law| law.memory(l)) {
                runs[l].controller.set_memory(&[m]);
            }
            out[l] = Some(Ok(r));
        }
        out.into_iter()
            .map(|r| r.expect("every lane finished or failed"))
            .collect()
    }

    /// Folds the held inputs of the live lanes (failed lanes: none), as [`Kernel::hold`]:
    /// `f_τ = τ + g_θ U`, `f_u = g_q U`, each dot product from −0.0 in pair order.
    fn hold<const N: usize>(&mut self, live: &[bool; LANES]) {
        let lk = &mut self.lanes;
        let p = lk.gt.len();
        for l in (0..LANES).filter(|&l| !live[l]) {
            lk.tau.0[l] = 0.0;
            for u in &mut lk.u {
                u.0[l] = 0.0;
            }
        }
        let u = &lk.u[..p];
        let dot = |g: &[Lane]| {
            let mut v = Lane::splat(-0.0);
            for (&gj, &uj) in g[..p].iter().zip(u) {
                v += gj * uj;
            }
            v
        };
        lk.f_tau = lk.tau + dot(&lk.gt);
        for k in 0..N {
            lk.f_u[k] = dot(&lk.gq[k * p..]);
        }
    }

    /// Integrates `[ta, tb]` in equal sub-steps (as the single run's segment) and raises
    /// the extremes of the live lanes after each.
    #[allow(clippy::too_many_arguments)]
    fn segment<const N: usize, const NS: usize, const NH: usize>(
        &mut self,
        runs: &[LockstepRun<'_>],
        s: &RunSettings,
        live: &[bool; LANES],
        braked: bool,
        (ta, tb): (f64, f64),
        x: &mut [Lane; NS],
        xi: &mut [Lane; INTEGRALS],
        tr: &mut LaneTracker,
    ) {
        let Some((steps, h)) = s.segment_steps(ta, tb, s.max_step()) else {
            return;
        };
        let te = s.trajectory.t_end;
        let residual = ta >= te - TIME_TOL * te;
        self.hold::<N>(live);
        let set = &self.sets[self.set(h, braked)];
        let av = if braked {
            &self.av_braked.0
        } else {
            &self.av_free.0
        };
        for k in 0..steps {
            let t = ta + k as f64 * h;
            let stage = Stage {
                kernel: &self.lanes,
                trajectory: &s.trajectory,
                braked,
                residual,
            };
            #[cfg(target_arch = "x86_64")]
            if self.avx2 {
                // SAFETY: the CPU has AVX2 (`is_x86_feature_detected!` in `run`).
                unsafe { step_avx2::<N, NS, NH>(&stage, set, av, t, h, x, xi) };
            } else {
                step::<N, NS, NH>(&stage, set, av, t, h, x, xi);
            }
            #[cfg(not(target_arch = "x86_64"))]
            step::<N, NS, NH>(&stage, set, av, t, h, x, xi);
            let t1 = if k + 1 == steps { tb } else { t + h };
            let angle = s.trajectory.angle(t1);
            let (phi, env) = (&self.lanes.phi[..N], &mut self.envelopes[..]);
            raise::<N, NS>(phi, env, runs, live, x, (angle, t1), residual, tr);
        }
    }
}

/// [`Tracker::raise`] of every live lane after a sub-step ending at `t1` in the state
/// `x` (`angle` = θ_d(t1)): the error and tip maxima on the lanes (the tip deflection
/// `φ(L) q` from the lanes' `phi`, summed from −0.0 in mode order as [`Kernel::tip`]),
/// the strain probes and the settling `envelopes` per lane.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn raise<const N: usize, const NS: usize>(
    phi: &[Lane],
    envelopes: &mut [Vec<(f64, f64)>],
    runs: &[LockstepRun<'_>],
    live: &[bool; LANES],
    x: &[Lane; NS],
    (angle, t1): (f64, f64),
    residual: bool,
    tr: &mut LaneTracker,
) {
    let e = (Lane::splat(angle) - x[0]).map(f64::abs);
    let mut w = Lane::splat(-0.0);
    for k in 0..N {
        w += phi[k] * x[1 + k];
    }
    let w = w.map(f64::abs);
    tr.w = w;
    tr.max_error = tr.max_error.zip(e, f64::max);
    tr.peak_tip = tr.peak_tip.zip(w, f64::max);
    if residual {
        tr.residual_tip = tr.residual_tip.zip(w, f64::max);
    }
    for l in (0..LANES).filter(|&l| live[l]) {
        if let Some(p) = runs[l].probes {
            let q: [f64; N] = std::array::from_fn(|k| x[1 + k].0[l]);
            p.raise(&q, &mut tr.beam[l], &mut tr.patch[l]);
        }
        if residual {
            envelopes[l].push((t1, w.0[l]));
        }
    }
}

/// The running extremes of all lanes: [`Tracker`]'s error and tip maxima on lanes, its
/// strain peaks per lane, and the tip deflection |w_L| after the last sub-step (for the
/// blow-up tests).
#[derive(Debug, Clone, Copy, Default)]
struct LaneTracker {
    max_error: Lane,
    peak_tip: Lane,
    residual_tip: Lane,
    beam: [f64; LANES],
    patch: [f64; LANES],
    w: Lane,
}

impl LaneTracker {
    /// Lane `l` from the single-run tracker `t`.
    fn set(&mut self, l: usize, t: &Tracker) {
        self.max_error.0[l] = t.max_error;
        self.peak_tip.0[l] = t.peak_tip;
        self.residual_tip.0[l] = t.residual_tip;
        self.beam[l] = t.peak_beam_strain;
        self.patch[l] = t.peak_patch_strain;
    }

    /// Lane `l` as a single-run tracker.
    fn get(&self, l: usize) -> Tracker {
        Tracker {
            max_error: self.max_error.0[l],
            peak_tip: self.peak_tip.0[l],
            residual_tip: self.residual_tip.0[l],
            peak_beam_strain: self.beam[l],
            peak_patch_strain: self.patch[l],
        }
    }
}

/// Lane `l` of `x` as a single state.
#[inline(always)]
fn lane_state<const NS: usize>(x: &[Lane; NS], l: usize) -> [f64; NS] {
    std::array::from_fn(|i| x[i].0[l])
}

/// Locks the hub of every live lane ([`ReducedModel::lock_hub`]).
fn lock<const NS: usize>(runs: &[LockstepRun<'_>], live: &[bool; LANES], x: &mut [Lane; NS]) {
    for l in (0..LANES).filter(|&l| live[l]) {
        let mut xl = lane_state(x, l);
        runs[l].plant.lock_hub(&mut xl);
        scatter(x, &xl, l);
    }
}

/// Writes the single-lane state `xl` into lane `l` of `x`.
fn scatter<const NS: usize>(x: &mut [Lane; NS], xl: &[f64; NS], l: usize) {
    for (xe, &v) in x.iter_mut().zip(xl) {
        xe.0[l] = v;
    }
}

/// What the right-hand side of a step reads besides the state.
struct Stage<'a> {
    kernel: &'a LaneKernel,
    trajectory: &'a Quintic,
    braked: bool,
    residual: bool,
}

/// The rates half of `N = f − A x` (θ'', q'' less the linear part) and the run
/// integrands of every lane at the state `x`, `angle` = θ_d at the stage time: the
/// single run's [`crate::sim::Etdrk4`] stage on [`super::system::LoopRhs`], operation by
/// operation.
#[inline(always)]
fn stage_rates<const N: usize, const NS: usize, const NH: usize>(
    st: &Stage<'_>,
    av: &[Lane; LINEAR_CAP],
    angle: f64,
    x: &[Lane; NS],
) -> ([Lane; NH], [Lane; INTEGRALS]) {
    let kn = st.kernel;
    let zero = Lane::splat(0.0);
    let thd = x[N + 1];
    let (mut qq, mut qqd, mut mf, mut ev, mut w) = (zero, zero, zero, zero, zero);
    let th2 = if st.braked { zero } else { thd * thd };
    let mut r = [zero; NH];
    for k in 0..N {
        let (qk, qdk, w2) = (x[1 + k], x[N + 2 + k], kn.w2[k]);
        let fk = kn.f_u[k] + th2 * qk - kn.c[k] * qdk - w2 * qk;
        r[1 + k] = fk;
        mf += kn.m[k] * fk;
        qq += qk * qk;
        qqd += qk * qdk;
        ev += qdk * qdk + w2 * qk * qk;
        w += kn.phi[k] * qk;
    }
    if !st.braked {
        let thdd = (kn.f_tau - Lane::splat(2.0) * thd * qqd - mf) / (kn.j0 + qq - kn.mm);
        r[0] = thdd;
        for k in 0..N {
            r[1 + k] -= kn.m[k] * thdd;
        }
    }
    let ev = Lane::splat(0.5) * ev;
    let e = Lane::splat(angle) - x[0];
    let integrands = [ev, if st.residual { ev } else { zero }, e * e, w * w];
    // Less the linear part on the flexible columns (q, then q').
    for j in 0..2 * N {
        let xj = if j < N { x[1 + j] } else { x[2 + j] };
        for i in 0..NH {
            r[i] -= av[j * NH + i] * xj;
        }
    }
    (r, integrands)
}

/// `e^{Z} x` of every lane from the stored flexible columns `m` and the closed-form θ,
/// θ' columns (`rate`), as [`crate::sim::Etdrk4`]'s.
#[inline(always)]
fn exp_times<const N: usize, const NS: usize>(
    m: &[Lane; EXP_CAP],
    rate: f64,
    x: &[Lane; NS],
) -> [Lane; NS] {
    let mut acc = [Lane::splat(0.0); NS];
    for j in 0..2 * N {
        let xj = if j < N { x[1 + j] } else { x[2 + j] };
        for i in 0..NS {
            acc[i] += m[j * NS + i] * xj;
        }
    }
    acc[0] += x[0] + Lane::splat(rate) * x[N + 1];
    acc[N + 1] += x[N + 1];
    acc
}

/// `y += M v` for a rates-column matrix `m` (column-major `NS × NH`).
#[inline(always)]
fn add_rates<const NS: usize, const NH: usize>(
    m: &[Lane; RATES_CAP],
    v: &[Lane; NH],
    y: &mut [Lane; NS],
) {
    for j in 0..NH {
        for i in 0..NS {
            y[i] += m[j * NS + i] * v[j];
        }
    }
}

/// One ETDRK4 step of length `h` from `t` of every lane (`x`, `xi` overwritten): the
/// single-plant step of [`crate::sim::Etdrk4`], lane by lane.
#[inline(always)]
fn step<const N: usize, const NS: usize, const NH: usize>(
    st: &Stage<'_>,
    set: &LaneSet,
    av: &[Lane; LINEAR_CAP],
    t: f64,
    h: f64,
    x: &mut [Lane; NS],
    xi: &mut [Lane; INTEGRALS],
) {
    let hh = 0.5 * h;
    let (a0, a1, a2) = (
        st.trajectory.angle(t),
        st.trajectory.angle(t + hh),
        st.trajectory.angle(t + h),
    );
    let (e, e2, p) = (&set.e.0, &set.e2.0, &set.p.0);
    let (f1, f2, f3) = (&set.f1.0, &set.f2.0, &set.f3.0);
    let u = *x;
    // Stage u.
    let (nu, iu) = stage_rates::<N, NS, NH>(st, av, a0, &u);
    // Stage a = e^{Z/2} u + P N(u); b starts from e^{Z/2} u too.
    let mut sb = exp_times::<N, NS>(e2, set.e2_rate, &u);
    let mut sa = sb;
    add_rates::<NS, NH>(p, &nu, &mut sa);
    let (na, ia) = stage_rates::<N, NS, NH>(st, av, a1, &sa);
    // Stage b = e^{Z/2} u + P N(a).
    add_rates::<NS, NH>(p, &na, &mut sb);
    let (nb, ib) = stage_rates::<N, NS, NH>(st, av, a1, &sb);
    // Stage c = e^{Z/2} a + P (2 N(b) − N(u)).
    let two = Lane::splat(2.0);
    let d: [Lane; NH] = std::array::from_fn(|i| two * nb[i] - nu[i]);
    let mut sc = exp_times::<N, NS>(e2, set.e2_rate, &sa);
    add_rates::<NS, NH>(p, &d, &mut sc);
    let (nc, ic) = stage_rates::<N, NS, NH>(st, av, a2, &sc);
    // u⁺ = e^Z u + F1 N(u) + F2 (N(a) + N(b)) + F3 N(c).
    let s2: [Lane; NH] = std::array::from_fn(|i| na[i] + nb[i]);
    let mut y = exp_times::<N, NS>(e, set.e_rate, &u);
    add_rates::<NS, NH>(f1, &nu, &mut y);
    add_rates::<NS, NH>(f2, &s2, &mut y);
    add_rates::<NS, NH>(f3, &nc, &mut y);
    *x = y;
    let h6 = Lane::splat(h / 6.0);
    for i in 0..INTEGRALS {
        xi[i] += h6 * (iu[i] + two * (ia[i] + ib[i]) + ic[i]);
    }
}

/// [`step`] compiled with AVX2, four lanes a vector instruction instead of two: the same
/// operations lane by lane (no fused multiply–add: Rust does not contract `a * b + c`),
/// so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_avx2<const N: usize, const NS: usize, const NH: usize>(
    st: &Stage<'_>,
    set: &LaneSet,
    av: &[Lane; LINEAR_CAP],
    t: f64,
    h: f64,
    x: &mut [Lane; NS],
    xi: &mut [Lane; INTEGRALS],
) {
    step::<N, NS, NH>(st, set, av, t, h, x, xi);
}

/// [`Saturation`] of the lanes' command `cmd` into the applied torque `tau` and voltages
/// `u` (as [`Actuator::sample`] lane by lane); whether each lane saturated.
#[inline(always)]
fn saturate(
    stage: &Saturation,
    cmd: &LaneCommand,
    braked: bool,
    tau: &mut Lane,
    u: &mut [Lane],
) -> [bool; LANES] {
    let (mt, mv) = (stage.max_torque, stage.max_voltage);
    let mut sat = [false; LANES];
    for l in 0..LANES {
        tau.0[l] = if braked {
            0.0
        } else {
            let c = cmd.tau.0[l];
            sat[l] |= c.abs() > mt;
            c.clamp(-mt, mt)
        };
    }
    for (ui, ci) in u.iter_mut().zip(&cmd.u) {
        for l in 0..LANES {
            let c = ci.0[l];
            sat[l] |= c.abs() > mv;
            ui.0[l] = c.clamp(-mv, mv);
        }
    }
    sat
}

/// [`Books`] of all lanes, sample by sample the same operations as [`Books::sample`] lane
/// by lane (the counts as `f64`, exact far beyond any sample count).
#[derive(Debug, Clone)]
struct LaneBooks {
    template: Books,
    n_sat: Lane,
    n_sat_tau: Lane,
    n_sat_u: Lane,
    n_chatter: Lane,
    j_qs: Lane,
    u2: Lane,
    peak_tau: Lane,
    peak_u: Lane,
    prev_tau: Lane,
    prev_tau_s: Lane,
    /// Per mode the lanes' `c_k²` and `ω_k²` of the quasi-static floor.
    c2: Vec<Lane>,
    w2: Vec<Lane>,
}

/// 1 where `b` holds, else 0, lane by lane.
#[inline(always)]
fn count(b: [bool; LANES]) -> Lane {
    Lane(std::array::from_fn(|l| f64::from(u8::from(b[l]))))
}

impl LaneBooks {
    /// Empty books of a run under `s`; lane `l` takes the `(c_k², ω_k²)` of
    /// `qs[src[l]]` (a loaded lane).
    fn new(s: &RunSettings, qs: &[Vec<(f64, f64)>], src: &[usize; LANES]) -> Self {
        let n = qs[src[0]].len();
        let entry =
            |k: usize, f: fn(&(f64, f64)) -> f64| Lane(std::array::from_fn(|l| f(&qs[src[l]][k])));
        let zero = Lane::default();
        LaneBooks {
            template: Books::new(s),
            n_sat: zero,
            n_sat_tau: zero,
            n_sat_u: zero,
            n_chatter: zero,
            j_qs: zero,
            u2: zero,
            peak_tau: zero,
            peak_u: zero,
            prev_tau: zero,
            prev_tau_s: zero,
            c2: (0..n).map(|k| entry(k, |q| q.0)).collect(),
            w2: (0..n).map(|k| entry(k, |q| q.1)).collect(),
        }
    }

    /// [`Books::sample`] of every lane: the command `cmd`, its applied torque `tau` and
    /// voltages `u`, `sat` per lane.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn sample(
        &mut self,
        k: usize,
        s: &RunSettings,
        braked: bool,
        sat: [bool; LANES],
        cmd: &LaneCommand,
        tau: Lane,
        u: &[Lane],
        dt: f64,
    ) {
        let quiet = self.template.quiet;
        self.n_sat += count(sat);
        let over = |c: Lane, limit: f64| -> [bool; LANES] {
            std::array::from_fn(|l| c.0[l].abs() > limit)
        };
        let sat_tau = over(cmd.tau, s.max_torque);
        self.n_sat_tau += count(std::array::from_fn(|l| !braked && sat_tau[l]));
        if k > 0 {
            let p = self.prev_tau;
            self.n_chatter += count(std::array::from_fn(|l| {
                p.0[l] * tau.0[l] < 0.0 && (p.0[l].abs() > quiet || tau.0[l].abs() > quiet)
            }));
        }
        self.prev_tau = tau;
        self.peak_tau = self.peak_tau.zip(tau, |a, t| a.max(t.abs()));
        let mut uu = Lane::splat(0.0);
        let mut sat_u = [false; LANES];
        for (&ui, &ci) in u.iter().zip(&cmd.u) {
            uu += ui * ui;
            self.peak_u = self.peak_u.zip(ui, |a, v| a.max(v.abs()));
            let o = over(ci, s.max_voltage);
            for l in 0..LANES {
                sat_u[l] |= o[l];
            }
        }
        self.n_sat_u += count(sat_u);
        self.u2 += uu * Lane::splat(dt);
        let ts = cmd.tau_s;
        let tsd = if k > 0 {
            (ts - self.prev_tau_s) / Lane::splat(self.template.period)
        } else {
            Lane::splat(0.0)
        };
        self.prev_tau_s = ts;
        let mut eq = Lane::splat(0.0);
        for (&c2, &w2) in self.c2.iter().zip(&self.w2) {
            eq += c2 * (tsd * tsd + w2 * ts * ts);
        }
        self.j_qs += Lane::splat(0.5) * eq * Lane::splat(dt);
    }

    /// Lane `l`'s books.
    fn get(&self, l: usize) -> Books {
        Books {
            n_sat: self.n_sat.0[l] as usize,
            n_sat_tau: self.n_sat_tau.0[l] as usize,
            n_sat_u: self.n_sat_u.0[l] as usize,
            n_chatter: self.n_chatter.0[l] as usize,
            j_qs: self.j_qs.0[l],
            u2: self.u2.0[l],
            peak_tau: self.peak_tau.0[l],
            peak_u: self.peak_u.0[l],
            prev_tau: self.prev_tau.0[l],
            prev_tau_s: self.prev_tau_s.0[l],
            ..self.template
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::ModalSolver;
    use crate::model::{ControllerKind, Layout, Study};
    use crate::sim::{build_controller, plant_model};

    /// The lockstep run of `kind` on the reference arm at four layouts, with AVX2 (where
    /// the CPU has it) or the baseline instructions only.
    fn run(kind: ControllerKind, brake: bool, baseline_only: bool) -> Vec<String> {
        let mut study = Study::default();
        study.simulation.brake = brake;
        let mut solver = ModalSolver::new();
        let plants: Vec<ReducedModel> = [(0.0, 0.1), (0.04, 0.255), (0.1, 0.3), (0.2, 0.35)]
            .into_iter()
            .map(|(a, b)| plant_model(&study, &Layout::new(vec![a, b]), &mut solver).unwrap())
            .collect();
        let mut cs: Vec<_> = plants
            .iter()
            .map(|p| build_controller(kind, &study, p).unwrap())
            .collect();
        let mut runs: Vec<LockstepRun<'_>> = plants
            .iter()
            .zip(cs.iter_mut())
            .map(|(plant, c)| LockstepRun {
                plant,
                controller: c.as_mut(),
                probes: None,
            })
            .collect();
        let mut ls = Lockstep {
            baseline_only,
            ..Lockstep::default()
        };
        let s = RunSettings::from_study(&study);
        ls.run(&mut runs, &s)
            .iter()
            .map(|r| format!("{r:?}"))
            .collect()
    }

    #[test]
    fn vector_widths_agree_works() {
        // The AVX2 step and the baseline (SSE2) step perform the same operations lane by
        // lane: the same bits (Debug of f64 is its shortest round-trip form). On a CPU
        // without AVX2 both runs take the baseline path and the test is trivially equal.
        for (kind, brake) in [
            (ControllerKind::Composite, false),
            (ControllerKind::Smc, true),
            (ControllerKind::SmcPzt, false),
        ] {
            let wide = run(kind, brake, false);
            let base = run(kind, brake, true);
            assert!(wide.iter().all(|r| r.starts_with("Ok")), "{wide:?}");
            assert_eq!(wide, base, "{kind:?}, brake {brake}");
        }
    }
}
