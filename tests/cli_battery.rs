//! Acceptance battery: generated, physically sensible arms through every command (black box).
//!
//! The reference arm is one point in a large space; a user's own arm differs in length,
//! material, section, hub, tip mass, mode count, boundary and patch size. This battery
//! generates such arms deterministically from a seed (a small 64-bit mixing generator, no
//! shrinking) plus a few hand-picked extremes, writes each as a study file that sets only the
//! keys that differ from the defaults, and runs every command on it with cheap settings.
//!
//! # The arms
//!
//! - Beam length L from 0.2 to 1.5 m; steel (E = 200 GPa, ρ = 7850 kg/m³), aluminium
//!   (70 GPa, 2700 kg/m³) or carbon-fibre composite (70–130 GPa, 1600 kg/m³).
//! - The thickness follows from a target first clamped–free frequency f₁ of the bare beam,
//!   log-uniform in 3–30 Hz: with β₁L = 1.8751,
//!   `f₁ = (β₁L)²/(2π L²) · √(E I/(ρ A)) = (β₁L)²/(2π) · h/L² · √(E/(12 ρ))`, so
//!   `h = 2π f₁ L² / ((β₁L)² √(E/(12 ρ)))`, kept a thin beam (0.5 mm ≤ h ≤ min(15 mm, L/60);
//!   long beams therefore end up at a few Hz). The width is 8–15 h, kept within 15–80 mm.
//! - Hub inertia 0.05–5 times the beam's inertia about the hub axis,
//!   `J_b = ρ A ((r + L)³ − r³)/3`; tip mass 0 to 4 times the beam mass ρ A L (a quarter of
//!   the arms have none).
//! - 1–5 modes (`modes.count`), a third of the arms with `mesh.boundary = "hub"`.
//! - One PZT patch length 20–60 mm, width at most the beam's, thickness 0.3–1 mm; one or two
//!   pairs on the beam (`placement.pairs`), always fitting.
//!
//! # Commands and acceptance
//!
//! On every arm: `modes`; `sweep --pairs 1` and `--pairs 2` with the frequency criterion
//! only (`--criteria max-freq`); `sweep --pairs 1 --criteria residual-vibration`; `optimize
//! --criterion max-freq` and `--criterion residual-vibration`; `simulate`. `study --quick` runs
//! on a subset (it costs about a minute each on a loaded two-core machine). Grids scale with
//! the beam (about 15, 8 and 5 grid steps along it) so every arm costs about the same.
//!
//! A run is accepted when
//! 1. it exits 0, or it is a *stated refusal*: exit status 2 (bad input) with stderr naming a
//!    study key (backtick-quoted TOML path such as `` `simulation.step` ``) or a flag
//!    (`` `--step` ``) followed by a reason, or — for a closed-loop command (the residual
//!    sweep and search, `simulate`, `study`) — a *stated validity failure*: exit status 3 (no
//!    valid closed-loop run; the files are written) with stderr naming a `limits.*` key or a
//!    design key to change, or giving the move-feasibility advice. `modes` must not be
//!    refused: every arm here is built from documented, physically sensible values, so an
//!    arm whose natural frequencies cannot even be computed means a default does not fit it;
//! 2. it never panics (exit 101 or `panicked` on stderr) and is never killed (time limit);
//! 3. every `sweep.csv` it writes (also the sweeps inside `study`) has the frequency columns
//!    `f1_hz … fN_hz`, N = `modes.count`, filled with finite numbers on every row;
//! 4. its `study.resolved.toml` reloads: the same command with `--study <out>/study.resolved.toml`
//!    exits with the same status and writes the same result files: CSV files byte for byte,
//!    JSON files equal after removing the timing fields (`timing`, `seconds`, `elapsed`,
//!    `search_seconds`, `wall_s`, `stage_seconds`, `threads`) and the rerun `command` of a
//!    study's `summary.json` (it names the study file the run started from), and the
//!    resolved study itself equal (comment lines aside).
//!
//! Every failure is collected as (arm, command, reason) and the test asserts once at the end
//! with the full list, so one run shows everything that is wrong. Refusals and stated
//! validity failures are printed too, with their counts.
//!
//! Run with `cargo test --release --test cli_battery -- --include-ignored --nocapture`
//! (the main battery takes about 1.5–4 minutes on two cores; `battery_large_works` is the
//! larger variant, `battery_reference_mode_count_works` the same arms with two modes).

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use common::{scratch, sfm, study_file};

// ---------------------------------------------------------------------------------------------
// Deterministic generator

/// SplitMix64 (Steele, Lea, Flood 2014): a 64-bit counter passed through a bijective mixer;
/// good enough to spread a handful of parameters, and identical on every platform.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) from the top 53 bits.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.unit()).exp()
    }

    /// Uniform integer in lo..=hi.
    fn int(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next_u64() % (hi - lo + 1)
    }
}

/// (β₁L)² of the clamped–free Euler–Bernoulli beam, β₁L = 1.875104.
const BETA1_SQ: f64 = 1.875_104_068_711_961 * 1.875_104_068_711_961;

/// Reference values of the keys the battery may set (studies/paper.toml); a key equal to its
/// reference value is left out of the study file.
mod reference {
    pub const BEAM_LENGTH: f64 = 0.4;
    pub const BEAM_WIDTH: f64 = 0.035;
    pub const BEAM_THICKNESS: f64 = 0.0027;
    pub const BEAM_DENSITY: f64 = 2030.0;
    pub const BEAM_E: f64 = 25.24e9;
    pub const HUB_INERTIA: f64 = 2.5e-4;
    pub const HUB_RADIUS: f64 = 0.0175;
    pub const TIP_MASS: f64 = 0.03;
    pub const PATCH_LENGTH: f64 = 0.04;
    pub const PATCH_WIDTH: f64 = 0.01;
    pub const PATCH_THICKNESS: f64 = 0.0008;
    pub const PAIRS: [f64; 2] = [0.0, 0.255];
    pub const MODES: u64 = 2;
}

