//! Sampled-data closed-loop simulation (docs/simulation.md#scenario).
//!
//! The controller runs at the control rate `f_c` (period `T_c = 1/f_c`). Each sample is
//! four separable stages: (1) observe the plant ([`observe`]), (2) the controller's
//! [`Command`], (3) the actuator stage ([`Actuator`]; [`Saturation`] with zero-order hold
//! by default, `|τ| ≤ τ_max`, `|U_i| ≤ U_max`), (4) integrate the nonlinear plant over the
//! period with the applied input held per sub-step.
//!
//! Two integrators ([`Integration`], study key `simulation.integrator`):
//! - `etdrk4` (default): the exponential RK4 of [`Etdrk4`], [`ETDRK4_STEPS_PER_PERIOD`]
//!   (one) step per control period: the linear part at rest (modal oscillator and hub
//!   coupling of the mass matrix at rest) and the held input are integrated exactly, the
//!   small nonlinear remainder at order four. On the two-pair 5 mm sweep (reference arm,
//!   `smc`, `composite`, `smc-pzt`, with and without the brake) J_vib and J_res are within
//!   the 0.5 % bound of RK4 at T_c/10 wherever the metrics are well posed (measured ≤ 2e-4)
//!   (docs/simulation.md#accuracy-of-one-step-per-period), and a free undamped run keeps
//!   its energy to 2.5e-8 over 3 s. With an actuator stage that does not hold its input
//!   (drive lags), the period is split into sub-steps of at most the RK4 step so that
//!   the lags are resolved as finely as under `rk4`;
//! - `rk4`: classical RK4 at `simulation.step` (dividing `T_c`; default 1e-4 s), refined
//!   per run to `ω_f h ≤` [`RK4_MAX_OMEGA_STEP`] on the plant's [`fastest_frequency`]: the
//!   fine cross-check.
//!
//! Steps are split at `t_e` so that the residual integrals start exactly there and, with
//! `brake`, the hub locks exactly at `t_e` (impulsive lock, `q'⁺ = q'⁻ + m_θqᵀ θ'⁻`, then
//! θ' = 0 and θ fixed).
//!
//! The driver records saturation and sign changes of τ, and detects blow-up (non-finite
//! state, tip deflection beyond `r + L`, |θ'| > 1e4 rad/s) as [`Error::SimulationDiverged`].

use super::actuator_stage::{observe, Actuator, Applied, Saturation};
use super::exponential::Etdrk4;
use super::integrator::Rk4;
use super::metrics::{Metrics, TimeHistory};
use super::output_feedback::OutputFeedback;
use super::system::{Kernel, LoopRhs, PlantRhs, INTEGRALS};
use super::validity::{RunExtremes, StrainProbes};
use crate::control::Quintic;
use crate::control::{Command, Controller, Observation};
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::model::{IntegratorKind, Study};
use nalgebra::DMatrix;

/// Appends the row of time `t` to `h` (columns as [`TimeHistory::columns`]): desired angle
/// `angle`, plant state `x`, the controller's command `cmd`, the applied torque `tau` and
/// the applied voltages `u`.
#[allow(clippy::too_many_arguments)]
fn record(
    h: &mut TimeHistory,
    plant: &ReducedModel,
    t: f64,
    angle: f64,
    x: &[f64],
    cmd: &Command,
    tau: f64,
    u: &[f64],
) {
    let n = plant.modes();
    let row = [
        t,
        angle,
        x[0],
        plant.tip_angle(x),
        angle - x[0],
        cmd.s,
        cmd.psi,
        tau,
        cmd.tau_s,
        cmd.tau_f,
    ];
    h.push(
        row.into_iter()
            .chain(u.iter().copied())
            .chain(x[1..=n].iter().copied())
            .chain([plant.tip_deflection(x), plant.energy(x)]),
    );
}

/// ETDRK4 steps per control period of a study run (`simulation.integrator = "etdrk4"`,
/// the default): one, h = T_c = 5e-4 s at 2 kHz. Measured on the two-pair 5 mm grid
/// (50-row subset) against RK4 at T_c/10: J_vib, J_res within 1.9e-5, 1.6e-4 relative
/// along the default law's inputs and within 8.6e-8, 5.8e-7 in the contracting closed
/// loop (the full grid in docs/simulation.md#accuracy-of-one-step-per-period); two steps
/// divide these by about 16 (order four).
pub const ETDRK4_STEPS_PER_PERIOD: usize = 1;

/// How the plant is integrated over a control period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integration {
    /// Classical RK4 at [`RunSettings::step`] (which must divide the period).
    Rk4,
    /// ETDRK4 ([`Etdrk4`]) with `per_period` equal steps per control period (≥ 1; more,
    /// of at most [`RunSettings::step`], under an actuator stage that does not hold).
    Etdrk4 {
        /// Steps per control period ([`ETDRK4_STEPS_PER_PERIOD`] in studies).
        per_period: usize,
    },
}

