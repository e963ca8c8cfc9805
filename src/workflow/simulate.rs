//! The `simulate` report (docs/formats.md#simulation-files): one closed-loop run of docs/simulation.md#scenario (optionally a second
//! controller for comparison), with `simulation.csv`, `simulation_compare.csv`,
//! `simulation.json`, `simulation.png` and a metrics table.
//!
//! - `simulation.csv`: columns of [`TimeHistory::columns`] (`t_s, theta_d_rad, theta_rad,
//!   theta_tip_rad, error_rad, s, psi, tau_nm, tau_s_nm, tau_f_nm, u1_v … up_v, q1 … qn,
//!   w_tip_m, energy_j`), one row every [`SimulationReport::history_every`]-th control
//!   sample (at most `max_rows`, default [`MAX_ROWS`]) plus the final state;
//! - `simulation.json`: `epsilon` (s), `kappa` (N m/V), `g_q`, `g_theta`, `a_f`, `b_f`
//!   (the continuous design model: Â, B̂ of docs/model.md#fast-subsystem on the physical tip-scaled state for
//!   every controller, the coupled model for `fast_design = "coupled"`), `lqr`,
//!   `control_rate_hz`, `preset`, `fast_design`, `q`, `r`, `k_f`, `riccati_residual`
//!   (of the composite run's fast design, main or comparison; null when neither run is
//!   composite), `loop_spectral_radius` (of the main run), `separation_ratio` (λ ε), `warnings`, `metrics`
//!   (all keys of docs/formats.md#simulation-summary), and `compare` (controller and metrics) with `--compare`.
//!   Matrices are arrays of rows.
//! - the surface strain along the beam for the plot:
//!   `ε(x, t) = (h_b/2) Σ_k φ_k''(x) q_k(t)` on [`STRAIN_POINTS`] points over the beam,
//!   from the FE mode shapes' curvature.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::DMatrix;
use serde_json::{json, Value};

use crate::config::{load_raw_study, Needs, Overrides, StudyFile};
use crate::control::spectral_radius;
use crate::dynamics::SlowFastSplit;
use crate::error::{Error, Param, Result};
use crate::fe::ModalSolver;
use crate::model::{ControllerKind, FastDesign, FastState, LqrKind, LqrPreset, Study};
use crate::output::{write_atomic, CsvTable, SimRun, SimulationReport};
use crate::sim::{Metrics, MoveCheck, RunSettings, Simulator, TimeHistory, MARGINAL_RADIUS_TOL};
use crate::workflow::{
    assess_run, build_controller, closed_loop_with, composite_design, layout_index, move_check,
    plant_and_modes, strain_probes, ObserverRun,
};

/// The study keys the `simulate` command sets from its own options (each `None`/`false`
/// leaves the study's value), written into the raw study before validation so that they are
/// checked like file values and an error on one of them names its flag.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimulateRequest {
    /// `control.lqr.preset`.
    pub preset: Option<LqrPreset>,
    /// `control.lqr.fast_design`.
    pub fast_design: Option<FastDesign>,
    /// `modes.plant`.
    pub plant_modes: Option<usize>,
    /// `simulation.brake = true` when set.
    pub brake: bool,
    /// `simulation.duration` (s).
    pub duration: Option<f64>,
    /// `control.pzt.rate_gain` (V s/rad).
    pub rate_gain: Option<f64>,
}

impl SimulateRequest {
    /// Writes the requested keys into `raw` and records each as set by its flag
    /// ([`StudyFile::set_by`]).
    pub fn apply(&self, raw: &mut StudyFile) {
        let mut set = Vec::new();
        if let Some(p) = self.preset {
            raw.control.lqr.preset = Some(p);
            set.push(Param::LqrPreset);
        }
        if let Some(d) = self.fast_design {
            raw.control.lqr.fast_design = d;
            set.push(Param::FastDesign);
        }
        if let Some(n) = self.plant_modes {
            raw.modes.plant = Some(n);
            set.push(Param::PlantModes);
        }
        if self.brake {
            raw.simulation.brake = true;
            set.push(Param::Brake);
        }
        if let Some(t) = self.duration {
            raw.simulation.duration = t;
            set.push(Param::Duration);
        }
        if let Some(k) = self.rate_gain {
            raw.control.pzt.rate_gain = Some(k);
            set.push(Param::RateGain);
        }
        for param in set {
            raw.set_by(param);
        }
    }