/// One generated arm (SI units).
#[derive(Clone, Debug)]
struct Arm {
    name: String,
    material: &'static str,
    length: f64,
    width: f64,
    thickness: f64,
    density: f64,
    youngs_modulus: f64,
    hub_inertia: f64,
    hub_radius: f64,
    tip_mass: f64,
    modes: u64,
    hub_boundary: bool,
    patch_length: f64,
    patch_width: f64,
    patch_thickness: f64,
    pairs: Vec<f64>,
}

/// Rounds to whole micrometres (keeps the study files readable and the values exact in
/// decimal).
fn um(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// Rounds to whole millimetres.
fn mm(x: f64) -> f64 {
    (x * 1e3).round() / 1e3
}

/// Rounds to four significant digits.
fn sig4(x: f64) -> f64 {
    let e = x.abs().log10().floor() as i32 - 3;
    let s = 10f64.powi(e);
    (x / s).round() * s
}

impl Arm {
    /// Beam mass ρ b h L (kg).
    fn beam_mass(&self) -> f64 {
        self.density * self.width * self.thickness * self.length
    }

    /// The beam's inertia about the hub axis, ρ A ((r + L)³ − r³)/3 (kg m²).
    fn beam_inertia(&self) -> f64 {
        let r = self.hub_radius;
        self.density * self.width * self.thickness * ((r + self.length).powi(3) - r.powi(3)) / 3.0
    }

    /// First clamped–free frequency of the bare beam without tip mass (Hz).
    fn bare_f1(&self) -> f64 {
        BETA1_SQ / (2.0 * std::f64::consts::PI)
            * (self.thickness / self.length.powi(2))
            * (self.youngs_modulus / (12.0 * self.density)).sqrt()
    }

    /// A description for the failure list.
    fn describe(&self) -> String {
        format!(
            "{} L={} m b={:.0} mm h={:.3} mm {} f1≈{:.1} Hz J_h/J_b={:.2} m_L/m_b={:.2} modes={} {} \
             patch={} mm pairs={:?}",
            self.name,
            self.length,
            self.width * 1e3,
            self.thickness * 1e3,
            self.material,
            self.bare_f1(),
            self.hub_inertia / self.beam_inertia(),
            self.tip_mass / self.beam_mass(),
            self.modes,
            if self.hub_boundary { "hub" } else { "clamped" },
            self.patch_length * 1e3,
            self.pairs
        )
    }

    /// The study file: the name plus every key that differs from the reference study.
    fn toml(&self) -> String {
        fn differs(a: f64, b: f64) -> bool {
            (a - b).abs() > 1e-12 * b.abs().max(1.0)
        }
        fn table(out: &mut String, name: &str, keys: &[(&str, String)]) {
            if !keys.is_empty() {
                out.push_str(&format!("\n[{name}]\n"));
                for (k, v) in keys {
                    out.push_str(&format!("{k} = {v}\n"));
                }
            }
        }
        fn num(
            keys: &mut Vec<(&'static str, String)>,
            key: &'static str,
            value: f64,
            reference: f64,
        ) {
            if differs(value, reference) {
                keys.push((key, format!("{value:?}")));
            }
        }
        use reference as r;
        let mut out = format!("# {}\nname = \"{}\"\n", self.describe(), self.name);

        let mut beam = Vec::new();
        num(&mut beam, "length", self.length, r::BEAM_LENGTH);
        num(&mut beam, "width", self.width, r::BEAM_WIDTH);
        num(&mut beam, "thickness", self.thickness, r::BEAM_THICKNESS);
        num(&mut beam, "density", self.density, r::BEAM_DENSITY);
        num(&mut beam, "youngs_modulus", self.youngs_modulus, r::BEAM_E);
        table(&mut out, "beam", &beam);

        let mut hub = Vec::new();
        num(&mut hub, "inertia", self.hub_inertia, r::HUB_INERTIA);
        num(&mut hub, "radius", self.hub_radius, r::HUB_RADIUS);
        table(&mut out, "hub", &hub);

        let mut tip = Vec::new();
        num(&mut tip, "mass", self.tip_mass, r::TIP_MASS);
        table(&mut out, "tip", &tip);

        let mut act = Vec::new();
        num(&mut act, "length", self.patch_length, r::PATCH_LENGTH);
        num(&mut act, "width", self.patch_width, r::PATCH_WIDTH);
        num(
            &mut act,
            "thickness",
            self.patch_thickness,
            r::PATCH_THICKNESS,
        );
        table(&mut out, "actuator", &act);

        let same_pairs = self.pairs.len() == r::PAIRS.len()
            && self
                .pairs
                .iter()
                .zip(r::PAIRS)
                .all(|(a, b)| !differs(*a, b));
        if !same_pairs {
            let list: Vec<String> = self.pairs.iter().map(|a| format!("{a:?}")).collect();
            table(
                &mut out,
                "placement",
                &[("pairs", format!("[{}]", list.join(", ")))],
            );
        }
        if self.hub_boundary {
            table(&mut out, "mesh", &[("boundary", "\"hub\"".into())]);
        }
        if self.modes != r::MODES {
            table(&mut out, "modes", &[("count", self.modes.to_string())]);
        }
        out
    }

    /// Grid step (m, whole millimetres, at least 5 mm) giving about `n` steps along the beam.
    fn step(&self, n: f64) -> f64 {
        mm(self.length / n).max(0.005)
    }
}

/// Materials: name, E range (Pa), density (kg/m³).
const MATERIALS: [(&str, f64, f64, f64); 3] = [
    ("steel", 200e9, 200e9, 7850.0),
    ("aluminium", 70e9, 70e9, 2700.0),
    ("cfrp", 70e9, 130e9, 1600.0),
];

/// Builds an arm from its design targets (f₁ of the bare beam, width/thickness ratio, hub and
/// tip ratios); the section and the placement follow from them.
#[allow(clippy::too_many_arguments)]
fn arm_from_targets(
    name: String,
    material: usize,
    youngs_modulus: f64,
    length: f64,
    f1: f64,
    aspect: f64,
    hub_ratio: f64,
    tip_ratio: f64,
    hub_radius: f64,
    modes: u64,
    hub_boundary: bool,
    patch_length: f64,
    patch_thickness: f64,
    two_pairs: bool,
    second_at: f64,
) -> Arm {
    let (mat, _, _, density) = MATERIALS[material];
    let c = (youngs_modulus / (12.0 * density)).sqrt();
    // Thin beam: h between 0.5 mm and min(15 mm, L/60), which caps f₁ of long beams.
    let h = 2.0 * std::f64::consts::PI * f1 * length * length / (BETA1_SQ * c);
    let thickness = um(h.clamp(0.0005, (length / 60.0).min(0.015)));
    let width = mm((aspect * thickness).clamp(0.015, 0.08));
    let patch_width = mm((0.6 * width).clamp(0.01, 0.05));
    let mut arm = Arm {
        name,
        material: mat,
        length,
        width,
        thickness,
        density,
        youngs_modulus,
        hub_inertia: 0.0,
        hub_radius,
        tip_mass: 0.0,
        modes,
        hub_boundary,
        patch_length,
        patch_width,
        patch_thickness,
        pairs: Vec::new(),
    };
    arm.hub_inertia = sig4(hub_ratio * arm.beam_inertia());
    arm.tip_mass = if tip_ratio > 0.0 {
        sig4(tip_ratio * arm.beam_mass())
    } else {
        0.0
    };
    // Pairs: one at the root, the second (if any) at a fraction of the free length, kept on
    // the beam and clear of the first.
    arm.pairs.push(0.0);
    if two_pairs {
        let free = length - patch_length;
        let a2 = mm((second_at * free).clamp(patch_length + 0.001, free));
        arm.pairs.push(a2);
    }
    arm
}

/// `n` arms generated from `seed`.
fn generate(seed: u64, n: usize) -> Vec<Arm> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|i| {
            let material = rng.int(0, 2) as usize;
            let (_, e_lo, e_hi, _) = MATERIALS[material];
            let youngs_modulus = sig4(rng.uniform(e_lo, e_hi));
            let length = mm(rng.uniform(0.2, 1.5));
            let f1 = rng.log_uniform(3.0, 30.0);
            let aspect = rng.uniform(8.0, 15.0);
            let hub_ratio = rng.log_uniform(0.05, 5.0);
            let tip_ratio = if rng.unit() < 0.25 {
                0.0
            } else {
                rng.uniform(0.05, 4.0)
            };
            let hub_radius = mm(rng.uniform(0.01, 0.05));
            let modes = rng.int(1, 5);
            let hub_boundary = rng.unit() < 1.0 / 3.0;
            let patch_length = mm(rng.uniform(0.02, 0.06));
            let patch_thickness = mm(rng.uniform(0.0003, 0.001)).max(0.0003);
            let two_pairs = rng.unit() < 0.75;
            let second_at = rng.uniform(0.3, 0.9);
            arm_from_targets(
                format!("gen{seed}-{i:02}"),
                material,
                youngs_modulus,
                length,
                f1,
                aspect,
                hub_ratio,
                tip_ratio,
                hub_radius,
                modes,
                hub_boundary,
                patch_length,
                patch_thickness,
                two_pairs,
                second_at,
            )
        })
        .collect()
}

