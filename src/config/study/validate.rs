//! Validation of a raw study into a checked [`Study`], all errors at once.

use std::cell::RefCell;
use std::path::Path;

use super::{KappaFile, Needs, StudyFile, COMMAND_LINE, MAX_ELEMENTS, MAX_MODES};
use crate::error::{Error, Result};
use crate::model::{
    Actuator, ActuatorDynamics, Arm, Beam, BrysonScales, ControlSettings, Encoder, Hub, KappaModel,
    Layout, LqrPreset, LqrSettings, MeshSettings, ModeCounts, PztSettings, SensorSettings,
    SimulationSettings, SmcSettings, StrainGauges, Study, Tip, TipAccelerometer,
    TrajectorySettings,
};

impl StudyFile {
    /// [`StudyFile::resolve`] with everything needed ([`Needs::ALL`]).
    pub fn into_study(self, file: &str) -> Result<Study> {
        self.resolve(file, Needs::ALL)
    }

    /// Validates what a command uses (`needs`) and builds the checked [`Study`]. `file`
    /// names the source in error messages; an unset `name` is the file's stem.
    ///
    /// All errors are reported at once: one is an [`Error::Study`], several are an
    /// [`Error::StudyErrors`] (one line each). Where a valid value exists, the reason
    /// suggests one.
    ///
    /// Defaults that follow the study: `modes.plant` = `modes.count`; `simulation.step` =
    /// 1e-4 s if it divides the control period, else the nearest step that does;
    /// `control.lqr.preset` = `"bryson"` with scales from the arm ([`BrysonScales`]).
    ///
    /// Rules, always: every number finite; lengths, densities, moduli, hub inertia,
    /// voltage and torque limits, gains that scale a term (λ, k1, k2, r_τ, r_U, Bryson
    /// scales), duration, control rate > 0; tip mass, tip rotary inertia, hub radius,
    /// min_gap, δ, k3, boundary layer, Q entries, rate gain ≥ 0; `actuator.d31 ≠ 0`;
    /// `actuator.length ≤ beam.length`; `1 ≤ mesh.elements ≤ MAX_ELEMENTS`;
    /// `1 ≤ modes.count ≤ modes.plant ≤ min(2·mesh.elements, MAX_MODES)`;
    /// `0 ≤ damping.ratio < 1`; `t_end > 0`. With `needs.layout`: the pairs lie on the
    /// beam and do not overlap ([`Layout::validate`]). With `needs.simulation`:
    /// `step > 0` divides `1/control_rate` ([`DIVIDES_TOL`](crate::model::DIVIDES_TOL) relative) and `initial_q` is
    /// no longer than `modes.plant`. With `needs.controller` and `preset = "paper"`: `q`
    /// has `2·modes.count` entries.
    pub fn resolve(self, file: &str, needs: Needs) -> Result<Study> {
        let c = Checker {
            file,
            overridden: &self.overridden,
            errors: RefCell::new(Vec::new()),
        };
        let name = match &self.name {
            Some(n) => {
                if !valid_name(n) {
                    c.push(
                        "name",
                        format!(
                            "{n:?} cannot be used as a folder name (non-empty, no '/', '\\', no leading '.')"
                        ),
                    );
                }
                n.clone()
            }
            None => name_from_file(file),
        };
        let b = &self.beam;
        let beam = Beam {
            length: c.positive("beam.length", b.length),
            width: c.positive("beam.width", b.width),
            thickness: c.positive("beam.thickness", b.thickness),
            density: c.positive("beam.density", b.density),
            youngs_modulus: c.positive("beam.youngs_modulus", b.youngs_modulus),
        };
        let hub = Hub {
            inertia: c.positive("hub.inertia", self.hub.inertia),
            radius: c.non_negative("hub.radius", self.hub.radius),
        };
        let tip = Tip {
            mass: c.non_negative("tip.mass", self.tip.mass),
            rotary_inertia: c.non_negative("tip.rotary_inertia", self.tip.rotary_inertia),
        };
        let p = &self.actuator;
        let d31 = c.finite("actuator.d31", p.d31);
        if d31.is_finite() && d31.abs() < f64::MIN_POSITIVE {
            c.push(
                "actuator.d31",
                "must not be zero (the pairs would do nothing)",
            );
        }
        let actuator = Actuator {
            length: c.positive("actuator.length", p.length),
            width: c.positive("actuator.width", p.width),
            thickness: c.positive("actuator.thickness", p.thickness),
            density: c.positive("actuator.density", p.density),
            youngs_modulus: c.positive("actuator.youngs_modulus", p.youngs_modulus),
            d31,
            max_voltage: c.positive("actuator.max_voltage", p.max_voltage),
            kappa_model: match p.kappa_model {
                KappaFile::Paper => KappaModel::Paper,
                KappaFile::BlockForce => KappaModel::BlockForce,
                KappaFile::Value(v) => KappaModel::Value(c.positive("actuator.kappa_model", v)),
            },
            end_loss: c.non_negative("actuator.end_loss", p.end_loss),
        };
        if c.is_clean() && 2.0 * actuator.end_loss >= actuator.length {
            c.push(
                "actuator.end_loss",
                format!(
                    "{} m at each free end leaves no active length of the {} m patch; use \
                     0 ≤ actuator.end_loss < {} m (the 3-D figure is {:.4} m)",
                    actuator.end_loss,
                    actuator.length,
                    0.5 * actuator.length,
                    actuator.reference_end_loss()
                ),
            );
        }
        if c.is_clean() && actuator.length > beam.length {
            c.push(
                "actuator.length",
                format!(
                    "the patch ({} m) is longer than the beam ({} m); use actuator.length ≤ {} m",
                    actuator.length, beam.length, beam.length
                ),
            );
        }
        let arm = Arm {
            beam,
            hub,
            tip,
            actuator,
        };
        let arm_ok = c.is_clean();

        let min_gap = c.non_negative("placement.min_gap", self.placement.min_gap);
        let pairs_set = self.placement.pairs.is_some();
        let pairs = self
            .placement
            .pairs
            .clone()
            .unwrap_or_else(|| Study::default().layout.starts().to_vec());
        for (i, &a) in pairs.iter().enumerate() {
            if !a.is_finite() {
                c.push(
                    "placement.pairs",
                    format!("pair {} start {a} is not a finite number", i + 1),
                );
            }
        }
        let layout = Layout::new(pairs.clone());
        if needs.layout && arm_ok && c.is_clean() {
            if let Err(e) = layout.validate(&arm, min_gap) {
                let reason = match e {
                    Error::InvalidParameter { reason, .. } => reason,
                    other => other.to_string(),
                };
                let hint = match fitting_layout(&arm, pairs.len(), min_gap) {
                    Some(f) => format!("e.g. placement.pairs = {f:?}"),
                    None => "e.g. placement.pairs = [] (the bare beam)".into(),
                };
                if pairs_set {
                    c.push("placement.pairs", format!("{reason}; {hint}"));
                } else {
                    c.push(
                        "placement.pairs",
                        format!(
                            "the default layout {pairs:?} does not fit this arm ({reason}); this command uses a layout: set placement.pairs in the study or pass --placement, {hint}"
                        ),
                    );
                }
            }
        }

        let elements = self.mesh.elements;
        if !(1..=MAX_ELEMENTS).contains(&elements) {
            c.push(
                "mesh.elements",
                format!(
                    "must be between 1 and {MAX_ELEMENTS} (got {elements}); use e.g. mesh.elements = 100"
                ),
            );
        }
        let mesh = MeshSettings {
            elements,
            boundary: self.mesh.boundary,
        };
        let count = self.modes.count;
        let plant_set = self.modes.plant.is_some();
        let plant = self.modes.plant.unwrap_or(count);
        if count < 1 {
            c.push(
                "modes.count",
                "must be at least 1; use e.g. modes.count = 2",
            );
        }
        if plant < count {
            c.push(
                "modes.plant",
                format!(
                    "must be at least modes.count = {count} (got {plant}); use modes.plant = {count}, or leave it out (it follows modes.count)"
                ),
            );
        }
        if count > MAX_MODES {
            c.push(
                "modes.count",
                format!("must be at most {MAX_MODES} (got {count})"),
            );
        } else if plant > MAX_MODES {
            c.push(
                "modes.plant",
                format!("must be at most {MAX_MODES} (got {plant})"),
            );
        }
        if count >= 1
            && plant <= MAX_MODES
            && (1..=MAX_ELEMENTS).contains(&elements)
            && plant > 2 * elements
        {
            {
                let need = plant.div_ceil(2);
                let (key, what) = if plant_set && plant > count {
                    ("modes.plant", "modes.plant")
                } else if c.is_set(&self, "mesh.elements") && !c.is_set(&self, "modes.count") {
                    ("mesh.elements", "modes.count")
                } else {
                    ("modes.count", "modes.count")
                };
                c.push(
                    key,
                    format!(
                        "{plant} modes need more than {elements} element{} (at most 2 modes per element); use {what} ≤ {} or mesh.elements ≥ {need}",
                        if elements == 1 { "" } else { "s" },
                        2 * elements
                    ),
                );
            }
        }
        let damping_ratio = c.finite("damping.ratio", self.damping.ratio);
        if damping_ratio.is_finite() && !(0.0..1.0).contains(&damping_ratio) {
            c.push(
                "damping.ratio",
                format!("must satisfy 0 <= ratio < 1 (got {damping_ratio}); use e.g. damping.ratio = 0.01"),
            );
        }
        let trajectory = TrajectorySettings {
            theta0: c.finite("trajectory.theta0", self.trajectory.theta0),
            theta_end: c.finite("trajectory.theta_end", self.trajectory.theta_end),
            t_end: c.positive("trajectory.t_end", self.trajectory.t_end),
        };

        let s = &self.simulation;
        let duration = c.positive("simulation.duration", s.duration);
        let control_rate = c.positive("simulation.control_rate", s.control_rate);
        let rate_ok = control_rate.is_finite() && control_rate > 0.0;
        let step = match s.step {
            Some(step) => {
                let step = c.positive("simulation.step", step);
                if needs.simulation
                    && rate_ok
                    && step.is_finite()
                    && step > 0.0
                    && !SimulationSettings::divides(step, control_rate)
                {
                    let period = 1.0 / control_rate;
                    let near = SimulationSettings::nearest_dividing_step(step, control_rate);
                    c.push(
                        "simulation.step",
                        format!(
                            "{step} s must divide the control period 1/control_rate = {period} s (ratio {}); use simulation.step = {near} (= {period}/{})",
                            period / step,
                            (period / near).round()
                        ),
                    );
                }
                step
            }
            None if rate_ok => SimulationSettings::default_step(control_rate),
            None => SimulationSettings::REFERENCE_STEP,
        };
        for (i, &q) in s.initial_q.iter().enumerate() {
            c.finite_at("simulation.initial_q", i, q);
        }
        if needs.simulation && s.initial_q.len() > plant {
            c.push(
                "simulation.initial_q",
                format!(
                    "has {} entries but the plant has modes.plant = {plant} modes; give at most {plant} entries, or set modes.plant = {}",
                    s.initial_q.len(),
                    s.initial_q.len()
                ),
            );
        }
        let simulation = SimulationSettings {
            duration,
            step,
            control_rate,
            initial_q: s.initial_q.clone(),
            initial_rate: c.finite("simulation.initial_rate", s.initial_rate),
            brake: s.brake,
            integrator: s.integrator,
        };

        let k = &self.control;
        let max_torque = c.positive("control.max_torque", k.max_torque);
        let smc = SmcSettings {
            lambda: c.positive("control.smc.lambda", k.smc.lambda),
            delta: c.non_negative("control.smc.delta", k.smc.delta),
            k1: c.positive("control.smc.k1", k.smc.k1),
            k2: c.positive("control.smc.k2", k.smc.k2),
            k3: c.non_negative("control.smc.k3", k.smc.k3),
            boundary_layer: c.non_negative("control.smc.boundary_layer", k.smc.boundary_layer),
        };
        let l = &k.lqr;
        let preset = l.preset.unwrap_or(LqrPreset::Bryson);
        let q_set = l.q.is_some();
        let q =
            l.q.clone()
                .unwrap_or_else(|| LqrSettings::default().q.clone());
        for (i, &v) in q.iter().enumerate() {
            let v = c.finite_at("control.lqr.q", i, v);
            if v < 0.0 {
                c.push(
                    "control.lqr.q",
                    format!(
                        "entry {} is negative ({v}); Q must be positive semidefinite",
                        i + 1
                    ),
                );
            }
        }
        if needs.controller && preset == LqrPreset::Paper && count >= 1 && q.len() != 2 * count {
            let order = "ordered as the fast state: the tip deflections of modes 1..n (m), then their rates (m/s)";
            let key = if q_set || !c.is_set(&self, "control.lqr.preset") {
                "control.lqr.q"
            } else {
                "control.lqr.preset"
            };
            c.push(
                key,
                format!(
                    "q has {} entries but preset = \"paper\" needs 2 x modes.count = {}; give {} entries ({order}), or use preset = \"bryson\" (weights from the arm, any mode count)",
                    q.len(),
                    2 * count,
                    2 * count
                ),
            );
        }
        let scales = BrysonScales::for_arm(&arm, max_torque);
        let lqr = LqrSettings {
            preset,
            q,
            r_torque: c.positive("control.lqr.r_torque", l.r_torque),
            r_voltage: c.positive("control.lqr.r_voltage", l.r_voltage),
            bryson_tip: match l.bryson_tip {
                Some(v) => c.positive("control.lqr.bryson_tip", v),
                None => scales.tip,
            },
            bryson_torque: match l.bryson_torque {
                Some(v) => c.positive("control.lqr.bryson_torque", v),
                None => scales.torque,
            },
            bryson_voltage: match l.bryson_voltage {
                Some(v) => c.positive("control.lqr.bryson_voltage", v),
                None => scales.voltage,
            },
            bryson_scale: c.positive("control.lqr.bryson_scale", l.bryson_scale),
            lqr: l.lqr,
            fast_state: l.fast_state,
            fast_design: l.fast_design,
        };
        let control = ControlSettings {
            piezo_hub_coupling: k.piezo_hub_coupling,
            max_torque,
            smc,
            lqr,
            pzt: match k.pzt.rate_gain {
                Some(v) => PztSettings {
                    rate_gain: c.non_negative("control.pzt.rate_gain", v),
                },
                None => PztSettings::for_arm(&arm),
            },
            feedback: k.feedback,
        };

        let a = &self.actuator;
        let drives = ActuatorDynamics {
            motor_bandwidth_hz: c.non_negative("actuator.motor_bandwidth", a.motor_bandwidth),
            pzt_bandwidth_hz: c.non_negative("actuator.amplifier_bandwidth", a.amplifier_bandwidth),
            pzt_slew_rate: c.non_negative("actuator.slew_rate", a.slew_rate),
        };
        let sf = &self.sensors;
        let sensors = SensorSettings {
            encoder: Some(Encoder {
                counts_per_rev: c.non_negative("sensors.encoder_counts", sf.encoder_counts),
                noise: c.non_negative("sensors.encoder_noise", sf.encoder_noise),
            }),
            gauges: Some(StrainGauges {
                positions: sf.gauge_positions.clone(),
                noise: c.non_negative("sensors.gauge_noise", sf.gauge_noise),
            }),
            accelerometer: sf.accelerometer.then_some(TipAccelerometer {
                noise: sf.accelerometer_noise,
            }),
            torque_disturbance: c.non_negative("sensors.torque_disturbance", sf.torque_disturbance),
            voltage_disturbance: c
                .non_negative("sensors.voltage_disturbance", sf.voltage_disturbance),
        };
        c.non_negative("sensors.accelerometer_noise", sf.accelerometer_noise);
        if let Some(x) = &sf.gauge_positions {
            for (i, &v) in x.iter().enumerate() {
                let v = c.finite_at("sensors.gauge_positions", i, v);
                if v.is_finite() && !(0.0..=arm.beam.length).contains(&v) {
                    c.push(
                        "sensors.gauge_positions",
                        format!(
                            "entry {} ({v} m) is not on the beam [0, {}] m",
                            i + 1,
                            arm.beam.length
                        ),
                    );
                }
            }
        }

        for (key, reason) in self.limits.problems() {
            c.push(key, reason);
        }
        c.finish()?;
        Ok(Study {
            name,
            arm,
            layout,
            min_gap,
            mesh,
            modes: ModeCounts { count, plant },
            damping_ratio,
            trajectory,
            simulation,
            control,
            sensors,
            sensor_seed: sf.seed,
            drives,
            limits: self.limits,
        })
    }
}