    /// Loads the study like [`crate::config::load_study`] (the file at `path`, or the
    /// embedded reference study), with `overrides` and then this request written into the
    /// raw study before validation of everything a run needs ([`Needs::ALL`]).
    ///
    /// Errors (bad input): as [`load_raw_study`] and [`StudyFile::resolve`].
    pub fn load_study(&self, path: Option<&Path>, overrides: &Overrides) -> Result<Study> {
        let (mut raw, file) = load_raw_study(path, overrides)?;
        self.apply(&mut raw);
        raw.resolve(&file, Needs::ALL)
    }
}

/// Default for the most rows of `simulation.csv` (besides the final state): the history
/// records every `⌈samples / max_rows⌉`-th control sample.
pub const MAX_ROWS: usize = 2000;

/// Most control samples kept in memory for the plot (a finer record than the CSV's, so
/// that a limit cycle at the Nyquist frequency is not aliased away in the figure).
pub const PLOT_ROWS: usize = 50_000;

/// A spectral radius for the terminal: 4 decimals, or `1 ± δ` when it is within 1e-4 of 1
/// (where 4 decimals would read `1.0000` for a stable and an unstable loop alike; closer
/// than 1e-12 is round-off of a marginal radius and prints as `1.0000`).
fn radius_text(rho: f64) -> String {
    let d = rho - 1.0;
    if (1e-12..1e-4).contains(&d.abs()) {
        format!("1 {} {:.1e}", if d > 0.0 { "+" } else { "−" }, d.abs())
    } else {
        format!("{rho:.4}")
    }
}

/// Points of the x grid of the strain map (evenly spaced over the beam, ends included).
pub const STRAIN_POINTS: usize = 101;

/// Rows of a matrix as JSON arrays.
fn rows(m: &DMatrix<f64>) -> Value {
    Value::Array(
        (0..m.nrows())
            .map(|i| Value::from(m.row(i).iter().copied().collect::<Vec<f64>>()))
            .collect(),
    )
}

/// A NotStabilisable design failure is bad input (the layout): say which layout.
fn layout_error(e: Error, study: &Study) -> Error {
    match e {
        Error::NotStabilisable { reason } => {
            let spans: Vec<String> = study
                .layout
                .spans(study.arm.actuator.length)
                .map(|(a, b)| format!("[{a}, {b}]"))
                .collect();
            Error::invalid(
                "placement.pairs",
                format!(
                    "the fast design cannot stabilise the arm with pairs over {} m: {reason}",
                    if spans.is_empty() {
                        "(none)".to_string()
                    } else {
                        spans.join(", ")
                    }
                ),
            )
        }
        other => other,
    }
}