/// Hand-picked corners of the space.
fn extremes() -> Vec<Arm> {
    let only_modes = |name: &str, modes: u64| Arm {
        name: name.into(),
        material: "reference",
        length: reference::BEAM_LENGTH,
        width: reference::BEAM_WIDTH,
        thickness: reference::BEAM_THICKNESS,
        density: reference::BEAM_DENSITY,
        youngs_modulus: reference::BEAM_E,
        hub_inertia: reference::HUB_INERTIA,
        hub_radius: reference::HUB_RADIUS,
        tip_mass: reference::TIP_MASS,
        modes,
        hub_boundary: false,
        patch_length: reference::PATCH_LENGTH,
        patch_width: reference::PATCH_WIDTH,
        patch_thickness: reference::PATCH_THICKNESS,
        pairs: reference::PAIRS.to_vec(),
    };
    vec![
        // The smallest change a user can make: the reference arm with three modes.
        only_modes("ref-3modes", 3),
        // The reference arm with one mode.
        only_modes("ref-1mode", 1),
        // Short, stiff steel arm, 40 Hz, five modes, hub boundary, no tip mass, long patches.
        arm_from_targets(
            "short-stiff-steel".into(),
            0,
            200e9,
            0.2,
            40.0,
            10.0,
            1.0,
            0.0,
            0.0175,
            5,
            true,
            0.06,
            0.0005,
            true,
            0.9,
        ),
        // Long, floppy aluminium arm, 3 Hz, light hub, heavy tip (4 × beam mass).
        arm_from_targets(
            "long-floppy-alu".into(),
            1,
            70e9,
            1.5,
            3.0,
            12.0,
            0.05,
            4.0,
            0.05,
            2,
            false,
            0.02,
            0.0003,
            true,
            0.5,
        ),
        // Composite metre-long arm, one mode, very heavy hub, one 60 mm pair.
        arm_from_targets(
            "cfrp-heavy-hub".into(),
            2,
            130e9,
            1.0,
            10.0,
            15.0,
            5.0,
            1.0,
            0.03,
            1,
            false,
            0.06,
            0.001,
            false,
            0.0,
        ),
    ]
}