/// Settings of one closed-loop run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    /// Desired motion.
    pub trajectory: Quintic,
    /// Simulated time T (s).
    pub duration: f64,
    /// RK4 step (s), dividing the control period (used by [`Integration::Rk4`], and as
    /// the sub-step bound of [`Integration::Etdrk4`] under drive lags).
    pub step: f64,
    /// Plant integrator between samples.
    pub integration: Integration,
    /// Control rate (Hz).
    pub control_rate: f64,
    /// Initial modal coordinates (plant modes; missing entries 0, extra entries ignored).
    pub initial_q: Vec<f64>,
    /// Initial hub rate θ'(0) (rad/s); θ(0) = θ_0 of the trajectory.
    pub initial_rate: f64,
    /// Hub locks at t_e.
    pub brake: bool,
    /// Torque limit τ_max (N m).
    pub max_torque: f64,
    /// Voltage limit U_max (V).
    pub max_voltage: f64,
}

impl RunSettings {
    /// The run settings of a study (docs/simulation.md#scenario, docs/formats.md#keys).
    pub fn from_study(study: &Study) -> Self {
        RunSettings {
            trajectory: study.trajectory.into(),
            duration: study.simulation.duration,
            step: study.simulation.step,
            integration: match study.simulation.integrator {
                IntegratorKind::Rk4 => Integration::Rk4,
                IntegratorKind::Etdrk4 => Integration::Etdrk4 {
                    per_period: ETDRK4_STEPS_PER_PERIOD,
                },
            },
            control_rate: study.simulation.control_rate,
            initial_q: study.simulation.initial_q.clone(),
            initial_rate: study.simulation.initial_rate,
            brake: study.simulation.brake,
            max_torque: study.control.max_torque,
            max_voltage: study.arm.actuator.max_voltage,
        }
    }

    /// Control period `T_c = 1/f_c` (s).
    pub fn period(&self) -> f64 {
        1.0 / self.control_rate
    }

    /// RK4 steps per control period; `Err` unless the step divides the period (to 1e-9
    /// relative) and all values are positive and finite.
    pub fn substeps(&self) -> Result<usize> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.control_rate) {
            return Err(Error::invalid(
                "simulation.control_rate",
                format!("must be positive, got {}", self.control_rate),
            ));
        }
        if !pos(self.duration) {
            return Err(Error::invalid(
                "simulation.duration",
                format!("must be positive, got {}", self.duration),
            ));
        }
        if !pos(self.trajectory.t_end) {
            return Err(Error::invalid(
                "trajectory.t_end",
                format!("must be positive, got {}", self.trajectory.t_end),
            ));
        }
        if !pos(self.step) || self.step > self.period() * (1.0 + 1e-9) {
            return Err(Error::invalid(
                "simulation.step",
                format!(
                    "must be positive and at most the control period {} s, got {}",
                    self.period(),
                    self.step
                ),
            ));
        }
        let ratio = self.period() / self.step;
        let n = ratio.round();
        if (ratio - n).abs() > 1e-9 * ratio {
            return Err(Error::invalid(
                "simulation.step",
                format!(
                    "{} s does not divide the control period {} s",
                    self.step,
                    self.period()
                ),
            ));
        }
        Ok(n as usize)
    }

    /// Largest integrator sub-step (s): [`RunSettings::step`] for RK4, the period over
    /// `per_period` for ETDRK4. The run on a plant may use a shorter RK4 step
    /// ([`RunSettings::rk4_substeps`]), and ETDRK4 under drive lags at most that RK4 step.
    pub fn max_step(&self) -> f64 {
        match self.integration {
            Integration::Rk4 => self.step,
            Integration::Etdrk4 { per_period } => self.period() / per_period.max(1) as f64,
        }
    }

    /// RK4 steps per control period on `plant`: those of [`RunSettings::substeps`], more
    /// if needed so that `ω_f h ≤` [`RK4_MAX_OMEGA_STEP`] for the plant's fastest
    /// frequency `ω_f` ([`fastest_frequency`]). `Err` as [`RunSettings::substeps`].
    pub fn rk4_substeps(&self, plant: &ReducedModel) -> Result<usize> {
        let n = self.substeps()?;
        let need = (fastest_frequency(plant) * self.period() / RK4_MAX_OMEGA_STEP - 1e-9)
            .ceil()
            .max(1.0);
        Ok(if need.is_finite() {
            n.max(need as usize)
        } else {
            n
        })
    }

    /// Equal sub-steps `(count, length)` covering `[ta, tb]` with lengths at most
    /// `max_step`; `None` for an empty interval.
    pub(crate) fn segment_steps(&self, ta: f64, tb: f64, max_step: f64) -> Option<(usize, f64)> {
        if tb - ta <= TIME_TOL * self.duration {
            return None;
        }
        let steps = ceil_count((tb - ta) / max_step - 1e-9);
        Some((steps, (tb - ta) / steps as f64))
    }

    /// Number of control samples `⌈T f_c⌉`.
    pub fn samples(&self) -> usize {
        (self.duration * self.control_rate - 1e-9).ceil().max(1.0) as usize
    }
}

/// `⌈x⌉` as a count of at least 1 (`x.ceil().max(1.0) as usize`, 1 for NaN) without the
/// libm call that `f64::ceil` is on plain x86-64: the truncation is exact, and one more
/// when it lies below `x`.
#[inline]
fn ceil_count(x: f64) -> usize {
    let i = x as usize;
    let c = if (i as f64) < x {
        i.saturating_add(1)
    } else {
        i
    };
    c.max(1)
}