/// The observer block of simulation.json: the sampled model and noise covariances the
/// gain was computed from (`a_d`, `b_d`, `c_d`, `d_d`, `w`, `v`), the gain `l`, its form,
/// the Riccati residual, the error poles' radius and the RMS estimation errors — enough to
/// recompute the gain from the file; `locked`: the same matrices of the filter of the
/// locked beam that takes over after a braked stop (null when the sensors cannot observe
/// the locked beam).
fn observer_json(o: &ObserverRun) -> serde_json::Value {
    let m = |a: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..a.nrows())
            .map(|i| a.row(i).iter().copied().collect())
            .collect()
    };
    let e = &o.estimator;
    let locked = o.locked.as_ref().map(|k| {
        json!({
            "state": "[q_1..q_n, q_1'..q_n'] of the locked beam",
            "a_d": m(k.a_d()),
            "b_d": m(k.b_d()),
            "c_d": m(k.c_d()),
            "d_d": m(k.d_d()),
            "w": m(k.w()),
            "v": m(k.v()),
            "l": m(k.l()),
            "riccati_residual": k.riccati_residual(),
            "error_poles_radius": spectral_radius(&k.error_transition()),
        })
    });
    json!({
        "form": e.form().to_string(),
        "form_note": "current: x̄ = A x̂⁻ + B u⁻, x̂ = x̄ + L (y − C x̄ − D u⁻); L = P Cᵀ (C P Cᵀ + V)⁻¹, P from the filter DARE",
        "state": "[theta, q_1..q_n, theta', q_1'..q_n'] of the controller's model",
        "inputs": "[tau, U_1..U_p]",
        "a_d": m(e.a_d()),
        "b_d": m(e.b_d()),
        "c_d": m(e.c_d()),
        "d_d": m(e.d_d()),
        "w": m(e.w()),
        "v": m(e.v()),
        "l": m(e.l()),
        "p": m(e.covariance()),
        "riccati_residual": e.riccati_residual(),
        "error_poles_radius": o.error_radius,
        "rms_tip_estimation_error_m": o.error.rms_tip_m,
        "rms_angle_estimation_error_rad": o.error.rms_angle_rad,
        "rms_rate_estimation_error_rad_s": o.error.rms_rate_rad_s,
        "locked": locked,
    })
}

