//! Study files (docs/formats.md#study-files): a raw [`StudyFile`] read by serde, turned into a checked
//! [`Study`] by [`StudyFile::into_study`].
//!
//! Precedence: reference defaults < study file < command-line [`Overrides`]. Overrides are
//! applied to the raw file *before* validation, so they are validated by the same rules; an
//! error caused by an override names the flag (e.g. `--elements`) instead of the key.
//!
//! Every key is optional and defaults to the reference study ([`Study::default`], which is
//! also what [`EMBEDDED_STUDY`] parses to). Unknown keys are errors. Every error is an
//! [`Error::Study`] naming the file, the TOML path of the key (e.g. `beam.length`) and the
//! reason; syntax and type errors also give the line.
//!
//! [`study_to_toml`] writes a checked study back as TOML (`study.resolved.toml`);
//! parsing that text gives the same study again.
//!
//! # Examples
//!
//! ```
//! use sfm_place::config::{parse_study, Overrides};
//! let mut raw = parse_study("[beam]\nlength = 0.5\n", "my.toml").unwrap();
//! raw.apply(&Overrides { elements: Some(40), ..Overrides::default() });
//! let study = raw.into_study("my.toml").unwrap();
//! assert_eq!(study.mesh.elements, 40);
//! assert!((study.arm.beam.length - 0.5).abs() < 1e-15);
//! ```

use std::cell::RefCell;
use std::collections::BTreeSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Param, Result};
use crate::model::{
    Actuator, ActuatorDynamics, Arm, Beam, Boundary, BrysonScales, ControlSettings, Encoder,
    FastDesign, FastState, FeedbackKind, Hub, IntegratorKind, KappaModel, Layout, Limits, LqrKind,
    LqrPreset, LqrSettings, MeshSettings, ModeCounts, PiezoHubCoupling, PztSettings,
    SensorSettings, SimulationSettings, SmcSettings, StrainGauges, Study, Tip, TipAccelerometer,
    TrajectorySettings,
};

/// Text of the reference study `studies/paper.toml`, used when no `--study` is given.
pub const EMBEDDED_STUDY: &str = include_str!("../../studies/paper.toml");

/// File name shown in messages about the embedded study.
pub const EMBEDDED_STUDY_NAME: &str = "<embedded paper study>";

/// File name shown in messages about a command-line override.
pub const COMMAND_LINE: &str = "command line";

/// Largest accepted `mesh.elements` ([`crate::fe::MAX_ELEMENTS`]).
pub const MAX_ELEMENTS: usize = crate::fe::MAX_ELEMENTS;

/// Largest accepted `modes.count` and `modes.plant` ([`crate::fe::MAX_MODES`]).
pub const MAX_MODES: usize = crate::fe::MAX_MODES;

/// Command-line values that override study keys (applied by [`StudyFile::apply`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--placement a1,a2,…` → `placement.pairs` (m).
    pub placement: Option<Vec<f64>>,
    /// `--elements N` → `mesh.elements`.
    pub elements: Option<usize>,
    /// `--boundary clamped|hub` → `mesh.boundary`.
    pub boundary: Option<Boundary>,
    /// `--modes N` → `modes.count` (as the key: `modes.plant` follows unless set).
    pub modes: Option<usize>,
    /// `--feedback state|output` → `control.feedback`.
    pub feedback: Option<FeedbackKind>,
}