// ---------------------------------------------------------------------------------------------
// Running and checking

/// One command of the battery: a label and its arguments (after `--study … --out …`).
struct Command {
    label: &'static str,
    args: Vec<String>,
    time_limit: Duration,
    /// The command runs the closed loop (exit 3 with a stated validity failure is
    /// accepted).
    closed_loop: bool,
}

fn cheap_commands(arm: &Arm) -> Vec<Command> {
    let fmt = |x: f64| format!("{}mm", (x * 1e3).round());
    let limit = Duration::from_secs(120);
    let cmd = |label: &'static str, args: &[&str]| Command {
        label,
        args: args.iter().map(|s| s.to_string()).collect(),
        time_limit: limit,
        closed_loop: label.contains("residual") || label == "simulate",
    };
    vec![
        cmd("modes", &["modes"]),
        cmd(
            "sweep-1pair",
            &[
                "sweep",
                "--pairs",
                "1",
                "--step",
                &fmt(arm.step(15.0)),
                "--criteria",
                "max-freq",
            ],
        ),
        cmd(
            "sweep-2pair",
            &[
                "sweep",
                "--pairs",
                "2",
                "--step",
                &fmt(arm.step(8.0)),
                "--criteria",
                "max-freq",
            ],
        ),
        cmd(
            "sweep-residual",
            &[
                "sweep",
                "--pairs",
                "1",
                "--step",
                &fmt(arm.step(5.0)),
                "--criteria",
                "residual-vibration",
            ],
        ),
        cmd(
            "optimize-max-freq",
            &[
                "optimize",
                "--criterion",
                "max-freq",
                "--pairs",
                "2",
                "--starts",
                "1",
                "--budget",
                "20",
                "--map-step",
                "0",
            ],
        ),
        cmd(
            "optimize-residual",
            &[
                "optimize",
                "--criterion",
                "residual-vibration",
                "--pairs",
                "1",
                "--starts",
                "1",
                "--budget",
                "8",
                "--map-step",
                "0",
            ],
        ),
        cmd("simulate", &["simulate"]),
    ]
}

fn study_command() -> Command {
    Command {
        label: "study-quick",
        args: vec!["study".into(), "--quick".into()],
        time_limit: Duration::from_secs(400),
        closed_loop: true,
    }
}

/// The tables a study key can start with.
const TABLES: [&str; 12] = [
    "name",
    "beam",
    "hub",
    "tip",
    "actuator",
    "placement",
    "mesh",
    "modes",
    "damping",
    "trajectory",
    "simulation",
    "control",
];

/// Whether `stderr` names a study key (backtick-quoted `table.key`) or a flag (backtick-quoted
/// `--flag`) and gives a reason after it.
fn names_key_or_flag(stderr: &str) -> bool {
    let parts: Vec<&str> = stderr.split('`').collect();
    // Quoted segments are the odd ones; the text after segment i is parts[i + 1].
    (1..parts.len().saturating_sub(1)).step_by(2).any(|i| {
        let quoted = parts[i];
        let is_flag = quoted.starts_with("--") && quoted.len() > 2;
        let table = quoted.split('.').next().unwrap_or("");
        let is_key = (quoted.contains('.') || quoted == "name") && TABLES.contains(&table);
        let reason = parts[i + 1].trim_start_matches([':', ' ']).trim();
        (is_flag || is_key) && reason.len() >= 3
    })
}

/// Whether `stderr` states why no closed-loop run is valid: it names a `limits.*` key (a
/// run outside the physical limits) or a design key to change (an unstable loop), or gives
/// the move-feasibility advice (`lengthen trajectory.t_end`).
fn states_validity_failure(stderr: &str) -> bool {
    let names_limit = stderr
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '.'))
        .any(|w| w.starts_with("limits.") && w.len() > "limits.".len());
    let advice = [
        "lengthen trajectory.t_end",
        "`control.lqr.preset",
        "`simulation.control_rate`",
    ];
    names_limit || advice.iter().any(|a| stderr.contains(a))
}

/// What one run did.
enum Outcome {
    /// Exit 0.
    Success,
    /// A stated refusal (exit 2 naming a key or flag); the message.
    Refused(String),
    /// A stated validity failure of a closed-loop command (exit 3, no valid closed-loop
    /// run, stderr says why: [`states_validity_failure`]); its files are written.
    Invalid(String),
}

/// Runs `sfm-place --study STUDY --out OUT -q ARGS` and classifies it.
fn run(dir: &Path, study: &Path, out: &Path, cmd: &Command) -> Result<Outcome, String> {
    let output = sfm(dir)
        .arg("--study")
        .arg(study)
        .arg("--out")
        .arg(out)
        .arg("-q")
        .args(&cmd.args)
        .timeout(cmd.time_limit)
        .output()
        .map_err(|e| format!("could not run: {e}"))?;
    let stderr = String::from_utf8_lossy(&output.stderr).trim().to_string();
    let short = |s: &str| s.chars().take(600).collect::<String>();
    match output.status.code() {
        _ if stderr.contains("panicked") => Err(format!("panic: {}", short(&stderr))),
        Some(0) => Ok(Outcome::Success),
        Some(101) => Err(format!("exit 101 (panic): {}", short(&stderr))),
        Some(2) if names_key_or_flag(&stderr) => Ok(Outcome::Refused(short(&stderr))),
        Some(3) if cmd.closed_loop && states_validity_failure(&stderr) => {
            Ok(Outcome::Invalid(short(&stderr)))
        }
        Some(code) => Err(format!(
            "exit {code} without a stated key or flag: {}",
            short(&stderr)
        )),
        None => Err(format!(
            "killed (time limit {} s or signal): {}",
            cmd.time_limit.as_secs(),
            short(&stderr)
        )),
    }
}