/// Largest `ω_f h` of an RK4 step, `ω_f` the plant's fastest frequency at rest
/// ([`fastest_frequency`]): 0.5. RK4's relative phase error per step on an oscillator
/// is `(ω h)⁴/120` (5e-4 at 0.5) and its amplitude error `(ω h)⁶/144`. On the
/// reference arm's two-pair grid `ω_f T_c` is 0.21 … 0.27 at 2 kHz, so one step per
/// period stays within the limit (J_vib, J_res within 1.2e-5 of the converged value with
/// a contracting slow law, docs/simulation.md#accuracy-of-one-step-per-period);
/// the global error grows as `(ω h)⁴`, so at the limit it is about 12 times that. A plant
/// with more or stiffer modes gets more steps instead of an inaccurate (or, beyond
/// `ω h ≈ 2.8`, unstable) run.
pub const RK4_MAX_OMEGA_STEP: f64 = 0.5;

/// The plant's fastest linearised frequency at rest with the hub free (rad/s): with θ
/// eliminated from `M = [[J_0, m_θqᵀ], [m_θq, I]]` the flexible mass is
/// `I − m mᵀ/J_0`, whose inverse is `I + m mᵀ/(J_0 − |m|²)` (Sherman–Morrison), so the
/// squared frequencies are the eigenvalues of the symmetric `Ω² + v vᵀ`,
/// `v = Ω m/√(J_0 − |m|²)`. The locked hub's clamped frequencies are lower (a
/// positive rank-one term only raises eigenvalues). Infinite when `J_0 ≤ |m|²`.
pub fn fastest_frequency(plant: &ReducedModel) -> f64 {
    let n = plant.modes();
    let r = plant.j0 - plant.m_theta_q.norm_squared();
    if r <= 0.0 {
        return f64::INFINITY;
    }
    let v: Vec<f64> = (0..n)
        .map(|k| plant.omega[k] * plant.m_theta_q[k] / r.sqrt())
        .collect();
    let a = DMatrix::from_fn(n, n, |i, j| {
        let d = if i == j {
            plant.omega[i] * plant.omega[i]
        } else {
            0.0
        };
        d + v[i] * v[j]
    });
    a.symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(0.0, f64::max)
        .max(0.0)
        .sqrt()
}

/// Reusable buffers of the closed-loop simulation (no allocation in the loop once sized).
#[derive(Debug, Clone, Default)]
pub struct Simulator {
    /// RK4 sub-step bound of the current run (s).
    rk_step: f64,
    /// Sub-step bound of the current run ([`Simulator::step_bound`], fixed over a run).
    bound: f64,
    rk: Rk4,
    etd: Etdrk4,
    x: Vec<f64>,
    cmd: Command,
    u: Vec<f64>,
    applied: Applied,
    envelope: Vec<(f64, f64)>,
    za: Vec<f64>,
    zb: Vec<f64>,
    zc: Vec<f64>,
    mem: Vec<f64>,
    kernel: Kernel,
    /// Per mode `(c_k², ω_k²)` of the quasi-static floor, `c_k = −m_k/(J_0 ω_k²)`.
    qs: Vec<(f64, f64)>,
    probes: Option<StrainProbes>,
    extremes: RunExtremes,
}

/// Running extremes of a run, raised after every sub-step.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Tracker {
    pub(super) max_error: f64,
    pub(super) peak_tip: f64,
    pub(super) residual_tip: f64,
    pub(super) peak_beam_strain: f64,
    pub(super) peak_patch_strain: f64,
}

impl Tracker {
    /// The extremes of the initial state `x` of `plant` (tracking error against the
    /// reference angle at t = 0, tip deflection, strains).
    pub(super) fn start(
        s: &RunSettings,
        plant: &ReducedModel,
        x: &[f64],
        probes: Option<&StrainProbes>,
    ) -> Self {
        let mut tr = Tracker {
            max_error: (s.trajectory.at(0.0).angle - x[0]).abs(),
            peak_tip: plant.tip_deflection(x).abs(),
            residual_tip: 0.0,
            ..Tracker::default()
        };
        if let Some(p) = probes {
            (tr.peak_beam_strain, tr.peak_patch_strain) = p.peaks(&x[1..=plant.modes()]);
        }
        tr
    }

    /// Raises the extremes after a sub-step ending at `t1` in the state `x`: `e` the
    /// tracking error |θ_d − θ|, `w` the tip deflection |w_L|; in the residual phase also
    /// the residual tip and the settling envelope.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn raise(
        &mut self,
        e: f64,
        w: f64,
        x: &[f64],
        probes: Option<&StrainProbes>,
        residual: bool,
        t1: f64,
        envelope: &mut Vec<(f64, f64)>,
    ) {
        self.max_error = self.max_error.max(e);
        self.peak_tip = self.peak_tip.max(w);
        if let Some(p) = probes {
            p.raise(
                &x[1..],
                &mut self.peak_beam_strain,
                &mut self.peak_patch_strain,
            );
        }
        if residual {
            self.residual_tip = self.residual_tip.max(w);
            envelope.push((t1, w));
        }
    }
}

/// The per-sample books of a run: saturation and chatter counts, peaks, and the sums of
/// U² and of the quasi-static floor.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Books {
    /// The control period (s).
    pub(super) period: f64,
    /// Applied torques below this (N m) are no sign change for the chatter count.
    pub(super) quiet: f64,
    pub(super) n_sat: usize,
    pub(super) n_sat_tau: usize,
    pub(super) n_sat_u: usize,
    pub(super) n_chatter: usize,
    pub(super) j_qs: f64,
    pub(super) u2: f64,
    pub(super) peak_tau: f64,
    pub(super) peak_u: f64,
    /// τ and τ_s of the previous sample (read from the second sample on).
    pub(super) prev_tau: f64,
    pub(super) prev_tau_s: f64,
}