impl SimulationReport {
    /// Runs `controller` (and `compare`, if any) on the study's arm and layout, recording
    /// at most `max_rows` control samples (evenly spaced; at least 1) plus the final state.
    ///
    /// Errors: bad settings (e.g. `control.lqr.q` of the wrong length for the paper
    /// preset, `placement.pairs` with a mode no input reaches) as bad input; a diverged
    /// simulation as [`Error::SimulationDiverged`].
    pub fn run(
        study: &Study,
        controller: ControllerKind,
        compare: Option<ControllerKind>,
        max_rows: usize,
    ) -> Result<Self> {
        let mut solver = ModalSolver::new();
        let (plant, modes) = plant_and_modes(study, &study.layout, &mut solver)?;
        let n = study.modes.count;
        let model = plant.truncated(n.min(plant.modes()));
        let split = SlowFastSplit::new(&model);
        let needs_design = |k: ControllerKind| k == ControllerKind::Composite;
        // The fast design of whichever run is composite (reported in simulation.json).
        let design = if needs_design(controller) || compare.is_some_and(needs_design) {
            Some(composite_design(study, &plant).map_err(|e| layout_error(e, study))?)
        } else {
            None
        };
        let (a_f, b_f) = match &design {
            Some(d) => (d.a_f.clone(), d.b_f.clone()),
            None => split.fast_subsystem(&model, FastState::Physical),
        };
        let settings = RunSettings::from_study(study);
        let samples = settings.samples();
        let every = samples.div_ceil(PLOT_ROWS).max(1);
        let csv_every = samples.div_ceil(max_rows.max(1)).max(1).div_ceil(every);
        let mut sim = Simulator::new();
        sim.set_strain_probes(Some(strain_probes(study, &study.layout, &plant, &modes)));
        let moves: MoveCheck = move_check(study, &plant);
        let mut one = |kind: ControllerKind| -> Result<SimRun> {
            // Designed once: a design error names the layout, then the run uses it.
            let mut c =
                build_controller(kind, study, &plant).map_err(|e| layout_error(e, study))?;
            let mut history = TimeHistory::new(every);
            let run = closed_loop_with(
                study,
                &plant,
                Some((&study.layout, &modes)),
                c.as_mut(),
                &mut sim,
                Some(&mut history),
                layout_index(&study.layout),
            )?;
            let validity = assess_run(study, &run.metrics, &sim);
            Ok(SimRun {
                controller: kind,
                metrics: run.metrics,
                history,
                observer: run.observer,
                validity,
            })
        };
        let main = one(controller)?;
        let compare = compare.map(&mut one).transpose()?;
        let mut warnings = design
            .as_ref()
            .map(|d| d.warnings.clone())
            .unwrap_or_default();
        warnings.extend(crate::workflow::boundary_note(study));
        warnings.extend(moves.warning());
        for r in std::iter::once(&main).chain(compare.as_ref()) {
            if !r.validity.valid {
                warnings.push(format!(
                    "{}: run outside the physical limits ([limits]): {}",
                    r.controller,
                    r.validity.summary()
                ));
            }
            let rho = r.metrics.loop_spectral_radius;
            // Radii up to 1 + MARGINAL_RADIUS_TOL are marginal, not unstable (an undamped arm
            // that no input reaches after a braked stop): the margin of the sweeps' check.
            if rho > 1.0 + MARGINAL_RADIUS_TOL {
                warnings.push(format!(
                    "{}: loop spectral radius {} > 1: the linearised sampled loop is unstable; metrics that look good are luck",
                    r.controller,
                    radius_text(rho)
                ));
            }
            if let Some(after) = r.metrics.loop_spectral_radius_after_stop {
                if after > 1.0 + MARGINAL_RADIUS_TOL {
                    warnings.push(format!(
                        "{}: loop spectral radius after the braked stop {} > 1 (unstable)",
                        r.controller,
                        radius_text(after)
                    ));
                }
            }
        }
        let beam_length = study.arm.beam.length;
        let strain_x: Vec<f64> = (0..STRAIN_POINTS)
            .map(|i| beam_length * i as f64 / (STRAIN_POINTS - 1) as f64)
            .collect();
        let strain_shapes = (0..plant.modes())
            .map(|k| {
                strain_x
                    .iter()
                    .map(|&x| plant.half_thickness * modes.shape_at(k, x).curvature)
                    .collect()
            })
            .collect();
        Ok(SimulationReport {
            study: study.name.clone(),
            placement: study.layout.starts().to_vec(),
            pair_length: study.arm.actuator.length,
            beam_length,
            plant_modes: plant.modes(),
            controller_modes: model.modes(),
            epsilon: split.epsilon,
            kappa: plant.kappa,
            g_q: plant.g_q.clone(),
            g_theta: plant.g_theta.clone(),
            a_f,
            b_f,
            design,
            lqr: study.control.lqr.lqr,
            preset: match study.control.lqr.preset {
                LqrPreset::Paper => "paper",
                LqrPreset::Bryson => "bryson",
            },
            fast_design: match study.control.lqr.fast_design {
                FastDesign::Decoupled => "decoupled",
                FastDesign::Coupled => "coupled",
            },
            control_rate_hz: study.simulation.control_rate,
            separation_ratio: study.control.smc.lambda * split.epsilon,
            limits: (study.control.max_torque, study.arm.actuator.max_voltage),
            t_end: study.trajectory.t_end,
            brake: study.simulation.brake,
            warnings,
            csv_every,
            main,
            compare,
            strain_x,
            strain_shapes,
        })
    }

    /// The name of `run`'s controller, with the preset and fast design for `composite`
    /// (e.g. `composite (bryson, coupled)`).
    pub fn run_label(&self, run: &SimRun) -> String {
        if run.controller == ControllerKind::Composite {
            format!("{} ({}, {})", run.controller, self.preset, self.fast_design)
        } else {
            run.controller.to_string()
        }
    }

    /// Control samples between two rows of `simulation.csv`.
    pub fn history_every(&self) -> usize {
        self.main.history.every * self.csv_every
    }

    /// The time history of `run` as a CSV table (docs/formats.md#time-history columns): every
    /// [`Self::csv_every`]-th recorded row and the final state.
    pub fn history_csv(&self, run: &SimRun) -> CsvTable {
        let mut t = CsvTable::new(run.history.columns());
        let last = run.history.len().saturating_sub(1);
        for (i, r) in run.history.rows().enumerate() {
            if i % self.csv_every == 0 || i == last {
                t.push_f64(r);
            }
        }
        t
    }