impl TryFrom<StudyFile> for Study {
    type Error = Error;
    /// [`StudyFile::into_study`] with the source named `study`.
    fn try_from(raw: StudyFile) -> Result<Study> {
        raw.into_study("study")
    }
}

/// True for a name usable as a results folder: non-empty, no path separator, no leading
/// dot, no control character.
fn valid_name(n: &str) -> bool {
    !(n.is_empty()
        || n.starts_with('.')
        || n.contains(['/', '\\'])
        || n.chars().any(char::is_control))
}

/// The name of an unnamed study: the stem of its file (`my-arm.toml` → `my-arm`), or
/// `study` when the source has no usable stem.
fn name_from_file(file: &str) -> String {
    Path::new(file)
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| valid_name(s) && !s.starts_with('<'))
        .unwrap_or("study")
        .to_string()
}

/// A layout of `pairs` pairs (or fewer, down to none) that fits `arm` with gap `min_gap`:
/// the pairs spread evenly from the root to the tip, starts rounded down to 0.1 mm.
fn fitting_layout(arm: &Arm, pairs: usize, min_gap: f64) -> Option<Vec<f64>> {
    let span = arm.beam.length - arm.actuator.length;
    if span < 0.0 {
        return None;
    }
    (1..=pairs.max(1)).rev().find_map(|p| {
        let pitch = if p == 1 { 0.0 } else { span / (p - 1) as f64 };
        let exact: Vec<f64> = (0..p).map(|i| i as f64 * pitch).collect();
        let rounded: Vec<f64> = exact.iter().map(|a| (a * 1e4).floor() / 1e4).collect();
        [rounded, exact]
            .into_iter()
            .find(|s| Layout::new(s.clone()).validate(arm, min_gap).is_ok())
    })
}