impl Books {
    /// Empty books of a run under `s`.
    pub(super) fn new(s: &RunSettings) -> Self {
        Books {
            period: s.period(),
            quiet: 1e-9 * s.max_torque,
            ..Books::default()
        }
    }

    /// Books sample `k` of length `dt`: the command `cmd` and its applied input `applied`
    /// (`sat`: the actuator stage saturated it); `qs` the per-mode `(c_k², ω_k²)` of the
    /// quasi-static floor.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn sample(
        &mut self,
        k: usize,
        s: &RunSettings,
        braked: bool,
        sat: bool,
        cmd: &Command,
        applied: &Applied,
        qs: &[(f64, f64)],
        dt: f64,
    ) {
        let tau = applied.tau;
        let quiet = self.quiet;
        self.n_sat += sat as usize;
        self.n_sat_tau += (!braked && cmd.tau.abs() > s.max_torque) as usize;
        if k > 0 && self.prev_tau * tau < 0.0 && (self.prev_tau.abs() > quiet || tau.abs() > quiet)
        {
            self.n_chatter += 1;
        }
        self.prev_tau = tau;
        self.peak_tau = self.peak_tau.max(tau.abs());
        // One pass over the pairs: Σ U², peak |U|, a commanded |U_i| > U_max.
        let mut uu = 0.0;
        let mut sat_u = false;
        for (&ui, &c) in applied.u.iter().zip(&cmd.u) {
            uu += ui * ui;
            self.peak_u = self.peak_u.max(ui.abs());
            sat_u |= c.abs() > s.max_voltage;
        }
        self.n_sat_u += sat_u as usize;
        self.u2 += uu * dt;
        // Quasi-static floor: q̄ = c τ_s, c_k = −m_k/(J_0 ω_k²) (docs/model.md#quasi-static-deflection, U_s = 0).
        let ts = cmd.tau_s;
        let tsd = if k > 0 {
            (ts - self.prev_tau_s) / self.period
        } else {
            0.0
        };
        self.prev_tau_s = ts;
        let mut eq = 0.0;
        for &(c2, w2) in qs {
            eq += c2 * (tsd * tsd + w2 * ts * ts);
        }
        self.j_qs += 0.5 * eq * dt;
    }

    /// The applied torque of the last sample.
    pub(super) fn last_tau(&self) -> f64 {
        self.prev_tau
    }
}

/// The metrics and extremes of a finished run: `xi` the run integrals
/// `[J_vib, J_res, ∫e², ∫w_L²]`, `theta` the final hub angle; the loop radii are left at
/// 0 and `None`.
pub(super) fn finish(
    s: &RunSettings,
    books: &Books,
    tr: &Tracker,
    envelope: &[(f64, f64)],
    xi: &[f64],
    theta: f64,
    strain_tracked: bool,
) -> (Metrics, RunExtremes) {
    let samples = s.samples();
    let te = s.trajectory.t_end;
    let t_final = s.duration;
    let band = 0.02 * tr.peak_tip;
    let settling = match envelope.iter().rev().find(|(_, w)| *w > band) {
        Some(&(t, _)) => (t - te).max(0.0),
        None => 0.0,
    };
    let extremes = RunExtremes {
        peak_tip_m: tr.peak_tip,
        peak_beam_strain: tr.peak_beam_strain,
        peak_patch_strain: tr.peak_patch_strain,
        torque_saturation: books.n_sat_tau as f64 / samples as f64,
        voltage_saturation: books.n_sat_u as f64 / samples as f64,
        strain_tracked,
    };
    let m = Metrics {
        j_vib: xi[0],
        j_res: xi[1],
        j_qs: books.j_qs,
        rms_error_rad: (xi[2] / t_final).sqrt(),
        max_error_rad: tr.max_error,
        final_error_rad: (s.trajectory.at(t_final).angle - theta).abs(),
        residual_tip_m: tr.residual_tip,
        settling_time_s: settling,
        rms_tip_m: (xi[3] / t_final).sqrt(),
        peak_torque_nm: books.peak_tau,
        peak_voltage_v: books.peak_u,
        control_energy_v2s: books.u2,
        saturation_fraction: books.n_sat as f64 / samples as f64,
        chatter_fraction: if samples > 1 {
            books.n_chatter as f64 / (samples - 1) as f64
        } else {
            0.0
        },
        loop_spectral_radius: 0.0,
        loop_spectral_radius_after_stop: None,
    };
    (m, extremes)
}

/// The blow-up tests on the state `x` of `plant` after a period ending at `t` (the tip
/// from `kernel`: the same sum as [`ReducedModel::tip_deflection`]).
#[inline]
pub(super) fn check_state(plant: &ReducedModel, kernel: &Kernel, x: &[f64], t: f64) -> Result<()> {
    let n = plant.modes();
    // The passing case in one branch-free pass (the tests below, negated; with a finite
    // state a NaN tip, from overflowing terms, goes to the full tests, which pass it).
    let ns = plant.state_len();
    let finite = x[..ns].iter().fold(true, |ok, v| ok & v.is_finite());
    if finite & (kernel.tip(x).abs() <= plant.tip_radius) & (x[n + 1].abs() <= 1e4) {
        return Ok(());
    }
    check_failed(plant, kernel, x, t)
}

