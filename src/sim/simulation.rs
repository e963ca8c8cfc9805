//! Sampled-data closed-loop simulation (SPEC §6).
//!
//! The controller runs at the control rate `f_c` (period `T_c = 1/f_c`) with zero-order
//! hold; between samples the nonlinear plant of SPEC §4 is integrated by RK4 at a step
//! that divides `T_c`. Steps are split at `t_e` so that the residual integrals start
//! exactly there and, with `brake`, the hub locks exactly at `t_e` (impulsive lock,
//! `q'⁺ = q'⁻ + m_θqᵀ θ'⁻`, then θ' = 0 and θ fixed).
//!
//! The driver saturates the controller's command (`|τ| ≤ τ_max`, `|U_i| ≤ U_max`),
//! records saturation and sign changes of τ, and detects blow-up (non-finite state, tip
//! deflection beyond `r + L`, |θ'| > 1e4 rad/s) as [`Error::SimulationDiverged`].

use super::integrator::Rk4;
use super::metrics::{Metrics, TimeHistory};
use super::system::{Kernel, LoopRhs, PlantRhs, INTEGRALS};
use crate::control::Quintic;
use crate::control::{Command, Controller, Observation};
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::model::Study;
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

/// Settings of one closed-loop run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    /// Desired motion.
    pub trajectory: Quintic,
    /// Simulated time T (s).
    pub duration: f64,
    /// RK4 step (s), dividing the control period.
    pub step: f64,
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
    /// The run settings of a study (SPEC §6, §8).
    pub fn from_study(study: &Study) -> Self {
        RunSettings {
            trajectory: study.trajectory.into(),
            duration: study.simulation.duration,
            step: study.simulation.step,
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

    /// Number of control samples `⌈T f_c⌉`.
    pub fn samples(&self) -> usize {
        (self.duration * self.control_rate - 1e-9).ceil().max(1.0) as usize
    }
}

/// Reusable buffers of the closed-loop simulation (no allocation in the loop once sized).
#[derive(Debug, Clone, Default)]
pub struct Simulator {
    rk: Rk4,
    x: Vec<f64>,
    cmd: Command,
    u: Vec<f64>,
    envelope: Vec<(f64, f64)>,
    za: Vec<f64>,
    zb: Vec<f64>,
    zc: Vec<f64>,
    mem: Vec<f64>,
    kernel: Kernel,
}

/// Running extremes and sums of a run.
#[derive(Debug, Clone, Copy, Default)]
struct Tracker {
    max_error: f64,
    peak_tip: f64,
    residual_tip: f64,
}

const TIME_TOL: f64 = 1e-12;

impl Simulator {
    /// An empty simulator (buffers grow on first use).
    pub fn new() -> Self {
        Simulator::default()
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
        self.kernel.load(plant);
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

    /// Integrates `[ta, tb]` with equal RK4 sub-steps of at most `s.step`, updating the
    /// extremes after each sub-step.
    #[allow(clippy::too_many_arguments)]
    fn segment(
        &mut self,
        s: &RunSettings,
        tau: f64,
        braked: bool,
        ta: f64,
        tb: f64,
        tr: &mut Tracker,
    ) {
        if tb - ta <= TIME_TOL * s.duration {
            return;
        }
        let te = s.trajectory.t_end;
        let residual = ta >= te - TIME_TOL * te;
        let steps = ((tb - ta) / s.step - 1e-9).ceil().max(1.0) as usize;
        let h = (tb - ta) / steps as f64;
        self.kernel.hold(tau, &self.u, braked);
        let rhs = LoopRhs {
            kernel: &self.kernel,
            trajectory: &s.trajectory,
            residual,
        };
        for k in 0..steps {
            let t = ta + k as f64 * h;
            self.rk.step(&rhs, t, &mut self.x, h);
            let t1 = if k + 1 == steps { tb } else { t + h };
            let e = (s.trajectory.angle(t1) - self.x[0]).abs();
            tr.max_error = tr.max_error.max(e);
            let w = self.kernel.tip(&self.x).abs();
            tr.peak_tip = tr.peak_tip.max(w);
            if residual {
                tr.residual_tip = tr.residual_tip.max(w);
                self.envelope.push((t1, w));
            }
        }
    }

    fn check(plant: &ReducedModel, x: &[f64], t: f64) -> Result<()> {
        let n = plant.modes();
        if let Some(i) = x[..plant.state_len()].iter().position(|v| !v.is_finite()) {
            return Err(Error::SimulationDiverged {
                time: t,
                reason: format!("non-finite state entry {i}"),
            });
        }
        let w = plant.tip_deflection(x);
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

    /// Runs the closed loop of `plant` under `controller` (reset first) and returns the
    /// metrics, including the loop spectral radius ([`Simulator::loop_spectral_radius`]).
    /// With `history`, records every `history.every`-th sample.
    pub fn run(
        &mut self,
        plant: &ReducedModel,
        controller: &mut dyn Controller,
        s: &RunSettings,
        mut history: Option<&mut TimeHistory>,
    ) -> Result<Metrics> {
        plant.validate()?;
        let _ = s.substeps()?;
        self.size(plant);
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
        self.envelope.clear();
        if let Some(h) = history.as_deref_mut() {
            h.start(plant.pairs(), n);
        }
        let mut tr = Tracker {
            max_error: (s.trajectory.at(0.0).angle - self.x[0]).abs(),
            peak_tip: plant.tip_deflection(&self.x).abs(),
            residual_tip: 0.0,
        };
        let mut braked = false;
        let (mut j_qs, mut u2, mut peak_tau, mut peak_u) = (0.0, 0.0, 0.0f64, 0.0f64);
        let (mut n_sat, mut n_chatter) = (0usize, 0usize);
        let mut prev_tau: Option<f64> = None;
        let mut prev_tau_s: Option<f64> = None;
        let quiet = 1e-9 * s.max_torque;
        for k in 0..samples {
            let t0 = k as f64 * period;
            let t1 = ((k + 1) as f64 * period).min(s.duration);
            if s.brake && !braked && t0 >= te - TIME_TOL * te {
                plant.lock_hub(&mut self.x);
                braked = true;
            }
            let obs = Observation {
                t: t0,
                reference: s.trajectory.at(t0),
                state: &self.x[..ns],
                braked,
            };
            controller.command(&obs, &mut self.cmd);
            let (tau, sat) = Self::saturate(&self.cmd, &mut self.u, s, braked);
            n_sat += sat as usize;
            if let Some(pt) = prev_tau {
                if pt * tau < 0.0 && (pt.abs() > quiet || tau.abs() > quiet) {
                    n_chatter += 1;
                }
            }
            prev_tau = Some(tau);
            peak_tau = peak_tau.max(tau.abs());
            let dt = t1 - t0;
            let mut uu = 0.0;
            for &ui in &self.u {
                uu += ui * ui;
                peak_u = peak_u.max(ui.abs());
            }
            u2 += uu * dt;
            // Quasi-static floor: q̄ = c τ_s, c_k = −m_k/(J_0 ω_k²) (SPEC §5, U_s = 0).
            let ts = self.cmd.tau_s;
            let tsd = prev_tau_s.map_or(0.0, |p| (ts - p) / period);
            prev_tau_s = Some(ts);
            let mut eq = 0.0;
            for kk in 0..n {
                let w = plant.omega[kk];
                let c = -plant.m_theta_q[kk] / (plant.j0 * w * w);
                eq += c * c * (tsd * tsd + w * w * ts * ts);
            }
            j_qs += 0.5 * eq * dt;
            if let Some(h) = history.as_deref_mut() {
                if k % h.every == 0 {
                    let x = &self.x[..ns];
                    record(
                        h,
                        plant,
                        t0,
                        obs.reference.angle,
                        x,
                        &self.cmd,
                        tau,
                        &self.u,
                    );
                }
            }
            // Integrate the period, split at t_e.
            if t0 < te - TIME_TOL * te && t1 > te + TIME_TOL * te {
                self.segment(s, tau, braked, t0, te, &mut tr);
                if s.brake {
                    plant.lock_hub(&mut self.x);
                    braked = true;
                }
                self.segment(s, tau, braked, te, t1, &mut tr);
            } else {
                self.segment(s, tau, braked, t0, t1, &mut tr);
            }
            Self::check(plant, &self.x, t1)?;
        }
        let t_final = s.duration;
        if let Some(h) = history {
            // The final state, with the command held over the last period.
            let x = &self.x[..ns];
            let angle = s.trajectory.at(t_final).angle;
            let tau = if braked { 0.0 } else { prev_tau.unwrap_or(0.0) };
            record(h, plant, t_final, angle, x, &self.cmd, tau, &self.u);
        }
        let band = 0.02 * tr.peak_tip;
        let settling = match self.envelope.iter().rev().find(|(_, w)| *w > band) {
            Some(&(t, _)) => (t - te).max(0.0),
            None => 0.0,
        };
        let xi = &self.x[ns..];
        let mut m = Metrics {
            j_vib: xi[0],
            j_res: xi[1],
            j_qs,
            rms_error_rad: (xi[2] / t_final).sqrt(),
            max_error_rad: tr.max_error,
            final_error_rad: (s.trajectory.at(t_final).angle - self.x[0]).abs(),
            residual_tip_m: tr.residual_tip,
            settling_time_s: settling,
            rms_tip_m: (xi[3] / t_final).sqrt(),
            peak_torque_nm: peak_tau,
            peak_voltage_v: peak_u,
            control_energy_v2s: u2,
            saturation_fraction: n_sat as f64 / samples as f64,
            chatter_fraction: if samples > 1 {
                n_chatter as f64 / (samples - 1) as f64
            } else {
                0.0
            },
            loop_spectral_radius: 0.0,
            loop_spectral_radius_after_stop: None,
        };
        m.loop_spectral_radius = self.loop_spectral_radius(plant, controller, s, false)?;
        if s.brake {
            m.loop_spectral_radius_after_stop =
                Some(self.loop_spectral_radius(plant, controller, s, true)?);
        }
        controller.reset();
        Ok(m)
    }

    /// One control period of the loop from `z = [x, memory]` at rest time `t_e` into
    /// `out` (plant integrated without the metric integrals).
    fn period_map(
        &mut self,
        plant: &ReducedModel,
        controller: &mut dyn Controller,
        s: &RunSettings,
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
        let steps = s.substeps().unwrap_or(1);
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
        let mut jac = DMatrix::zeros(d, d);
        for (c, &j) in idx.iter().enumerate() {
            let mut za = std::mem::take(&mut self.za);
            let mut zb = std::mem::take(&mut self.zb);
            let mut zc = std::mem::take(&mut self.zc);
            za.copy_from_slice(&z0);
            za[j] += h;
            self.period_map(plant, controller, s, braked, &za, &mut zb);
            za[j] -= 2.0 * h;
            self.period_map(plant, controller, s, braked, &za, &mut zc);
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