/// Every file below `dir` (paths relative to it, sorted).
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = common::tree(dir)
        .into_iter()
        .map(PathBuf::from)
        .filter(|p| dir.join(p).is_file())
        .collect();
    out.sort();
    out
}

/// Problems with the frequency columns of one `sweep.csv`: the columns `f1_hz … fN_hz`
/// must be present and finite on every row.
fn check_sweep_csv(path: &Path, modes: u64) -> Vec<String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => return vec![format!("{}: {e}", path.display())],
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let name = path.file_name().unwrap().to_string_lossy();
    let mut problems = Vec::new();
    let mut cols = Vec::new();
    for k in 1..=modes {
        match header.iter().position(|h| *h == format!("f{k}_hz")) {
            Some(c) => cols.push((k, c)),
            None => problems.push(format!("{name}: no column f{k}_hz")),
        }
    }
    let mut blank = vec![0usize; cols.len()];
    let mut rows = 0usize;
    let mut first_bad = None;
    for (r, line) in lines.enumerate() {
        rows += 1;
        let cells: Vec<&str> = line.split(',').collect();
        for (j, (_, c)) in cols.iter().enumerate() {
            let ok = cells
                .get(*c)
                .and_then(|v| v.parse::<f64>().ok())
                .is_some_and(f64::is_finite);
            if !ok {
                blank[j] += 1;
                first_bad.get_or_insert((r + 2, line.to_string()));
            }
        }
    }
    if rows == 0 {
        problems.push(format!("{name}: no rows"));
    }
    for (j, (k, _)) in cols.iter().enumerate() {
        if blank[j] > 0 {
            problems.push(format!(
                "{name}: f{k}_hz blank or not finite on {} of {rows} rows",
                blank[j]
            ));
        }
    }
    if let Some((line_no, line)) = first_bad {
        problems.push(format!("{name}: first such row (line {line_no}): {line}"));
    }
    problems
}

/// Keys whose values depend on the clock or the machine.
const TIMING_KEYS: [&str; 7] = [
    "timing",
    "seconds",
    "elapsed",
    "search_seconds",
    "wall_s",
    "stage_seconds",
    "threads",
];