/// [`check_state`]'s error (`Ok` if none after all).
#[cold]
#[inline(never)]
fn check_failed(plant: &ReducedModel, kernel: &Kernel, x: &[f64], t: f64) -> Result<()> {
    let n = plant.modes();
    if let Some(i) = x[..plant.state_len()].iter().position(|v| !v.is_finite()) {
        return Err(Error::SimulationDiverged {
            time: t,
            reason: format!("non-finite state entry {i}"),
        });
    }
    let w = kernel.tip(x);
    if w.abs() > plant.tip_radius {
        return Err(Error::SimulationDiverged {
            time: t,
            reason: format!(
                "tip deflection {w:e} m exceeds the arm's length {} m",
                plant.tip_radius
            ),
        });
    }
    if x[n + 1].abs() > 1e4 {
        return Err(Error::SimulationDiverged {
            time: t,
            reason: format!("hub rate {:e} rad/s beyond 1e4", x[n + 1]),
        });
    }
    Ok(())
}

/// Caches in `etd` the coefficients of every sub-step length (at most `bound`) of a run
/// under `s`: the regular periods, the period split at t_e (hub free, and locked after
/// it with the brake) and the last, possibly short, period.
pub(super) fn prepare_exponential(etd: &mut Etdrk4, s: &RunSettings, bound: f64) {
    let te = s.trajectory.t_end;
    let period = s.period();
    let samples = s.samples();
    let lengths = |ta: f64, tb: f64, etd: &mut Etdrk4| {
        if let Some((_, h)) = s.segment_steps(ta, tb, bound) {
            let after = ta >= te - TIME_TOL * te;
            etd.prepare(h, false);
            if s.brake && after {
                etd.prepare(h, true);
            }
        }
    };
    // Regular periods, the period split at t_e and the last (possibly short) period.
    lengths(0.0, period.min(s.duration), etd);
    let k_e = (te / period).floor() as usize;
    for k in [k_e, k_e + 1, samples.saturating_sub(1)] {
        if k >= samples {
            continue;
        }
        let t0 = k as f64 * period;
        let t1 = ((k + 1) as f64 * period).min(s.duration);
        if t0 < te - TIME_TOL * te && t1 > te + TIME_TOL * te {
            lengths(t0, te, etd);
            lengths(te, t1, etd);
        } else {
            lengths(t0, t1, etd);
        }
    }
}

pub(super) const TIME_TOL: f64 = 1e-12;

/// Per mode `(c_k², ω_k²)` of the quasi-static floor, `c_k = −m_k/(J_0 ω_k²)`
/// (docs/model.md#quasi-static-deflection).
pub(super) fn quasi_static_terms(plant: &ReducedModel) -> impl Iterator<Item = (f64, f64)> + '_ {
    (0..plant.modes()).map(|k| {
        let w = plant.omega[k];
        let c = -plant.m_theta_q[k] / (plant.j0 * w * w);
        (c * c, w * w)
    })
}

impl Simulator {
    /// An empty simulator (buffers grow on first use).
    pub fn new() -> Self {
        Simulator::default()
    }

    /// Sets the strain probes whose peaks the next runs track (`None`: no strain).
    pub fn set_strain_probes(&mut self, probes: Option<StrainProbes>) {
        self.probes = probes;
    }

    /// The extremes of the last run beyond its [`Metrics`] (peak tip deflection, peak
    /// strains when probes are set, torque and voltage saturation apart).
    pub fn extremes(&self) -> RunExtremes {
        self.extremes
    }

    /// Plant state `[θ, q, θ', q']` at the end of the last [`Simulator::run`].
    pub fn final_state(&self) -> &[f64] {
        let ns = self.x.len().saturating_sub(INTEGRALS);
        &self.x[..ns]
    }

    fn size(&mut self, plant: &ReducedModel) {
        let ns = plant.state_len();
        self.rk.resize(ns + INTEGRALS);
        self.x.clear();
        self.x.resize(ns + INTEGRALS, 0.0);
        let p = plant.pairs();
        if self.cmd.u.len() != p {
            self.cmd = Command::zeros(p);
        }
        self.u.clear();
        self.u.resize(p, 0.0);
        self.applied.tau = 0.0;
        self.applied.u.clear();
        self.applied.u.resize(p, 0.0);
        self.kernel.load(plant);
        self.etd.load(plant, INTEGRALS);
        self.qs.clear();
        self.qs.extend(quasi_static_terms(plant));
    }

    /// The sub-step bound of the run (s): the RK4 step of the plant for `rk4`; for
    /// `etdrk4` the period over its steps, and at most the RK4 step when the actuator
    /// stage does not hold its input (`holds` false: drive lags are advanced per sub-step).
    fn step_bound(&self, s: &RunSettings, holds: bool) -> f64 {
        match s.integration {
            Integration::Rk4 => self.rk_step,
            Integration::Etdrk4 { .. } if holds => s.max_step(),
            Integration::Etdrk4 { .. } => s.max_step().min(self.rk_step),
        }
    }