    /// Surface strain `ε(x_j, t)` (-) of history row `i` of `run` on [`Self::strain_x`].
    pub fn strain_row(&self, run: &SimRun, i: usize) -> Vec<f64> {
        let row = run.history.row(i);
        let p = self.placement.len();
        let q = &row[10 + p..10 + p + self.plant_modes];
        (0..self.strain_x.len())
            .map(|j| {
                self.strain_shapes
                    .iter()
                    .zip(q)
                    .map(|(s, qk)| s[j] * qk)
                    .sum()
            })
            .collect()
    }

    /// `simulation.json` (see the module docs).
    pub fn json(&self) -> Value {
        let d = self.design.as_ref();
        let metrics = |m: &Metrics| serde_json::to_value(m).expect("metrics serialise");
        let mut v = json!({
            "study": self.study,
            "controller": self.main.controller.to_string(),
            "placement_m": self.placement,
            "plant_modes": self.plant_modes,
            "controller_modes": self.controller_modes,
            "epsilon": self.epsilon,
            "kappa": self.kappa,
            "g_q": rows(&self.g_q),
            "g_theta": self.g_theta.iter().copied().collect::<Vec<f64>>(),
            "a_f": rows(&self.a_f),
            "b_f": rows(&self.b_f),
            "lqr": d.map(|_| match self.lqr {
                LqrKind::Discrete => "discrete",
                LqrKind::Continuous => "continuous",
            }),
            "control_rate_hz": self.control_rate_hz,
            "preset": d.map(|_| self.preset),
            "fast_design": d.map(|_| self.fast_design),
            "q": d.map(|d| rows(&d.q)),
            "r": d.map(|d| rows(&d.r)),
            "k_f": d.map(|d| rows(&d.k_f)),
            "riccati_residual": d.map(|d| d.riccati_residual),
            "loop_spectral_radius": self.main.metrics.loop_spectral_radius,
            "separation_ratio": self.separation_ratio,
            "history_every_samples": self.history_every(),
            "brake": self.brake,
            "warnings": self.warnings,
            "metrics": metrics(&self.main.metrics),
            "feedback": if self.main.observer.is_some() { "output" } else { "state" },
            "observer": self.main.observer.as_ref().map(observer_json),
            "validity": self.main.validity,
        });
        if let Some(c) = &self.compare {
            v["compare"] = json!({
                "controller": c.controller.to_string(),
                "loop_spectral_radius": c.metrics.loop_spectral_radius,
                "metrics": metrics(&c.metrics),
                "observer": c.observer.as_ref().map(observer_json),
                "validity": c.validity,
            });
        }
        v
    }