/// Removes the timing fields (and `command` of a study's summary.json, which names the
/// study file the run was started from) before comparing a run with its reload.
fn strip_timing(v: &mut serde_json::Value) {
    if let serde_json::Value::Object(map) = v {
        if map.contains_key("software") {
            map.remove("command");
        }
    }
    match v {
        serde_json::Value::Object(map) => {
            map.retain(|k, _| !TIMING_KEYS.contains(&k.as_str()));
            map.values_mut().for_each(strip_timing);
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(strip_timing),
        _ => {}
    }
}

/// The first difference between two runs' result files (CSV, JSON, the resolved study).
fn compare_outputs(a: &Path, b: &Path) -> Vec<String> {
    let wanted = |p: &PathBuf| {
        matches!(
            p.extension().and_then(|e| e.to_str()),
            Some("csv" | "json" | "toml")
        )
    };
    let fa: Vec<PathBuf> = files(a).into_iter().filter(wanted).collect();
    let fb: Vec<PathBuf> = files(b).into_iter().filter(wanted).collect();
    let mut problems = Vec::new();
    if fa != fb {
        problems.push(format!("reload wrote other files: {fa:?} vs {fb:?}"));
    }
    for rel in fa.iter().filter(|p| fb.contains(p)) {
        let ta = std::fs::read_to_string(a.join(rel)).unwrap_or_default();
        let tb = std::fs::read_to_string(b.join(rel)).unwrap_or_default();
        let name = rel.display();
        match rel.extension().and_then(|e| e.to_str()) {
            Some("json") => {
                let parse = |t: &str| serde_json::from_str::<serde_json::Value>(t);
                match (parse(&ta), parse(&tb)) {
                    (Ok(mut ja), Ok(mut jb)) => {
                        strip_timing(&mut ja);
                        strip_timing(&mut jb);
                        if ja != jb {
                            problems.push(format!(
                                "reload: {name} differs (timing aside): {}",
                                first_json_difference(&ja, &jb, String::new())
                            ));
                        }
                    }
                    _ => problems.push(format!("reload: {name} is not valid JSON")),
                }
            }
            Some("toml") => {
                let body = |t: &str| {
                    t.lines()
                        .filter(|l| !l.trim_start().starts_with('#'))
                        .collect::<Vec<_>>()
                        .join("\n")
                };
                if body(&ta) != body(&tb) {
                    problems.push(format!(
                        "reload: {name} differs: {}",
                        first_line_difference(&body(&ta), &body(&tb))
                    ));
                }
            }
            _ => {
                if ta != tb {
                    problems.push(format!(
                        "reload: {name} differs: {}",
                        first_line_difference(&ta, &tb)
                    ));
                }
            }
        }
    }
    problems
}

fn first_line_difference(a: &str, b: &str) -> String {
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    for i in 0..la.len().max(lb.len()) {
        let (x, y) = (la.get(i), lb.get(i));
        if x != y {
            return format!(
                "line {}: {:?} vs {:?}",
                i + 1,
                x.unwrap_or(&"<none>"),
                y.unwrap_or(&"<none>")
            );
        }
    }
    "line endings".into()
}

fn first_json_difference(a: &serde_json::Value, b: &serde_json::Value, at: String) -> String {
    use serde_json::Value::{Array, Object};
    match (a, b) {
        (Object(ma), Object(mb)) => {
            for (k, va) in ma {
                match mb.get(k) {
                    Some(vb) if va != vb => {
                        return first_json_difference(va, vb, format!("{at}/{k}"))
                    }
                    None => return format!("{at}/{k} missing in the reload"),
                    _ => {}
                }
            }
            format!("{at}: keys differ")
        }
        (Array(xa), Array(xb)) if xa.len() == xb.len() => {
            for (i, (va, vb)) in xa.iter().zip(xb).enumerate() {
                if va != vb {
                    return first_json_difference(va, vb, format!("{at}[{i}]"));
                }
            }
            format!("{at}: equal")
        }
        _ => {
            let s = |v: &serde_json::Value| v.to_string().chars().take(120).collect::<String>();
            format!("{at}: {} vs {}", s(a), s(b))
        }
    }
}

/// The findings of a battery run.
#[derive(Default)]
struct Findings {
    failures: Vec<String>,
    refusals: Vec<String>,
    invalid: Vec<String>,
    runs: usize,
    successes: usize,
}

impl Findings {
    fn fail(&mut self, arm: &Arm, cmd: &str, reason: String) {
        self.failures
            .push(format!("[{} / {cmd}] {reason}", arm.name));
    }

    /// Runs `cmd` on `arm` and checks the acceptance rules; `reload` also repeats it from
    /// the written resolved study.
    fn check(&mut self, dir: &Path, study: &Path, arm: &Arm, cmd: &Command, reload: bool) {
        self.runs += 1;
        let out = dir.join(format!("{}-{}", arm.name, cmd.label));
        match run(dir, study, &out, cmd) {
            Err(reason) => self.fail(arm, cmd.label, reason),
            Ok(Outcome::Refused(msg)) => {
                if cmd.label == "modes" {
                    self.fail(arm, cmd.label, format!("a sensible arm refused: {msg}"));
                } else {
                    self.refusals
                        .push(format!("[{} / {}] {msg}", arm.name, cmd.label));
                }
            }
            Ok(outcome @ (Outcome::Success | Outcome::Invalid(_))) => {
                let expected = match outcome {
                    Outcome::Invalid(msg) => {
                        self.invalid
                            .push(format!("[{} / {}] {msg}", arm.name, cmd.label));
                        3
                    }
                    _ => {
                        self.successes += 1;
                        0
                    }
                };
                let mut problems = Vec::new();
                for rel in files(&out) {
                    if rel.file_name().is_some_and(|n| n == "sweep.csv") {
                        problems.extend(
                            check_sweep_csv(&out.join(&rel), arm.modes)
                                .into_iter()
                                .map(|p| format!("{}: {p}", rel.display())),
                        );
                    }
                }
                let resolved = out.join("study.resolved.toml");
                if !resolved.is_file() {
                    problems.push("no study.resolved.toml".into());
                } else if reload {
                    let again = dir.join(format!("{}-{}-reload", arm.name, cmd.label));
                    match run(dir, &resolved, &again, cmd) {
                        Ok(Outcome::Success) if expected == 0 => {
                            problems.extend(compare_outputs(&out, &again))
                        }
                        Ok(Outcome::Invalid(_)) if expected == 3 => {
                            problems.extend(compare_outputs(&out, &again))
                        }
                        Ok(Outcome::Success | Outcome::Invalid(_)) => {
                            problems.push(format!("reload exit status differs from {expected}"))
                        }
                        Ok(Outcome::Refused(msg)) => {
                            problems.push(format!("reload refused: {msg}"))
                        }
                        Err(reason) => problems.push(format!("reload: {reason}")),
                    }
                }
                for p in problems {
                    self.fail(arm, cmd.label, p);
                }
            }
        }
    }

    /// Prints the refusals and asserts that nothing failed, listing every failure.
    fn assert_clean(self, arms: &[Arm]) {
        eprintln!(
            "battery: {} arms, {} runs, {} succeeded, {} stated validity failures (exit 3), {} refused, {} failures",
            arms.len(),
            self.runs,
            self.successes,
            self.invalid.len(),
            self.refusals.len(),
            self.failures.len()
        );
        for r in &self.refusals {
            eprintln!("refused: {r}");
        }
        for r in &self.invalid {
            eprintln!("no valid closed loop: {r}");
        }
        if !self.failures.is_empty() {
            let arms: Vec<String> = arms.iter().map(Arm::describe).collect();
            panic!(
                "{} failures in {} runs:\n{}\n\narms:\n{}",
                self.failures.len(),
                self.runs,
                self.failures.join("\n"),
                arms.join("\n")
            );
        }
    }
}

/// Runs the cheap commands on every arm and `study --quick` on the arms in `study_arms`
/// (indices), every run with the reload check. Two arms run at a time (each command is
/// mostly one thread; the sweeps' second thread is then shared), the arms with a study first
/// so the long runs do not come last; the findings are listed in arm order.
fn battery(arms: &[Arm], study_arms: &[usize]) {
    let dir = scratch();
    let mut order: Vec<usize> = study_arms.to_vec();
    order.extend((0..arms.len()).filter(|i| !study_arms.contains(i)));
    let next = AtomicUsize::new(0);
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get().min(2));
    let mut per_arm: Vec<(usize, Findings)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                s.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&i) = order.get(k) else { break done };
                        let arm = &arms[i];
                        let mut findings = Findings::default();
                        let study =
                            study_file(dir.path(), &format!("{}.toml", arm.name), &arm.toml());
                        if study_arms.contains(&i) {
                            findings.check(dir.path(), &study, arm, &study_command(), true);
                        }
                        for cmd in cheap_commands(arm) {
                            findings.check(dir.path(), &study, arm, &cmd, true);
                        }
                        done.push((i, findings));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("battery worker"))
            .collect()
    });
    per_arm.sort_by_key(|(i, _)| *i);
    let mut all = Findings::default();
    for (_, f) in per_arm {
        all.failures.extend(f.failures);
        all.refusals.extend(f.refusals);
        all.invalid.extend(f.invalid);
        all.runs += f.runs;
        all.successes += f.successes;
    }
    all.assert_clean(arms);
}