    /// Saturates `cmd` into (τ, self.u); returns (τ, saturated?).
    fn saturate(cmd: &Command, u: &mut [f64], s: &RunSettings, braked: bool) -> (f64, bool) {
        let mut sat = false;
        let tau = if braked {
            0.0
        } else {
            if cmd.tau.abs() > s.max_torque {
                sat = true;
            }
            cmd.tau.clamp(-s.max_torque, s.max_torque)
        };
        for (ui, &ci) in u.iter_mut().zip(&cmd.u) {
            if ci.abs() > s.max_voltage {
                sat = true;
            }
            *ui = ci.clamp(-s.max_voltage, s.max_voltage);
        }
        (tau, sat)
    }

    /// Integrates `[ta, tb]` with equal sub-steps of at most [`RunSettings::max_step`]
    /// (RK4 or ETDRK4), the applied input held over each sub-step (evolved by `actuator`
    /// before each one unless it holds), updating the extremes after each sub-step.
    /// `holds` is [`Actuator::holds`] of `actuator` (fixed over a run).
    #[allow(clippy::too_many_arguments)]
    fn segment(
        &mut self,
        s: &RunSettings,
        actuator: &mut dyn Actuator,
        holds: bool,
        braked: bool,
        ta: f64,
        tb: f64,
        tr: &mut Tracker,
    ) {
        let Some((steps, h)) = s.segment_steps(ta, tb, self.bound) else {
            return;
        };
        let te = s.trajectory.t_end;
        let residual = ta >= te - TIME_TOL * te;
        self.kernel.hold(self.applied.tau, &self.applied.u, braked);
        for k in 0..steps {
            let t = ta + k as f64 * h;
            if !holds {
                actuator.advance(t, h, &mut self.applied);
                self.kernel.hold(self.applied.tau, &self.applied.u, braked);
            }
            let rhs = LoopRhs {
                kernel: &self.kernel,
                trajectory: &s.trajectory,
                residual,
            };
            match s.integration {
                Integration::Rk4 => self.rk.step(&rhs, t, &mut self.x, h),
                Integration::Etdrk4 { .. } => self.etd.step(&rhs, t, &mut self.x, h, braked),
            }
            let t1 = if k + 1 == steps { tb } else { t + h };
            let e = (s.trajectory.angle(t1) - self.x[0]).abs();
            let w = self.kernel.tip(&self.x).abs();
            let probes = self.probes.as_ref();
            tr.raise(e, w, &self.x, probes, residual, t1, &mut self.envelope);
        }
    }

    /// Computes the ETDRK4 coefficients of every sub-step length of the run before the
    /// sample loop (the loop itself then allocates nothing).
    fn prepare_exponential(&mut self, s: &RunSettings, holds: bool) {
        if matches!(s.integration, Integration::Etdrk4 { .. }) {
            let bound = self.step_bound(s, holds);
            prepare_exponential(&mut self.etd, s, bound);
        }
    }

    /// Runs the closed loop of `plant` under `controller` (reset first) and returns the
    /// metrics, including the loop spectral radius ([`Simulator::loop_spectral_radius`]).
    /// With `history`, records every `history.every`-th sample.
    pub fn run(
        &mut self,
        plant: &ReducedModel,
        controller: &mut dyn Controller,
        s: &RunSettings,
        history: Option<&mut TimeHistory>,
    ) -> Result<Metrics> {
        let mut actuator = Saturation {
            max_torque: s.max_torque,
            max_voltage: s.max_voltage,
        };
        self.run_with(plant, controller, &mut actuator, s, history)
    }

    /// [`Simulator::run`] with another actuator stage between the controller and the
    /// plant (the loop spectral radius still uses the saturation of `s`).
    pub fn run_with(
        &mut self,
        plant: &ReducedModel,
        controller: &mut dyn Controller,
        actuator: &mut dyn Actuator,
        s: &RunSettings,
        history: Option<&mut TimeHistory>,
    ) -> Result<Metrics> {
        self.run_observed(plant, controller, actuator, None, s, history)
    }

    /// [`Simulator::run_with`] with an optional measurement stage: with `feedback`, the
    /// controller reads the fed state of [`OutputFeedback::observe`] (sensors and Kalman
    /// filter) instead of the plant state. The loop spectral radius in the metrics is then
    /// left to the caller ([`crate::control::sampled_loop`] with the estimator); this
    /// function still fills it with the full-state radius.
    pub fn run_observed(
        &mut self,
        plant: &ReducedModel,
        controller: &mut dyn Controller,
        actuator: &mut dyn Actuator,
        feedback: Option<&mut OutputFeedback>,
        s: &RunSettings,
        history: Option<&mut TimeHistory>,
    ) -> Result<Metrics> {
        self.run_loop(plant, controller, actuator, feedback, s, history, true)
    }