/// The raw study file: every table of docs/formats.md#keys, every key optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudyFile {
    /// `name`; unset: the study file's stem.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// `[beam]`.
    pub beam: BeamFile,
    /// `[hub]`.
    pub hub: HubFile,
    /// `[tip]`.
    pub tip: TipFile,
    /// `[actuator]`.
    pub actuator: ActuatorFile,
    /// `[placement]`.
    pub placement: PlacementFile,
    /// `[mesh]`.
    pub mesh: MeshFile,
    /// `[modes]`.
    pub modes: ModesFile,
    /// `[damping]`.
    pub damping: DampingFile,
    /// `[trajectory]`.
    pub trajectory: TrajectoryFile,
    /// `[simulation]`.
    pub simulation: SimulationFile,
    /// `[control]` with `[control.smc]`, `[control.lqr]`, `[control.pzt]`.
    pub control: ControlFile,
    /// `[sensors]` (output feedback).
    pub sensors: SensorsFile,
    /// `[limits]`: bounds of a physically valid closed-loop run.
    pub limits: Limits,
    /// TOML keys set by command-line overrides, with the flag that set them.
    #[serde(skip)]
    overridden: Vec<(&'static str, &'static str)>,
    /// TOML paths of the keys the parsed text sets (e.g. `modes.count`).
    #[serde(skip)]
    set_keys: BTreeSet<String>,
}

/// `[beam]` keys (m, kg/m³, Pa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct BeamFile {
    pub length: f64,
    pub width: f64,
    pub thickness: f64,
    pub density: f64,
    pub youngs_modulus: f64,
}

/// `[hub]` keys (kg m², m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct HubFile {
    pub inertia: f64,
    pub radius: f64,
}

/// `[tip]` keys (kg, kg m²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct TipFile {
    pub mass: f64,
    pub rotary_inertia: f64,
}

/// `[actuator]` keys (m, kg/m³, Pa, m/V, V).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ActuatorFile {
    pub length: f64,
    pub width: f64,
    pub thickness: f64,
    pub density: f64,
    pub youngs_modulus: f64,
    pub d31: f64,
    pub max_voltage: f64,
    pub kappa_model: KappaFile,
    /// Actuated length lost at each free patch end (m); 0 = geometric span.
    pub end_loss: f64,
    /// Motor torque (current-loop) bandwidth (Hz); 0 = ideal.
    pub motor_bandwidth: f64,
    /// PZT amplifier bandwidth (Hz); 0 = ideal.
    pub amplifier_bandwidth: f64,
    /// PZT amplifier slew-rate limit (V/s); 0 = none.
    pub slew_rate: f64,
}

/// `[sensors]` keys (used with `control.feedback = "output"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SensorsFile {
    /// Encoder counts per revolution (0 = no quantisation).
    pub encoder_counts: f64,
    /// Extra white noise on the encoder angle (rad, 1σ).
    pub encoder_noise: f64,
    /// Unset: one gauge under the centre of each pair.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gauge_positions: Option<Vec<f64>>,
    /// Gauge noise (strain, 1σ).
    pub gauge_noise: f64,
    /// A tip accelerometer.
    pub accelerometer: bool,
    /// Accelerometer noise (m/s², 1σ).
    pub accelerometer_noise: f64,
    /// Estimator process noise on the hub torque (N m, 1σ).
    pub torque_disturbance: f64,
    /// Estimator process noise on each pair voltage (V, 1σ).
    pub voltage_disturbance: f64,
    /// Seed of the measurement noise.
    pub seed: u64,
}

impl Default for SensorsFile {
    fn default() -> Self {
        StudyFile::default().sensors
    }
}

/// `actuator.kappa_model`: `"paper"`, `"block-force"` or a number (N m/V).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KappaFile {
    /// `"paper"`.
    Paper,
    /// `"block-force"`.
    BlockForce,
    /// A number κ (N m/V), not yet checked.
    Value(f64),
}

impl Serialize for KappaFile {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            KappaFile::Paper => s.serialize_str("paper"),
            KappaFile::BlockForce => s.serialize_str("block-force"),
            KappaFile::Value(v) => s.serialize_f64(*v),
        }
    }
}