/// The battery's arms: 12 generated from seed 2026 and the hand-picked extremes.
fn battery_arms() -> Vec<Arm> {
    let mut arms = generate(2026, 12);
    arms.extend(extremes());
    arms
}

// ---------------------------------------------------------------------------------------------
// Tests of the battery's own parts

#[test]
fn generated_arms_are_physically_sensible_works() {
    for arm in battery_arms().iter().chain(&generate(7, 40)) {
        let d = arm.describe();
        assert!((0.2..=1.5).contains(&arm.length), "{d}");
        // Thin (Euler–Bernoulli) beam: slenderness L/h ≥ 60 up to the micrometre rounding.
        assert!(arm.length / arm.thickness >= 59.9, "{d}");
        // f₁ of the bare beam recomputed from the rounded section: the micrometre rounding of
        // h moves it by at most 1 µm / h ≤ 0.5 % (h ≥ 0.2 mm); the extremes reach 40 Hz.
        let f1 = arm.bare_f1();
        assert!((2.9..=41.0).contains(&f1), "f1 = {f1}: {d}");
        assert!(
            arm.width >= 0.015 - 1e-12 && arm.width <= 0.08 + 1e-12,
            "{d}"
        );
        assert!(arm.patch_width <= arm.width + 1e-12, "{d}");
        assert!((0.02..=0.06).contains(&arm.patch_length), "{d}");
        assert!((1..=5).contains(&arm.modes), "{d}");
        // Hub ratio 0.05–5 and tip ratio ≤ 4, up to the four-digit rounding (0.05 %).
        let hub = arm.hub_inertia / arm.beam_inertia();
        assert!((0.0499..=5.003).contains(&hub), "hub ratio {hub}: {d}");
        assert!(arm.tip_mass / arm.beam_mass() <= 4.003, "{d}");
        // Pairs on the beam, in order, not overlapping.
        for w in arm.pairs.windows(2) {
            assert!(w[1] - w[0] >= arm.patch_length - 1e-12, "{d}");
        }
        for a in &arm.pairs {
            assert!(
                *a >= 0.0 && *a <= arm.length - arm.patch_length + 1e-12,
                "{d}"
            );
        }
    }
}

#[test]
fn generator_is_deterministic_works() {
    let a: Vec<String> = generate(2026, 12).iter().map(Arm::toml).collect();
    let b: Vec<String> = generate(2026, 12).iter().map(Arm::toml).collect();
    assert_eq!(a, b);
    let c: Vec<String> = generate(2027, 12).iter().map(Arm::toml).collect();
    assert_ne!(a, c);
}

#[test]
fn bare_f1_matches_the_clamped_free_closed_form_works() {
    // The reference beam: L = 0.4 m, h = 2.7 mm, E = 25.24 GPa, ρ = 2030 kg/m³:
    // f₁ = 1.8751² / (2π) · 0.0027 / 0.16 · √(25.24e9 / (12 · 2030)) = 9.6122 Hz,
    // evaluated independently here with ω₁ = (β₁L)² √(E I / (ρ A L⁴)).
    let arm = &extremes()[0];
    let (b, h, l) = (arm.width, arm.thickness, arm.length);
    let i = b * h.powi(3) / 12.0;
    let omega = 1.875_104_068_711_961_f64.powi(2)
        * (arm.youngs_modulus * i / (arm.density * b * h * l.powi(4))).sqrt();
    let f = omega / (2.0 * std::f64::consts::PI);
    assert!(
        (arm.bare_f1() - f).abs() < 1e-12 * f,
        "{} vs {f}",
        arm.bare_f1()
    );
    assert!((f - 9.6122).abs() < 1e-3, "{f}");
}

#[test]
fn study_files_set_only_changed_keys_works() {
    let arms = extremes();
    // The reference arm with three modes changes one key.
    let text = arms[0].toml();
    let body: Vec<&str> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .collect();
    assert_eq!(body, ["name = \"ref-3modes\"", "[modes]", "count = 3"]);
    // Every study file parses as TOML and names its arm.
    for arm in battery_arms() {
        let v: toml::Table = arm.toml().parse().expect("valid TOML");
        assert_eq!(v["name"].as_str(), Some(arm.name.as_str()));
    }
}

