//! Study files (SPEC §8): a raw [`StudyFile`] read by serde, turned into a checked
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
//! use sfm_place::io::{parse_study, Overrides};
//! let mut raw = parse_study("[beam]\nlength = 0.5\n", "my.toml").unwrap();
//! raw.apply(&Overrides { elements: Some(40), ..Overrides::default() });
//! let study = raw.into_study("my.toml").unwrap();
//! assert_eq!(study.mesh.elements, 40);
//! assert!((study.arm.beam.length - 0.5).abs() < 1e-15);
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::{
    Actuator, Arm, Beam, Boundary, ControlSettings, FastDesign, FastState, Hub, IntegratorKind,
    KappaModel, Layout, LqrKind, LqrPreset, LqrSettings, MeshSettings, ModeCounts,
    PiezoHubCoupling, PztSettings, SimulationSettings, SmcSettings, Study, Tip, TrajectorySettings,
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

/// Relative tolerance for "the step divides the control period".
const DIVIDES_TOL: f64 = 1e-9;

/// Command-line values that override study keys (applied by [`StudyFile::apply`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--placement a1,a2,…` → `placement.pairs` (m).
    pub placement: Option<Vec<f64>>,
    /// `--elements N` → `mesh.elements`.
    pub elements: Option<usize>,
    /// `--boundary clamped|hub` → `mesh.boundary`.
    pub boundary: Option<Boundary>,
    /// `--modes N` → `modes.count`, and `modes.plant` raised to at least N.
    pub modes: Option<usize>,
}

/// The raw study file: every section of SPEC §8, every key optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudyFile {
    /// `name`.
    pub name: String,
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
    /// TOML keys set by command-line overrides, with the flag that set them.
    #[serde(skip)]
    overridden: Vec<(&'static str, &'static str)>,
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
    pub pairs: Vec<f64>,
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
    pub plant: usize,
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
    pub step: f64,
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
    pub preset: LqrPreset,
    pub q: Vec<f64>,
    pub r_torque: f64,
    pub r_voltage: f64,
    pub bryson_tip: f64,
    pub bryson_torque: f64,
    pub bryson_voltage: f64,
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
    pub rate_gain: f64,
}

// ---------------------------------------------------------------------------------------
// Defaults: written down once, in `Study::default()`; the raw file mirrors a checked study.