impl<'de> Deserialize<'de> for KappaFile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = KappaFile;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"paper\", \"block-force\" or a number (N m/V)")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<KappaFile, E> {
                match v {
                    "paper" => Ok(KappaFile::Paper),
                    "block-force" => Ok(KappaFile::BlockForce),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> std::result::Result<KappaFile, E> {
                Ok(KappaFile::Value(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<KappaFile, E> {
                Ok(KappaFile::Value(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<KappaFile, E> {
                Ok(KappaFile::Value(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[placement]` keys (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PlacementFile {
    /// Unset: the reference layout (checked only by commands that use a layout).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pairs: Option<Vec<f64>>,
    pub min_gap: f64,
}

/// `[mesh]` keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct MeshFile {
    pub elements: usize,
    pub boundary: Boundary,
}

/// `[modes]` keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ModesFile {
    pub count: usize,
    /// Unset: `count`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plant: Option<usize>,
}

/// `[damping]` keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct DampingFile {
    pub ratio: f64,
}

/// `[trajectory]` keys (rad, s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct TrajectoryFile {
    pub theta0: f64,
    pub theta_end: f64,
    pub t_end: f64,
}

/// `[simulation]` keys (s, Hz, modal coordinates, rad/s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SimulationFile {
    pub duration: f64,
    /// Unset: [`SimulationSettings::default_step`] of `control_rate`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    pub control_rate: f64,
    pub initial_q: Vec<f64>,
    pub initial_rate: f64,
    pub brake: bool,
    pub integrator: IntegratorKind,
}

/// `[control]` keys and sub-tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ControlFile {
    pub piezo_hub_coupling: PiezoHubCoupling,
    pub max_torque: f64,
    pub smc: SmcFile,
    pub lqr: LqrFile,
    pub pzt: PztFile,
    pub feedback: FeedbackKind,
}

/// `[control.smc]` keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SmcFile {
    pub lambda: f64,
    pub delta: f64,
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub boundary_layer: f64,
}

/// `[control.lqr]` keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct LqrFile {
    /// Unset: [`LqrPreset::Bryson`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<LqrPreset>,
    /// Unset: the reference study's Q (two modes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    pub r_torque: f64,
    pub r_voltage: f64,
    /// Unset: derived from the arm ([`BrysonScales::for_arm`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bryson_tip: Option<f64>,
    /// Unset: derived from the torque limit ([`BrysonScales::for_arm`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bryson_torque: Option<f64>,
    /// Unset: the voltage limit ([`BrysonScales::for_arm`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bryson_voltage: Option<f64>,
    pub bryson_scale: f64,
    pub lqr: LqrKind,
    pub fast_state: FastState,
    pub fast_design: FastDesign,
}

/// `[control.pzt]` keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PztFile {
    /// Unset: the published 3000 V s/rad scaled by κ_paper/κ ([`PztSettings::for_arm`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_gain: Option<f64>,
}

// ---------------------------------------------------------------------------------------
// Defaults: written down once, in `Study::default()`; the raw file mirrors a checked study.

impl From<&Study> for StudyFile {
    fn from(s: &Study) -> Self {
        let a = &s.arm;
        let p = &a.actuator;
        let c = &s.control;
        StudyFile {
            name: Some(s.name.clone()),
            beam: BeamFile {
                length: a.beam.length,
                width: a.beam.width,
                thickness: a.beam.thickness,
                density: a.beam.density,
                youngs_modulus: a.beam.youngs_modulus,
            },
            hub: HubFile {
                inertia: a.hub.inertia,
                radius: a.hub.radius,
            },
            tip: TipFile {
                mass: a.tip.mass,
                rotary_inertia: a.tip.rotary_inertia,
            },
            actuator: ActuatorFile {
                length: p.length,
                width: p.width,
                thickness: p.thickness,
                density: p.density,
                youngs_modulus: p.youngs_modulus,
                d31: p.d31,
                max_voltage: p.max_voltage,
                kappa_model: match p.kappa_model {
                    KappaModel::Paper => KappaFile::Paper,
                    KappaModel::BlockForce => KappaFile::BlockForce,
                    KappaModel::Value(v) => KappaFile::Value(v),
                },
                end_loss: p.end_loss,
                motor_bandwidth: s.drives.motor_bandwidth_hz,
                amplifier_bandwidth: s.drives.pzt_bandwidth_hz,
                slew_rate: s.drives.pzt_slew_rate,
            },
            placement: PlacementFile {
                pairs: Some(s.layout.starts().to_vec()),
                min_gap: s.min_gap,
            },
            mesh: MeshFile {
                elements: s.mesh.elements,
                boundary: s.mesh.boundary,
            },
            modes: ModesFile {
                count: s.modes.count,
                plant: Some(s.modes.plant),
            },
            damping: DampingFile {
                ratio: s.damping_ratio,
            },
            trajectory: TrajectoryFile {
                theta0: s.trajectory.theta0,
                theta_end: s.trajectory.theta_end,
                t_end: s.trajectory.t_end,
            },
            simulation: SimulationFile {
                duration: s.simulation.duration,
                step: Some(s.simulation.step),
                control_rate: s.simulation.control_rate,
                initial_q: s.simulation.initial_q.clone(),
                initial_rate: s.simulation.initial_rate,
                brake: s.simulation.brake,
                integrator: s.simulation.integrator,
            },
            control: ControlFile {
                piezo_hub_coupling: c.piezo_hub_coupling,
                max_torque: c.max_torque,
                smc: SmcFile {
                    lambda: c.smc.lambda,
                    delta: c.smc.delta,
                    k1: c.smc.k1,
                    k2: c.smc.k2,
                    k3: c.smc.k3,
                    boundary_layer: c.smc.boundary_layer,
                },
                lqr: LqrFile {
                    preset: Some(c.lqr.preset),
                    q: Some(c.lqr.q.clone()),
                    r_torque: c.lqr.r_torque,
                    r_voltage: c.lqr.r_voltage,
                    bryson_tip: Some(c.lqr.bryson_tip),
                    bryson_torque: Some(c.lqr.bryson_torque),
                    bryson_voltage: Some(c.lqr.bryson_voltage),
                    bryson_scale: c.lqr.bryson_scale,
                    lqr: c.lqr.lqr,
                    fast_state: c.lqr.fast_state,
                    fast_design: c.lqr.fast_design,
                },
                pzt: PztFile {
                    rate_gain: Some(c.pzt.rate_gain),
                },
                feedback: c.feedback,
            },
            sensors: SensorsFile {
                encoder_counts: s.sensors.encoder.map_or(0.0, |e| e.counts_per_rev),
                encoder_noise: s.sensors.encoder.map_or(0.0, |e| e.noise),
                gauge_positions: s.sensors.gauges.as_ref().and_then(|g| g.positions.clone()),
                gauge_noise: s.sensors.gauges.as_ref().map_or(0.0, |g| g.noise),
                accelerometer: s.sensors.accelerometer.is_some(),
                accelerometer_noise: s.sensors.accelerometer.map_or(0.0, |a| a.noise),
                torque_disturbance: s.sensors.torque_disturbance,
                voltage_disturbance: s.sensors.voltage_disturbance,
                seed: s.sensor_seed,
            },
            limits: s.limits,
            overridden: Vec::new(),
            set_keys: BTreeSet::new(),
        }
    }
}

macro_rules! default_from_study {
    ($($ty:ident => $field:ident),* $(,)?) => {
        $(impl Default for $ty {
            fn default() -> Self {
                StudyFile::default().$field
            }
        })*
    };
}

/// The built-in defaults: the reference study's values, except the keys whose default
/// follows the rest of the study (left unset: `name`, `placement.pairs`, `modes.plant`,
/// `simulation.step`, `control.lqr.preset`, `control.lqr.q`, `control.lqr.bryson_tip`,
/// `bryson_torque`, `bryson_voltage`, `control.pzt.rate_gain`).
impl Default for StudyFile {
    fn default() -> Self {
        let mut f = StudyFile::from(&Study::default());
        f.name = None;
        f.placement.pairs = None;
        f.modes.plant = None;
        f.simulation.step = None;
        let l = &mut f.control.lqr;
        l.preset = None;
        l.q = None;
        l.bryson_tip = None;
        l.bryson_torque = None;
        l.bryson_voltage = None;
        f.control.pzt.rate_gain = None;
        f
    }
}

default_from_study!(
    BeamFile => beam, HubFile => hub, TipFile => tip, ActuatorFile => actuator,
    PlacementFile => placement, MeshFile => mesh, ModesFile => modes, DampingFile => damping,
    TrajectoryFile => trajectory, SimulationFile => simulation, ControlFile => control,
);

impl Default for SmcFile {
    fn default() -> Self {
        ControlFile::default().smc
    }
}
impl Default for LqrFile {
    fn default() -> Self {
        ControlFile::default().lqr
    }
}
impl Default for PztFile {
    fn default() -> Self {
        ControlFile::default().pzt
    }
}

// ---------------------------------------------------------------------------------------
// Parsing.

/// Parses study text. `file` names the source in error messages.
///
/// Syntax errors, wrong types and unknown keys become [`Error::Study`] with the TOML path
/// of the offending key and its line.
pub fn parse_study(text: &str, file: &str) -> Result<StudyFile> {
    let mut raw = toml::from_str::<StudyFile>(text).map_err(|e| toml_error(&e, text, file))?;
    // The text parsed as a study, so it is a valid TOML table.
    if let Ok(table) = toml::from_str::<toml::Table>(text) {
        collect_keys("", &table, &mut raw.set_keys);
    }
    Ok(raw)
}

/// The TOML paths of the leaf keys of `table` (tables recursed, arrays are leaves).
fn collect_keys(prefix: &str, table: &toml::Table, out: &mut BTreeSet<String>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => collect_keys(&path, t, out),
            _ => {
                out.insert(path);
            }
        }
    }
}

/// Reads and parses a study: the file at `path`, or the embedded reference study when
/// `path` is `None`; applies `overrides` and validates. Returns the study and the name of
/// its source (for messages).
///
/// A study file that cannot be read is bad input (`Error::Study` with key `--study`).
pub fn load_study(path: Option<&Path>, overrides: &Overrides) -> Result<Study> {
    load_study_for(path, overrides, Needs::ALL)
}

/// [`load_study`] validating only what a command uses ([`Needs`]).
pub fn load_study_for(path: Option<&Path>, overrides: &Overrides, needs: Needs) -> Result<Study> {
    let (raw, file) = load_raw_study(path, overrides)?;
    raw.resolve(&file, needs)
}

/// The first half of [`load_study`]: reads and parses the study and applies `overrides`,
/// but does not validate, so that a caller can set further keys before
/// [`StudyFile::into_study`]. Returns the raw study and the name of its source.
pub fn load_raw_study(path: Option<&Path>, overrides: &Overrides) -> Result<(StudyFile, String)> {
    let (text, file) = match path {
        None => (EMBEDDED_STUDY.to_string(), EMBEDDED_STUDY_NAME.to_string()),
        Some(p) => {
            let file = p.display().to_string();
            let text = std::fs::read_to_string(p).map_err(|e| Error::Study {
                file: file.clone(),
                key: super::params::flag(Param::StudyFile).into(),
                reason: format!("cannot read the study file: {e}"),
            })?;
            (text, file)
        }
    };
    let mut raw = parse_study(&text, &file)?;
    raw.apply(overrides);
    Ok((raw, file))
}

/// Maps a toml/serde error to [`Error::Study`], locating the key from the error's span.
fn toml_error(e: &toml::de::Error, text: &str, file: &str) -> Error {
    let message = e.message().trim().to_string();
    let Some(span) = e.span() else {
        return Error::Study {
            file: file.into(),
            key: "(file)".into(),
            reason: message,
        };
    };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let key = key_at(text, start);
    Error::Study {
        file: file.into(),
        key,
        reason: format!("{message} (line {line_no})"),
    }
}

/// The TOML path of the key on the line containing byte offset `pos`: the table header in
/// effect there plus the key before `=` (or the header itself for a header line).
fn key_at(text: &str, pos: usize) -> String {
    let line_start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[pos..].find('\n').map_or(text.len(), |i| pos + i);
    let line = strip_comment(&text[line_start..line_end]).trim();
    let header_of = |l: &str| -> Option<String> {
        let l = strip_comment(l).trim();
        let inner = l.strip_prefix('[')?.trim_start_matches('[');
        let end = inner.find(']')?;
        Some(clean_key(&inner[..end]))
    };
    if let Some(h) = header_of(line) {
        return h;
    }
    // An unclosed header `[beam`: name what follows the bracket.
    if let Some(inner) = line.strip_prefix('[') {
        return clean_key(inner.trim_start_matches('['));
    }
    let table = text[..line_start]
        .lines()
        .rev()
        .find_map(header_of)
        .unwrap_or_default();
    let key = match line.find('=') {
        Some(i) => clean_key(&line[..i]),
        // A continuation line of a multi-line array: find the key above it.
        None => text[..line_start]
            .lines()
            .rev()
            .map(|l| strip_comment(l).trim().to_string())
            .find(|l| l.contains('=') || l.starts_with('['))
            .and_then(|l| l.find('=').map(|i| clean_key(&l[..i])))
            .unwrap_or_default(),
    };
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key,
        (false, true) => table,
        (false, false) => format!("{table}.{key}"),
    }
}

fn strip_comment(l: &str) -> &str {
    // Good enough for key lookup: study values never contain '#' inside strings.
    l.split('#').next().unwrap_or("")
}

fn clean_key(k: &str) -> String {
    k.split('.')
        .map(|p| p.trim().trim_matches('"').trim_matches('\''))
        .collect::<Vec<_>>()
        .join(".")
}

// ---------------------------------------------------------------------------------------
// Overrides and validation.

/// What a command uses of the study, so that it validates only that: a key the command
/// does not use never stops it. The arm, mesh, mode counts, damping and trajectory are
/// always checked; every key that is set must also hold a value of the right kind
/// (finite, positive, …) whatever the command.
///
/// # Examples
///
/// ```
/// use sfm_place::config::{parse_study, Needs};
/// // A 0.2 m beam: the reference layout (a pair at 0.255 m) does not fit, but a
/// // frequency sweep does not use a layout.
/// let raw = parse_study("[beam]\nlength = 0.2\n", "short.toml").unwrap();
/// assert!(raw.clone().resolve("short.toml", Needs::NONE).is_ok());
/// let err = raw.resolve("short.toml", Needs::ALL).unwrap_err().to_string();
/// assert!(err.contains("placement.pairs"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Needs {
    /// The study's own layout `placement.pairs` (simulate, modes).
    pub layout: bool,
    /// The closed-loop controller (`[control]`, Q and R of the fast LQR).
    pub controller: bool,
    /// The time simulation (`[simulation]`: step, initial state).
    pub simulation: bool,
}

impl Needs {
    /// Nothing beyond the arm and its modes (frequency sweeps and searches).
    pub const NONE: Needs = Needs {
        layout: false,
        controller: false,
        simulation: false,
    };
    /// Everything (simulate, the study pipeline).
    pub const ALL: Needs = Needs {
        layout: true,
        controller: true,
        simulation: true,
    };
    /// `modes`: the layout, no controller.
    pub const MODES: Needs = Needs {
        layout: true,
        controller: false,
        simulation: false,
    };

    /// A sweep or search: closed-loop criteria simulate the controlled arm; the layouts
    /// are the search's own.
    pub fn for_criteria(closed_loop: bool) -> Needs {
        Needs {
            layout: false,
            controller: closed_loop,
            simulation: closed_loop,
        }
    }
}

impl StudyFile {
    /// Applies command-line overrides (they win over the file, and count as set keys).
    /// Validation in [`StudyFile::resolve`] then checks them like file values, naming the
    /// flag. `--modes N` sets `modes.count` exactly as the key does: `modes.plant` follows
    /// it unless the study sets `modes.plant`.
    pub fn apply(&mut self, o: &Overrides) {
        if let Some(p) = &o.placement {
            self.placement.pairs = Some(p.clone());
            self.set_by(Param::Placement);
        }
        if let Some(n) = o.elements {
            self.mesh.elements = n;
            self.set_by(Param::Elements);
        }
        if let Some(b) = o.boundary {
            self.mesh.boundary = b;
            self.set_by(Param::Boundary);
        }
        if let Some(n) = o.modes {
            self.modes.count = n;
            self.set_by(Param::Modes);
        }
        if let Some(f) = o.feedback {
            self.control.feedback = f;
            self.set_by(Param::Feedback);
        }
    }

    /// Records that the command-line flag of `param` set its study key: errors on that key
    /// name the flag (both from [`crate::config::PARAMS`]). For command-specific flags
    /// that write into the raw study.
    ///
    /// Panics if `param` has no study key (a programming error: such a flag writes nothing
    /// into the study).
    pub fn set_by(&mut self, param: Param) {
        let name = super::params::param_name(param);
        let key = name
            .key
            .unwrap_or_else(|| panic!("parameter {param:?} has no study key"));
        self.overridden.retain(|(k, _)| *k != key);
        self.overridden.push((key, name.flag));
    }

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

/// Warnings about a checked study that is valid but not run quite as written: the mesh of
/// the study's layout cannot have exactly `mesh.elements` elements when the pairs' edges
/// need more nodes (each segment between edges gets at least one element) or when the
/// per-segment rounding adds or drops one. Empty when the mesh is as asked.
pub fn mesh_warnings(study: &Study) -> Vec<String> {
    let asked = study.mesh.elements;
    let Ok(mesh) = crate::fe::Mesh::build(&study.arm, &study.layout, asked) else {
        return Vec::new();
    };
    let used = mesh.elements();
    if used == asked {
        return Vec::new();
    }
    let segments = study.layout.pairs() * 2 + 1;
    let why = if used > asked {
        format!(
            "the pairs' edges split the beam into up to {segments} segments and each segment needs at least one element"
        )
    } else {
        "each segment between the pairs' edges gets a whole number of elements (rounded)"
            .to_string()
    };
    let bare = crate::fe::Mesh::build(&study.arm, &Layout::bare(), asked)
        .map(|m| m.elements())
        .unwrap_or(asked);
    vec![format!(
        "mesh.elements = {asked} asked, but the mesh with the pairs has {used} elements ({why}); the bare beam it is compared with has {bare}. Set mesh.elements ≥ {used} for meshes of a similar size"
    )]
}

// ---------------------------------------------------------------------------------------
// Writing.

/// The checked study as TOML (the content of `study.resolved.toml`): every key, with the
/// values actually used. [`parse_study`] + [`StudyFile::into_study`] of this text give
/// `study` back exactly (floats are written in shortest round-trip form).
pub fn study_to_toml(study: &Study) -> String {
    let body = toml::to_string(&StudyFile::from(study))
        // A checked study holds only finite numbers, strings and arrays: always serialisable.
        .expect("a checked study serialises to TOML");
    format!(
        "# Resolved study: reference defaults < study file < command-line flags.\n\
         # Written by sfm-place {}; use it as --study to repeat the run.\n\n{body}",
        env!("CARGO_PKG_VERSION")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_at_works() {
        let text = "name = \"x\"\n[beam]\nlength = 1\n# c\n[control.lqr]\nq = [1.0,\n  2.0]\n";
        assert_eq!(key_at(text, text.find("length").unwrap()), "beam.length");
        assert_eq!(key_at(text, 2), "name");
        assert_eq!(key_at(text, text.find("lqr").unwrap()), "control.lqr");
        assert_eq!(key_at(text, text.find("2.0").unwrap()), "control.lqr.q");
        assert_eq!(key_at("[beam\nlength = 1\n", 1), "beam");
    }
}