#[test]
fn acceptance_predicates_work() {
    assert!(names_key_or_flag(
        "error: s.toml: `modes.plant`: must be at least modes.count = 3 (got 2)"
    ));
    assert!(names_key_or_flag(
        "error: command line: `--elements`: must be between 1 and 10000"
    ));
    assert!(!names_key_or_flag(
        "error: optimisation: all 8 evaluations failed"
    ));
    assert!(!names_key_or_flag("error: `modes.plant`"));
    assert!(!names_key_or_flag("error: `sweep.csv`: cannot write"));
    assert!(states_validity_failure(
        "error: no valid closed-loop run among 8 candidates (0 failed, 8 outside the physical limits); first: invalid: peak tracking error 0.138 rad > 0.100 rad (limits.max_peak_error)"
    ));
    assert!(states_validity_failure(
        "warning: move too fast for the arm: …; lengthen trajectory.t_end from 0.5 s to at least 0.9 s"
    ));
    assert!(!states_validity_failure(
        "error: optimisation: all 8 evaluations failed (first error: limits.)"
    ));
    assert!(!states_validity_failure("error: no valid closed-loop run"));

    let dir = scratch();
    let p = dir.path().join("sweep.csv");
    std::fs::write(
        &p,
        "a1_m,f1_hz,f2_hz,status\n0,1.5,9.5,ok\n0.1,,9.0,failed\n",
    )
    .unwrap();
    let problems = check_sweep_csv(&p, 2);
    assert_eq!(problems.len(), 2, "{problems:?}");
    assert!(problems[0].contains("f1_hz blank or not finite on 1 of 2 rows"));
    assert!(check_sweep_csv(&p, 3)
        .iter()
        .any(|s| s.contains("no column f3_hz")));
    std::fs::write(&p, "a1_m,f1_hz,status\n0,1.5,ok\n").unwrap();
    assert!(check_sweep_csv(&p, 1).is_empty());

    let mut s1: serde_json::Value =
        serde_json::from_str(r#"{"software":{},"command":"--study a.toml","x":1}"#).unwrap();
    let mut s2: serde_json::Value =
        serde_json::from_str(r#"{"software":{},"command":"--study b.toml","x":1}"#).unwrap();
    strip_timing(&mut s1);
    strip_timing(&mut s2);
    assert_eq!(s1, s2);
    let mut a: serde_json::Value =
        serde_json::from_str(r#"{"x":1,"timing":{"seconds":2},"h":[{"seconds":3,"v":1}]}"#)
            .unwrap();
    let mut b: serde_json::Value =
        serde_json::from_str(r#"{"x":1,"timing":{"seconds":9},"h":[{"seconds":4,"v":1}]}"#)
            .unwrap();
    strip_timing(&mut a);
    strip_timing(&mut b);
    assert_eq!(a, b);
}

#[test]
fn reload_comparison_captures_errors() {
    let dir = scratch();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for d in [&a, &b] {
        std::fs::create_dir_all(d.join("sub")).unwrap();
        std::fs::write(d.join("study.resolved.toml"), "name = \"x\"\n").unwrap();
        std::fs::write(d.join("plot.png"), d.display().to_string()).unwrap();
    }
    std::fs::write(a.join("sub/sweep.csv"), "f1_hz\n1.5\n").unwrap();
    std::fs::write(b.join("sub/sweep.csv"), "f1_hz\n1.5\n").unwrap();
    std::fs::write(a.join("r.json"), r#"{"v":1,"timing":{"seconds":1}}"#).unwrap();
    std::fs::write(b.join("r.json"), r#"{"v":1,"timing":{"seconds":2}}"#).unwrap();
    // Equal up to timing and the (ignored) figures.
    assert!(
        compare_outputs(&a, &b).is_empty(),
        "{:?}",
        compare_outputs(&a, &b)
    );
    // A comment line of the resolved study does not count; a value does.
    std::fs::write(b.join("study.resolved.toml"), "# other\nname = \"x\"\n").unwrap();
    assert!(compare_outputs(&a, &b).is_empty());
    std::fs::write(b.join("study.resolved.toml"), "name = \"y\"\n").unwrap();
    std::fs::write(b.join("sub/sweep.csv"), "f1_hz\n1.6\n").unwrap();
    std::fs::write(b.join("r.json"), r#"{"v":2,"timing":{"seconds":2}}"#).unwrap();
    let problems = compare_outputs(&a, &b);
    assert_eq!(problems.len(), 3, "{problems:?}");
    assert!(problems
        .iter()
        .any(|p| p.contains("r.json") && p.contains("/v: 1 vs 2")));
    assert!(problems
        .iter()
        .any(|p| p.contains("line 2: \"1.5\" vs \"1.6\"")));
    // A missing file is reported.
    std::fs::remove_file(b.join("r.json")).unwrap();
    assert!(compare_outputs(&a, &b)
        .iter()
        .any(|p| p.contains("reload wrote other files")));
}

// ---------------------------------------------------------------------------------------------
// The battery

/// Every cheap command on 17 arms, `study --quick` on one of them (the short stiff arm with
/// five modes and the hub boundary). The long floppy arm's study (heavy tip) is in the
/// large variant: it alone takes over 400 s on a loaded two-core machine.
#[test]
fn battery_every_command_on_sensible_arms_works() {
    let arms = battery_arms();
    let study_on = [14];
    battery(&arms, &study_on);
}

/// The larger variant: 40 more arms from another seed, `study --quick` on every fourth.
/// About 15–30 minutes on two cores.
#[test]
#[ignore = "large variant; run with --ignored"]
fn battery_large_works() {
    let mut arms = generate(4242, 40);
    arms.extend(battery_arms());
    let mut study_on: Vec<usize> = (0..arms.len()).step_by(4).collect();
    // The long floppy arm (index 15 of the main battery's arms).
    study_on.push(40 + 15);
    battery(&arms, &study_on);
}

/// The same arms with the reference mode count (2): separates what fails because a mode
/// count other than the reference's is not yet followed by the other defaults (`modes.plant`,
/// `control.lqr.q`) from what fails on the arm itself. `study --quick` on the long floppy arm.
#[test]
#[ignore = "diagnostic variant; run with --ignored"]
fn battery_reference_mode_count_works() {
    let arms: Vec<Arm> = battery_arms()
        .into_iter()
        .map(|mut arm| {
            arm.modes = reference::MODES;
            arm.name.push_str("-m2");
            arm
        })
        .collect();
    battery(&arms, &[15]);
}