    /// The metrics table (both controllers side by side with `--compare`), with the
    /// warnings below it.
    pub fn table(&self) -> String {
        let runs: Vec<&SimRun> = std::iter::once(&self.main)
            .chain(self.compare.as_ref())
            .collect();
        let mut s = String::new();
        let pairs: Vec<String> = self.placement.iter().map(|a| format!("{a}")).collect();
        let _ = writeln!(
            s,
            "Closed loop, pairs at [{}] m, {} plant modes ({} in the controller), {} Hz, λε = {:.3}",
            pairs.join(", "),
            self.plant_modes,
            self.controller_modes,
            self.control_rate_hz,
            self.separation_ratio
        );
        if runs
            .iter()
            .any(|r| r.controller == ControllerKind::Composite)
        {
            let _ = writeln!(
                s,
                "composite: preset {}, fast design {}",
                self.preset, self.fast_design
            );
        }
        let labels: Vec<String> = runs.iter().map(|r| r.controller.to_string()).collect();
        let w = 14;
        let _ = write!(s, "{:<28}", "metric");
        for l in &labels {
            let _ = write!(s, "  {l:>w$}");
        }
        if runs.len() == 2 {
            let _ = write!(s, "  {:>10}", "ratio");
        }
        s.push('\n');
        type Get = fn(&Metrics) -> f64;
        let lines: [(&str, Get); 15] = [
            ("J_vib (J s)", |m| m.j_vib),
            ("J_res (J s)", |m| m.j_res),
            ("J_qs (J s)", |m| m.j_qs),
            ("RMS error (rad)", |m| m.rms_error_rad),
            ("max error (rad)", |m| m.max_error_rad),
            ("final error (rad)", |m| m.final_error_rad),
            ("residual tip (m)", |m| m.residual_tip_m),
            ("settling time (s)", |m| m.settling_time_s),
            ("RMS tip (m)", |m| m.rms_tip_m),
            ("peak torque (N m)", |m| m.peak_torque_nm),
            ("peak voltage (V)", |m| m.peak_voltage_v),
            ("control energy (V² s)", |m| m.control_energy_v2s),
            ("saturation (fraction)", |m| m.saturation_fraction),
            ("chatter (fraction)", |m| m.chatter_fraction),
            ("loop spectral radius", |m| m.loop_spectral_radius),
        ];
        for (name, get) in lines {
            let _ = write!(s, "{name:<28}");
            for r in &runs {
                let _ = write!(s, "  {:>w$}", format!("{:.4e}", get(&r.metrics)));
            }
            if runs.len() == 2 {
                let (a, b) = (get(&runs[0].metrics), get(&runs[1].metrics));
                if b.abs() > 0.0 {
                    let _ = write!(s, "  {:>10.3}", a / b);
                } else {
                    let _ = write!(s, "  {:>10}", "-");
                }
            }
            s.push('\n');
        }
        for r in &runs {
            if let Some(v) = r.metrics.loop_spectral_radius_after_stop {
                let _ = writeln!(
                    s,
                    "{}: loop spectral radius after the stop {}",
                    r.controller,
                    radius_text(v)
                );
            }
        }
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        s
    }

    /// Writes `simulation.csv`, `simulation_compare.csv` (with a comparison run),
    /// `simulation.json` and (with the `plot` feature) `simulation.png` into `dir`
    /// (which must exist), each atomically.
    pub fn write_files(&self, dir: &Path) -> Result<()> {
        self.history_csv(&self.main)
            .write(&dir.join("simulation.csv"))?;
        if let Some(c) = &self.compare {
            self.history_csv(c)
                .write(&dir.join("simulation_compare.csv"))?;
        }
        let json = serde_json::to_string_pretty(&self.json()).expect("JSON of plain data");
        write_atomic(&dir.join("simulation.json"), json.as_bytes())?;
        #[cfg(feature = "plot")]
        crate::plot::simulate::plot(self, &dir.join("simulation.png"))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulate_request_works() {
        let request = SimulateRequest {
            preset: Some(LqrPreset::Paper),
            plant_modes: Some(3),
            brake: true,
            duration: Some(2.5),
            ..SimulateRequest::default()
        };
        let study = request.load_study(None, &Overrides::default()).unwrap();
        assert_eq!(study.control.lqr.preset, LqrPreset::Paper);
        assert_eq!(study.modes.plant, 3);
        assert!(study.simulation.brake);
        assert!((study.simulation.duration - 2.5).abs() < 1e-15);
        // Unset options leave the reference study's values.
        let reference = SimulateRequest::default()
            .load_study(None, &Overrides::default())
            .unwrap();
        let loaded = crate::config::load_study(None, &Overrides::default()).unwrap();
        assert_eq!(reference, loaded);
    }

    #[test]
    fn simulate_request_captures_errors() {
        // A bad value set by an option is reported under its flag, not the study key.
        let request = SimulateRequest {
            duration: Some(-1.0),
            plant_modes: Some(1),
            ..SimulateRequest::default()
        };
        let err = request
            .load_study(None, &Overrides::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("--duration"), "{err}");
        assert!(err.contains("--plant-modes"), "{err}");
        assert!(!err.contains("simulation.duration"), "{err}");
    }
}