impl From<&Study> for StudyFile {
    fn from(s: &Study) -> Self {
        let a = &s.arm;
        let p = &a.actuator;
        let c = &s.control;
        StudyFile {
            name: s.name.clone(),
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
            },
            placement: PlacementFile {
                pairs: s.layout.starts().to_vec(),
                min_gap: s.min_gap,
            },
            mesh: MeshFile {
                elements: s.mesh.elements,
                boundary: s.mesh.boundary,
            },
            modes: ModesFile {
                count: s.modes.count,
                plant: s.modes.plant,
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
                step: s.simulation.step,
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
                    preset: c.lqr.preset,
                    q: c.lqr.q.clone(),
                    r_torque: c.lqr.r_torque,
                    r_voltage: c.lqr.r_voltage,
                    bryson_tip: c.lqr.bryson_tip,
                    bryson_torque: c.lqr.bryson_torque,
                    bryson_voltage: c.lqr.bryson_voltage,
                    bryson_scale: c.lqr.bryson_scale,
                    lqr: c.lqr.lqr,
                    fast_state: c.lqr.fast_state,
                    fast_design: c.lqr.fast_design,
                },
                pzt: PztFile {
                    rate_gain: c.pzt.rate_gain,
                },
            },
            overridden: Vec::new(),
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

impl Default for StudyFile {
    fn default() -> Self {
        StudyFile::from(&Study::default())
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
    toml::from_str::<StudyFile>(text).map_err(|e| toml_error(&e, text, file))
}

/// Reads and parses a study: the file at `path`, or the embedded reference study when
/// `path` is `None`; applies `overrides` and validates. Returns the study and the name of
/// its source (for messages).
///
/// A study file that cannot be read is bad input (`Error::Study` with key `--study`).
pub fn load_study(path: Option<&Path>, overrides: &Overrides) -> Result<Study> {
    let (raw, file) = load_raw_study(path, overrides)?;
    raw.into_study(&file)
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
                key: "--study".into(),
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

impl StudyFile {
    /// Applies command-line overrides (they win over the file). Validation in
    /// [`StudyFile::into_study`] then checks them like file values, naming the flag.
    pub fn apply(&mut self, o: &Overrides) {
        if let Some(p) = &o.placement {
            self.placement.pairs = p.clone();
            self.overridden.push(("placement.pairs", "--placement"));
        }
        if let Some(n) = o.elements {
            self.mesh.elements = n;
            self.overridden.push(("mesh.elements", "--elements"));
        }
        if let Some(b) = o.boundary {
            self.mesh.boundary = b;
            self.overridden.push(("mesh.boundary", "--boundary"));
        }
        if let Some(n) = o.modes {
            self.modes.count = n;
            self.modes.plant = self.modes.plant.max(n);
            self.overridden.push(("modes.count", "--modes"));
            self.overridden.push(("modes.plant", "--modes"));
        }
    }

    /// Validates every value and builds the checked [`Study`]. `file` names the source in
    /// error messages.
    ///
    /// Rules: every number finite; lengths, densities, moduli, hub inertia, voltage and
    /// torque limits, gains that scale a term (λ, k1, k2, r_τ, r_U, Bryson scales) > 0;
    /// tip mass, tip rotary inertia, hub radius, min_gap, δ, k3, boundary layer, Q
    /// entries, rate gain ≥ 0; `actuator.d31 ≠ 0`; `actuator.length ≤ beam.length`; pairs
    /// on the beam and not overlapping ([`Layout::validate`]); `1 ≤ mesh.elements ≤ 1000`;
    /// `1 ≤ modes.count ≤ modes.plant ≤ min(2·mesh.elements, 30)`; `0 ≤ damping.ratio < 1`;
    /// `t_end > 0`; `duration > 0`; `step > 0` dividing `1/control_rate` (1e-9 relative);
    /// `initial_q` no longer than `modes.plant`; with `preset = "paper"`, `q` has
    /// `2·modes.count` entries (unless `modes.count` was overridden on the command line:
    /// then the controller checks the length where it uses Q).
    pub fn into_study(self, file: &str) -> Result<Study> {
        let c = Checker {
            file,
            overridden: &self.overridden,
        };
        if self.name.is_empty()
            || self.name.starts_with('.')
            || self.name.contains(['/', '\\'])
            || self.name.chars().any(char::is_control)
        {
            return Err(c.err(
                "name",
                format!(
                    "{:?} cannot be used as a folder name (non-empty, no '/', '\\', no leading '.')",
                    self.name
                ),
            ));
        }
        let b = &self.beam;
        let beam = Beam {
            length: c.positive("beam.length", b.length)?,
            width: c.positive("beam.width", b.width)?,
            thickness: c.positive("beam.thickness", b.thickness)?,
            density: c.positive("beam.density", b.density)?,
            youngs_modulus: c.positive("beam.youngs_modulus", b.youngs_modulus)?,
        };
        let hub = Hub {
            inertia: c.positive("hub.inertia", self.hub.inertia)?,
            radius: c.non_negative("hub.radius", self.hub.radius)?,
        };
        let tip = Tip {
            mass: c.non_negative("tip.mass", self.tip.mass)?,
            rotary_inertia: c.non_negative("tip.rotary_inertia", self.tip.rotary_inertia)?,
        };
        let p = &self.actuator;
        let d31 = c.finite("actuator.d31", p.d31)?;
        if d31.abs() < f64::MIN_POSITIVE {
            return Err(c.err(
                "actuator.d31",
                "must not be zero (the pairs would do nothing)",
            ));
        }
        let actuator = Actuator {
            length: c.positive("actuator.length", p.length)?,
            width: c.positive("actuator.width", p.width)?,
            thickness: c.positive("actuator.thickness", p.thickness)?,
            density: c.positive("actuator.density", p.density)?,
            youngs_modulus: c.positive("actuator.youngs_modulus", p.youngs_modulus)?,
            d31,
            max_voltage: c.positive("actuator.max_voltage", p.max_voltage)?,
            kappa_model: match p.kappa_model {
                KappaFile::Paper => KappaModel::Paper,
                KappaFile::BlockForce => KappaModel::BlockForce,
                KappaFile::Value(v) => KappaModel::Value(c.positive("actuator.kappa_model", v)?),
            },
        };
        if actuator.length > beam.length {
            return Err(c.err(
                "actuator.length",
                format!(
                    "the patch ({} m) is longer than the beam ({} m)",
                    actuator.length, beam.length
                ),
            ));
        }
        let arm = Arm {
            beam,
            hub,
            tip,
            actuator,
        };

        let min_gap = c.non_negative("placement.min_gap", self.placement.min_gap)?;
        for (i, &a) in self.placement.pairs.iter().enumerate() {
            if !a.is_finite() {
                return Err(c.err(
                    "placement.pairs",
                    format!("pair {} start {a} is not a finite number", i + 1),
                ));
            }
        }
        let layout = Layout::new(self.placement.pairs.clone());
        layout.validate(&arm, min_gap).map_err(|e| match e {
            Error::InvalidParameter { reason, .. } => c.err("placement.pairs", reason),
            other => other,
        })?;

        let elements = self.mesh.elements;
        if !(1..=MAX_ELEMENTS).contains(&elements) {
            return Err(c.err(
                "mesh.elements",
                format!("must be between 1 and {MAX_ELEMENTS} (got {elements})"),
            ));
        }
        let mesh = MeshSettings {
            elements,
            boundary: self.mesh.boundary,
        };
        let (count, plant) = (self.modes.count, self.modes.plant);
        if count < 1 {
            return Err(c.err("modes.count", "must be at least 1"));
        }
        if plant < count {
            return Err(c.err(
                "modes.plant",
                format!("must be at least modes.count = {count} (got {plant})"),
            ));
        }
        if plant > MAX_MODES {
            let key = if count > MAX_MODES {
                "modes.count"
            } else {
                "modes.plant"
            };
            return Err(c.err(
                key,
                format!(
                    "must be at most {MAX_MODES} (got {})",
                    if count > MAX_MODES { count } else { plant }
                ),
            ));
        }
        if plant > 2 * elements {
            return Err(c.err(
                "modes.plant",
                format!(
                    "{plant} modes need more than {elements} elements (at most 2 modes per element)"
                ),
            ));
        }
        let damping_ratio = c.finite("damping.ratio", self.damping.ratio)?;
        if !(0.0..1.0).contains(&damping_ratio) {
            return Err(c.err(
                "damping.ratio",
                format!("must satisfy 0 <= ratio < 1 (got {damping_ratio})"),
            ));
        }
        let trajectory = TrajectorySettings {
            theta0: c.finite("trajectory.theta0", self.trajectory.theta0)?,
            theta_end: c.finite("trajectory.theta_end", self.trajectory.theta_end)?,
            t_end: c.positive("trajectory.t_end", self.trajectory.t_end)?,
        };

        let s = &self.simulation;
        let duration = c.positive("simulation.duration", s.duration)?;
        let step = c.positive("simulation.step", s.step)?;
        let control_rate = c.positive("simulation.control_rate", s.control_rate)?;
        let ratio = 1.0 / (control_rate * step);
        if ratio.round() < 1.0 || (ratio - ratio.round()).abs() > DIVIDES_TOL * ratio {
            return Err(c.err(
                "simulation.step",
                format!(
                    "{step} s must divide the control period 1/control_rate = {} s (ratio {ratio})",
                    1.0 / control_rate
                ),
            ));
        }
        for (i, &q) in s.initial_q.iter().enumerate() {
            c.finite_at("simulation.initial_q", i, q)?;
        }
        if s.initial_q.len() > plant {
            return Err(c.err(
                "simulation.initial_q",
                format!(
                    "has {} entries but the plant has modes.plant = {plant} modes",
                    s.initial_q.len()
                ),
            ));
        }
        let simulation = SimulationSettings {
            duration,
            step,
            control_rate,
            initial_q: s.initial_q.clone(),
            initial_rate: c.finite("simulation.initial_rate", s.initial_rate)?,
            brake: s.brake,
            integrator: s.integrator,
        };

        let k = &self.control;
        let smc = SmcSettings {
            lambda: c.positive("control.smc.lambda", k.smc.lambda)?,
            delta: c.non_negative("control.smc.delta", k.smc.delta)?,
            k1: c.positive("control.smc.k1", k.smc.k1)?,
            k2: c.positive("control.smc.k2", k.smc.k2)?,
            k3: c.non_negative("control.smc.k3", k.smc.k3)?,
            boundary_layer: c.non_negative("control.smc.boundary_layer", k.smc.boundary_layer)?,
        };
        let l = &k.lqr;
        for (i, &q) in l.q.iter().enumerate() {
            let q = c.finite_at("control.lqr.q", i, q)?;
            if q < 0.0 {
                return Err(c.err(
                    "control.lqr.q",
                    format!(
                        "entry {} is negative ({q}); Q must be positive semidefinite",
                        i + 1
                    ),
                ));
            }
        }
        let count_overridden = c.overridden.iter().any(|(k, _)| *k == "modes.count");
        if l.preset == LqrPreset::Paper && !count_overridden && l.q.len() != 2 * count {
            return Err(c.err(
                "control.lqr.q",
                format!(
                    "has {} entries but preset = \"paper\" needs 2 x modes.count = {}",
                    l.q.len(),
                    2 * count
                ),
            ));
        }
        let lqr = LqrSettings {
            preset: l.preset,
            q: l.q.clone(),
            r_torque: c.positive("control.lqr.r_torque", l.r_torque)?,
            r_voltage: c.positive("control.lqr.r_voltage", l.r_voltage)?,
            bryson_tip: c.positive("control.lqr.bryson_tip", l.bryson_tip)?,
            bryson_torque: c.positive("control.lqr.bryson_torque", l.bryson_torque)?,
            bryson_voltage: c.positive("control.lqr.bryson_voltage", l.bryson_voltage)?,
            bryson_scale: c.positive("control.lqr.bryson_scale", l.bryson_scale)?,
            lqr: l.lqr,
            fast_state: l.fast_state,
            fast_design: l.fast_design,
        };
        let control = ControlSettings {
            piezo_hub_coupling: k.piezo_hub_coupling,
            max_torque: c.positive("control.max_torque", k.max_torque)?,
            smc,
            lqr,
            pzt: PztSettings {
                rate_gain: c.non_negative("control.pzt.rate_gain", k.pzt.rate_gain)?,
            },
        };

        Ok(Study {
            name: self.name,
            arm,
            layout,
            min_gap,
            mesh,
            modes: ModeCounts { count, plant },
            damping_ratio,
            trajectory,
            simulation,
            control,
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

/// Builds errors and checks numbers; maps keys set by an override to the flag.
struct Checker<'a> {
    file: &'a str,
    overridden: &'a [(&'static str, &'static str)],
}

impl Checker<'_> {
    fn err(&self, key: &str, reason: impl Into<String>) -> Error {
        match self.overridden.iter().find(|(k, _)| *k == key) {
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
        }
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be a finite number (got {v})")))
        }
    }

    fn finite_at(&self, key: &str, i: usize, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(
                key,
                format!("entry {} must be a finite number (got {v})", i + 1),
            ))
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64> {
        let v = self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be positive (got {v})")))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<f64> {
        let v = self.finite(key, v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must not be negative (got {v})")))
        }
    }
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