/// Collects errors and checks numbers; maps keys set by an override to the flag. A check
/// that fails records its error and returns the value as given, so that validation goes
/// on and every error is reported.
struct Checker<'a> {
    file: &'a str,
    overridden: &'a [(&'static str, &'static str)],
    errors: RefCell<Vec<Error>>,
}

impl Checker<'_> {
    fn push(&self, key: &str, reason: impl Into<String>) {
        let e = match self.overridden.iter().find(|(k, _)| *k == key) {
            Some((_, flag)) => Error::Study {
                file: COMMAND_LINE.into(),
                key: (*flag).into(),
                reason: reason.into(),
            },
            None => Error::Study {
                file: self.file.into(),
                key: key.into(),
                reason: reason.into(),
            },
        };
        self.errors.borrow_mut().push(e);
    }

    fn is_clean(&self) -> bool {
        self.errors.borrow().is_empty()
    }

    /// True when the study file or a flag set `key`.
    fn is_set(&self, raw: &StudyFile, key: &str) -> bool {
        raw.set_keys.contains(key) || self.overridden.iter().any(|(k, _)| *k == key)
    }

    fn finish(self) -> Result<()> {
        let mut errors = self.errors.into_inner();
        match errors.len() {
            0 => Ok(()),
            1 => Err(errors.remove(0)),
            _ => Err(Error::StudyErrors(errors)),
        }
    }

    fn finite(&self, key: &str, v: f64) -> f64 {
        if !v.is_finite() {
            self.push(key, format!("must be a finite number (got {v})"));
        }
        v
    }

    fn finite_at(&self, key: &str, i: usize, v: f64) -> f64 {
        if !v.is_finite() {
            self.push(
                key,
                format!("entry {} must be a finite number (got {v})", i + 1),
            );
        }
        v
    }

    fn positive(&self, key: &str, v: f64) -> f64 {
        if !v.is_finite() {
            self.push(key, format!("must be a finite number (got {v})"));
        } else if v <= 0.0 {
            self.push(key, format!("must be positive (got {v})"));
        }
        v
    }

    fn non_negative(&self, key: &str, v: f64) -> f64 {
        if !v.is_finite() {
            self.push(key, format!("must be a finite number (got {v})"));
        } else if v < 0.0 {
            self.push(key, format!("must not be negative (got {v})"));
        }
        v
    }
}