    /// [`Simulator::run_observed`]; without `own_radius` the loop spectral radii are left
    /// at 0 and `None` (for a caller that computes the radius of the loop it closes, with
    /// the estimator or the drive lags, instead of the full-state one).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run_loop(
        &mut self,
        plant: &ReducedModel,
        controller: &mut dyn Controller,
        actuator: &mut dyn Actuator,
        mut feedback: Option<&mut OutputFeedback>,
        s: &RunSettings,
        mut history: Option<&mut TimeHistory>,
        own_radius: bool,
    ) -> Result<Metrics> {
        plant.validate()?;
        self.rk_step = s.period() / s.rk4_substeps(plant)? as f64;
        if let Integration::Etdrk4 { per_period: 0 } = s.integration {
            return Err(Error::invalid(
                "simulation.integrator",
                "etdrk4 needs at least one step per control period".to_string(),
            ));
        }
        if let Some(p) = &self.probes {
            assert_eq!(p.modes(), plant.modes(), "strain probes of another plant");
        }
        self.size(plant);
        let holds = actuator.holds();
        self.bound = self.step_bound(s, holds);
        self.prepare_exponential(s, holds);
        controller.reset();
        let n = plant.modes();
        let ns = plant.state_len();
        let te = s.trajectory.t_end;
        let period = s.period();
        let samples = s.samples();
        // Initial state.
        self.x[0] = s.trajectory.theta0;
        for (k, &v) in s.initial_q.iter().take(n).enumerate() {
            self.x[1 + k] = v;
        }
        self.x[n + 1] = s.initial_rate;
        if let Some(f) = feedback.as_deref_mut() {
            f.start(&self.x[..ns]);
        }
        self.envelope.clear();
        if let Some(h) = history.as_deref_mut() {
            h.start(plant.pairs(), n);
        }
        let mut tr = Tracker::start(s, plant, &self.x, self.probes.as_ref());
        let mut books = Books::new(s);
        let mut braked = false;
        for k in 0..samples {
            let t0 = k as f64 * period;
            let t1 = ((k + 1) as f64 * period).min(s.duration);
            if s.brake && !braked && t0 >= te - TIME_TOL * te {
                plant.lock_hub(&mut self.x);
                braked = true;
            }
            // (1) observe, (2) command, (3) actuator, (4) integrate (below).
            let reference = s.trajectory.at(t0);
            match feedback.as_deref_mut() {
                Some(f) => {
                    let fed = f.observe(
                        plant,
                        &self.x[..ns],
                        self.applied.tau,
                        &self.applied.u,
                        braked,
                    );
                    controller.command(&observe(t0, reference, fed, braked), &mut self.cmd);
                    f.commanded(&self.cmd, braked);
                }
                None => {
                    let obs = observe(t0, reference, &self.x[..ns], braked);
                    controller.command(&obs, &mut self.cmd);
                }
            }
            let sat = actuator.sample(&self.cmd, braked, &mut self.applied);
            let tau = self.applied.tau;
            let (cmd, applied) = (&self.cmd, &self.applied);
            books.sample(k, s, braked, sat, cmd, applied, &self.qs, t1 - t0);
            if let Some(h) = history.as_deref_mut() {
                // The held copy for the records (element-wise: a runtime-length
                // copy_from_slice calls memmove).
                for (d, &v) in self.u.iter_mut().zip(&self.applied.u) {
                    *d = v;
                }
                if k % h.every == 0 {
                    let x = &self.x[..ns];
                    record(h, plant, t0, reference.angle, x, &self.cmd, tau, &self.u);
                }
            }
            // Integrate the period, split at t_e.
            if t0 < te - TIME_TOL * te && t1 > te + TIME_TOL * te {
                self.segment(s, actuator, holds, braked, t0, te, &mut tr);
                if s.brake {
                    plant.lock_hub(&mut self.x);
                    braked = true;
                    self.applied.tau = 0.0;
                }
                self.segment(s, actuator, holds, braked, te, t1, &mut tr);
            } else {
                self.segment(s, actuator, holds, braked, t0, t1, &mut tr);
            }
            check_state(plant, &self.kernel, &self.x, t1)?;
        }
        let t_final = s.duration;
        if let Some(h) = history {
            // The final state, with the command held over the last period.
            let x = &self.x[..ns];
            let angle = s.trajectory.at(t_final).angle;
            // The last sample's τ (`samples` ≥ 1).
            let tau = if braked { 0.0 } else { books.last_tau() };
            record(h, plant, t_final, angle, x, &self.cmd, tau, &self.u);
        }
        let (mut m, extremes) = finish(
            s,
            &books,
            &tr,
            &self.envelope,
            &self.x[ns..],
            self.x[0],
            self.probes.is_some(),
        );
        self.extremes = extremes;
        if own_radius {
            m.loop_spectral_radius = self.loop_spectral_radius(plant, controller, s, false)?;
            if s.brake {
                m.loop_spectral_radius_after_stop =
                    Some(self.loop_spectral_radius(plant, controller, s, true)?);
            }
        }
        controller.reset();
        Ok(m)
    }

    /// One control period of the loop from `z = [x, memory]` at rest time `t_e` into
    /// `out` (plant integrated without the metric integrals).
    /// `steps` RK4 steps per period ([`RunSettings::rk4_substeps`]).
    #[allow(clippy::too_many_arguments)]
    fn period_map(
        &mut self,
        plant: &ReducedModel,
        controller: &mut dyn Controller,
        s: &RunSettings,
        steps: usize,
        braked: bool,
        z: &[f64],
        out: &mut [f64],
    ) {
        let ns = plant.state_len();
        let nm = controller.memory_len();
        controller.set_memory(&z[ns..ns + nm]);
        let t0 = s.trajectory.t_end.max(0.0) + s.period();
        let obs = Observation {
            t: t0,
            reference: s.trajectory.at(t0),
            state: &z[..ns],
            braked,
        };
        controller.command(&obs, &mut self.cmd);
        let (tau, _) = Self::saturate(&self.cmd, &mut self.u, s, braked);
        out[..ns].copy_from_slice(&z[..ns]);
        let h = s.period() / steps as f64;
        let rhs = PlantRhs {
            model: plant,
            tau,
            u: &self.u,
            braked,
        };
        for k in 0..steps {
            self.rk.step(&rhs, t0 + k as f64 * h, &mut out[..ns], h);
        }
        controller.memory(&mut out[ns..ns + nm]);
    }

    /// Spectral radius of the linearised sampled closed loop: the one-period map around
    /// the rest state at θ_e (q = 0, rates 0, reference at rest, controller memory 0),
    /// linearised by central differences (perturbation 1e-7 on every state), states
    /// `[θ, q, θ', q', memory]`, or `[q, q']` with the hub locked (`braked`: θ, θ' are
    /// frozen and the slow law's memory is no longer updated, so it is left out).
    ///
    /// With a pure sign (`boundary_layer = 0`) the switching term is a relay, not
    /// differentiable at s = 0, and the finite-difference radius is not meaningful.
    pub fn loop_spectral_radius(
        &mut self,
        plant: &ReducedModel,
        controller: &mut dyn Controller,
        s: &RunSettings,
        braked: bool,
    ) -> Result<f64> {
        let ns = plant.state_len();
        let n = plant.modes();
        let nm = controller.memory_len();
        self.rk.resize(ns);
        let p = plant.pairs();
        if self.cmd.u.len() != p {
            self.cmd = Command::zeros(p);
        }
        self.u.resize(p, 0.0);
        let idx: Vec<usize> = (0..ns + nm)
            .filter(|&i| !braked || (i != 0 && i != n + 1 && i < ns))
            .collect();
        let d = idx.len();
        let mut z0 = vec![0.0; ns + nm];
        z0[0] = s.trajectory.theta_end;
        self.za.clone_from(&z0);
        self.zb.resize(ns + nm, 0.0);
        self.zc.resize(ns + nm, 0.0);
        self.mem.resize(nm, 0.0);
        let h = 1e-7;
        let steps = s.rk4_substeps(plant).unwrap_or(1);
        let mut jac = DMatrix::zeros(d, d);
        for (c, &j) in idx.iter().enumerate() {
            let mut za = std::mem::take(&mut self.za);
            let mut zb = std::mem::take(&mut self.zb);
            let mut zc = std::mem::take(&mut self.zc);
            za.copy_from_slice(&z0);
            za[j] += h;
            self.period_map(plant, controller, s, steps, braked, &za, &mut zb);
            za[j] -= 2.0 * h;
            self.period_map(plant, controller, s, steps, braked, &za, &mut zc);
            for (r, &i) in idx.iter().enumerate() {
                jac[(r, c)] = (zb[i] - zc[i]) / (2.0 * h);
            }
            self.za = za;
            self.zb = zb;
            self.zc = zc;
        }
        controller.reset();
        self.rk.resize(ns + INTEGRALS);
        if jac.iter().any(|v| !v.is_finite()) {
            return Err(Error::Numerical(
                "linearised sampled loop has non-finite entries".to_string(),
            ));
        }
        Ok(spectral_radius(&jac))
    }
}

/// Largest eigenvalue modulus of a square matrix (nalgebra's real Schur form).
pub(crate) fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The libm-free count against `f64::ceil` (the definition it replaces) on integers,
    /// their neighbours one ulp away, fractions, values below 1, NaN and ±∞.
    #[test]
    fn ceil_count_works() {
        let mut xs = vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -3.5,
            -0.0,
            0.0,
            1e-300,
        ];
        for k in [1.0f64, 2.0, 10.0, 4000.0, 1e15] {
            xs.extend([
                k,
                k.next_up(),
                k.next_down(),
                k + 0.5,
                k - 1e-9,
                k * (1.0 + 1e-12),
            ]);
        }
        for x in xs {
            let expected = x.ceil().max(1.0) as usize;
            assert_eq!(ceil_count(x), expected, "{x:e}");
        }
    }

    #[test]
    fn fastest_frequency_works() {
        // Independent value: the free-hub modes solve det(K − ω² M) = 0 with the full
        // (n+1)×(n+1) mass M = [[J_0, mᵀ], [m, I]] and K = diag(0, Ω²); its largest root
        // from the dense generalised problem, via M^{-1/2} K M^{-1/2} (M = L Lᵀ).
        let m = ReducedModel::hand_made();
        let n = m.modes();
        let mass = DMatrix::from_fn(n + 1, n + 1, |i, j| match (i, j) {
            (0, 0) => m.j0,
            (0, k) | (k, 0) => m.m_theta_q[k - 1],
            (i, j) if i == j => 1.0,
            _ => 0.0,
        });
        let k = DMatrix::from_fn(n + 1, n + 1, |i, j| {
            if i == j && i > 0 {
                m.omega[i - 1] * m.omega[i - 1]
            } else {
                0.0
            }
        });
        let l = mass.cholesky().unwrap().l();
        let li = l.try_inverse().unwrap();
        let a = &li * k * li.transpose();
        let a = 0.5 * (&a + a.transpose());
        let w2 = a
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(0.0, f64::max);
        let w = fastest_frequency(&m);
        assert!((w - w2.sqrt()).abs() < 1e-10 * w, "{w} vs {}", w2.sqrt());
        // Above the clamped ω_max (the hub coupling stiffens the fastest mode).
        assert!(w >= m.omega.max());
    }
}
