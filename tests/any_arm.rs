//! Regression tests: a user's own arm, written as a study with only the keys that differ
//! from the reference. Each test names the failure it pins; the studies are unlike the
//! reference arm (a 0.8 m steel arm with 3 modes, a 0.2 m aluminium arm, one mode, a
//! 3000 Hz controller).

use proptest::prelude::*;
use sfm_place::config::{
    load_raw_study, mesh_warnings, parse_study, study_to_toml, Needs, Overrides,
};
use sfm_place::model::{ControllerKind, LqrPreset, SimulationSettings, Study};
use sfm_place::Error;

/// A 0.8 m steel arm (E = 200 GPa, ρ = 7850 kg/m³) with a heavier hub and tip, 3 modes.
const STEEL_3: &str = "\
[beam]\nlength = 0.8\nwidth = 0.04\nthickness = 0.003\ndensity = 7850.0\nyoungs_modulus = 200e9\n\
[hub]\ninertia = 2e-3\nradius = 0.03\n\
[tip]\nmass = 0.1\n\
[modes]\ncount = 3\n";

/// A 0.2 m aluminium arm: the reference layout (a pair at 0.255 m) is off the beam.
const ALU_SHORT: &str = "\
[beam]\nlength = 0.2\ndensity = 2700.0\nyoungs_modulus = 70e9\n";

/// Every command's resolution path: frequency sweep/search, `modes`, closed-loop
/// sweep/search, simulate and the study pipeline.
const PATHS: [Needs; 4] = [
    Needs::NONE,
    Needs::MODES,
    Needs {
        layout: false,
        controller: true,
        simulation: true,
    },
    Needs::ALL,
];

fn resolve(text: &str, needs: Needs) -> sfm_place::Result<Study> {
    parse_study(text, "arm.toml")?.resolve("arm.toml", needs)
}

/// The single study errors of a result (one or several).
fn errors(e: Error) -> Vec<(String, String, String)> {
    match e {
        Error::Study { file, key, reason } => vec![(file, key, reason)],
        Error::StudyErrors(v) => v.into_iter().flat_map(errors).collect(),
        other => panic!("not a study error: {other}"),
    }
}

#[test]
fn modes_count_3_alone_works() {
    // Was: `modes.plant`: must be at least modes.count = 3 (got 2), then the paper Q
    // length error, for every command.
    for needs in PATHS {
        let s = resolve(STEEL_3, needs).unwrap();
        assert_eq!((s.modes.count, s.modes.plant), (3, 3));
        assert_eq!(s.control.lqr.preset, LqrPreset::Bryson);
    }
}

#[test]
fn modes_count_1_works() {
    for needs in PATHS {
        let s = resolve("[modes]\ncount = 1\n", needs).unwrap();
        assert_eq!((s.modes.count, s.modes.plant), (1, 1));
    }
}

#[test]
fn paper_preset_with_other_mode_count_captures_errors() {
    // Asking for the paper's 4-entry Q with 3 modes is an error only where the
    // controller is used, and it says how Q is ordered and what to do.
    let text = format!("{STEEL_3}[control.lqr]\npreset = \"paper\"\n");
    assert!(resolve(&text, Needs::MODES).is_ok());
    let e = errors(resolve(&text, Needs::ALL).unwrap_err());
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].1, "control.lqr.preset");
    assert!(
        e[0].2.contains("6 entries") && e[0].2.contains("bryson"),
        "{}",
        e[0].2
    );
    assert!(
        e[0].2.contains("tip deflections of modes 1..n"),
        "{}",
        e[0].2
    );
}

#[test]
fn short_beam_without_layout_works() {
    // Was: `beam.length = 0.2` failed every command on the unused default layout.
    assert!(resolve(ALU_SHORT, Needs::NONE).is_ok());
    assert!(resolve(ALU_SHORT, Needs::for_criteria(true)).is_ok());
    // A command that uses the layout names the key and the flag, with a layout that fits.
    let e = errors(resolve(ALU_SHORT, Needs::MODES).unwrap_err());
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].1, "placement.pairs");
    assert!(e[0].2.contains("--placement"), "{}", e[0].2);
    let hint = e[0].2.split("placement.pairs = ").last().unwrap();
    let fixed = format!("{ALU_SHORT}[placement]\npairs = {hint}\n");
    let s = resolve(&fixed, Needs::ALL).unwrap();
    assert_eq!(
        s.layout.pairs(),
        2,
        "the suggestion keeps the two pairs: {hint}"
    );
}

#[test]
fn control_rate_3000_works() {
    // Unset step: follows the control rate, 1/(3000 · 3) s.
    let s = resolve("[simulation]\ncontrol_rate = 3000.0\n", Needs::ALL).unwrap();
    assert!((s.simulation.step - 1.0 / 9000.0).abs() < 1e-18);
    // A set step that does not divide: the error gives the nearest step that does.
    let text = "[simulation]\ncontrol_rate = 3000.0\nstep = 1e-4\n";
    assert!(resolve(text, Needs::NONE).is_ok());
    let e = errors(resolve(text, Needs::ALL).unwrap_err());
    assert_eq!(e[0].1, "simulation.step");
    let v: f64 = e[0]
        .2
        .split("use simulation.step = ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(SimulationSettings::divides(v, 3000.0));
    assert!((v - 1.0 / 9000.0).abs() < 1e-18, "{v}");
}

#[test]
fn modes_flag_and_key_agree_works() {
    // Was: `--modes N` raised modes.plant, `modes.count = N` did not.
    let by_key = resolve(STEEL_3, Needs::ALL).unwrap();
    let text = STEEL_3.replace("[modes]\ncount = 3\n", "");
    let mut raw = parse_study(&text, "arm.toml").unwrap();
    raw.apply(&Overrides {
        modes: Some(3),
        ..Overrides::default()
    });
    assert_eq!(raw.resolve("arm.toml", Needs::ALL).unwrap(), by_key);
    // An explicit modes.plant below the count is refused the same way by both.
    let low = format!("{text}[modes]\nplant = 2\n");
    let key_err = errors(
        resolve(
            &low.replace("plant = 2", "plant = 2\ncount = 3"),
            Needs::MODES,
        )
        .unwrap_err(),
    );
    let mut raw = parse_study(&low, "arm.toml").unwrap();
    raw.apply(&Overrides {
        modes: Some(3),
        ..Overrides::default()
    });
    let flag_err = errors(raw.resolve("arm.toml", Needs::MODES).unwrap_err());
    assert_eq!(key_err, flag_err);
    assert!(
        key_err[0].2.contains("use modes.plant = 3"),
        "{}",
        key_err[0].2
    );
}

#[test]
fn resolved_modes_3_reloads_works() {
    // Was: the study.resolved.toml of `modes --modes 3` could not be read back.
    let o = Overrides {
        modes: Some(3),
        ..Overrides::default()
    };
    let (raw, file) = load_raw_study(None, &o).unwrap();
    let s = raw.resolve(&file, Needs::MODES).unwrap();
    assert_eq!((s.modes.count, s.modes.plant), (3, 3));
    let text = study_to_toml(&s);
    let back = parse_study(&text, "study.resolved.toml").unwrap();
    assert_eq!(
        back.resolve("study.resolved.toml", Needs::MODES).unwrap(),
        s
    );
}

#[test]
fn all_errors_at_once_captures_errors() {
    let text = "[beam]\nlength = -1.0\n[hub]\ninertia = 0.0\n[damping]\nratio = 1.5\n\
                [simulation]\ncontrol_rate = 3000.0\nstep = 1e-4\n";
    let e = errors(resolve(text, Needs::ALL).unwrap_err());
    let keys: Vec<&str> = e.iter().map(|(_, k, _)| k.as_str()).collect();
    assert_eq!(
        keys,
        [
            "beam.length",
            "hub.inertia",
            "damping.ratio",
            "simulation.step"
        ],
        "{e:?}"
    );
    assert!(e.iter().all(|(f, _, _)| f == "arm.toml"));
    // One line each.
    let msg = resolve(text, Needs::ALL).unwrap_err().to_string();
    assert_eq!(msg.lines().count(), 4, "{msg}");
}

#[test]
fn unnamed_study_takes_file_stem_works() {
    // Was: an unnamed study wrote into results/paper/, beside the reference results.
    let s = parse_study("", "studies/my-arm.toml").unwrap();
    assert_eq!(
        s.resolve("studies/my-arm.toml", Needs::NONE).unwrap().name,
        "my-arm"
    );
    // The built-in reference study keeps its name.
    let (raw, file) = load_raw_study(None, &Overrides::default()).unwrap();
    assert_eq!(raw.resolve(&file, Needs::ALL).unwrap().name, "paper");
}

#[test]
fn mesh_warning_works() {
    // Was: mesh.elements = 1 compared a 4-element patched mesh with a 1-element bare one
    // in silence. The reference layout's edges at 0, 0.04, 0.255, 0.295 m cut the beam
    // into 4 segments: at least 4 elements.
    let s = resolve("[mesh]\nelements = 1\n[modes]\ncount = 1\n", Needs::ALL).unwrap();
    let w = mesh_warnings(&s);
    assert_eq!(w.len(), 1);
    assert!(
        w[0].contains("mesh.elements = 1") && w[0].contains("has 4 elements"),
        "{}",
        w[0]
    );
    assert!(mesh_warnings(&Study::default()).is_empty());
}

#[test]
fn default_weights_stabilise_another_arm_works() {
    // Was: the paper's absolute Q, R (tuned to the reference arm) left the composite loop
    // of another arm unstable. The default Bryson weights scale with the arm.
    let mut text = STEEL_3.replace("count = 3", "count = 2");
    text.push_str("[placement]\npairs = [0.0, 0.4]\n[simulation]\nduration = 0.6\n");
    let bryson = resolve(&text, Needs::ALL).unwrap();
    let r =
        sfm_place::workflow::SimulationReport::run(&bryson, ControllerKind::Composite, None, 10)
            .unwrap();
    let rho = r.main.metrics.loop_spectral_radius;
    assert!(rho < 1.0, "default weights: loop spectral radius {rho}");
    let paper = resolve(
        &format!("{text}[control.lqr]\npreset = \"paper\"\n"),
        Needs::ALL,
    )
    .unwrap();
    let r = sfm_place::workflow::SimulationReport::run(&paper, ControllerKind::Composite, None, 10);
    if let Ok(r) = r {
        let rho_paper = r.main.metrics.loop_spectral_radius;
        assert!(rho_paper > rho, "paper {rho_paper} vs default {rho}");
    }
}

// ---------------------------------------------------------------------------------------
// Property: the resolved study always reloads to the same run.

/// A valid study with only some keys set: varied arms, 1–5 modes, optional keys.
fn study_text() -> impl Strategy<Value = String> {
    (
        (
            0.3f64..1.2,
            0.01f64..0.05,
            0.001f64..0.005,
            1000.0f64..8000.0,
            20e9f64..210e9,
        ),
        (1usize..=5, prop::option::of(0usize..3), 10usize..80),
        prop::option::of(prop::sample::select(vec![
            1000.0, 2000.0, 2500.0, 3000.0, 7000.0,
        ])),
        prop::option::of(1e-5f64..2e-4),
        (
            prop::option::of(prop::bool::ANY),
            prop::option::of(1e-4f64..1e-2),
        ),
        (
            prop::option::of(1usize..=3),
            prop::bool::ANY,
            prop::option::of(0.0f64..0.05),
        ),
    )
        .prop_map(|(beam, modes, rate, step, lqr, extra)| {
            let (length, width, thickness, density, e) = beam;
            let (count, plant_extra, elements) = modes;
            let mut t = format!(
                "[beam]\nlength = {length:?}\nwidth = {width:?}\nthickness = {thickness:?}\n\
                 density = {density:?}\nyoungs_modulus = {e:?}\n[mesh]\nelements = {elements}\n\
                 [modes]\ncount = {count}\n"
            );
            if let Some(x) = plant_extra {
                t.push_str(&format!("plant = {}\n", count + x));
            }
            t.push_str("[simulation]\nduration = 0.5\n");
            if let Some(r) = rate {
                t.push_str(&format!("control_rate = {r:?}\n"));
            }
            if let (Some(h), Some(r)) = (step, rate) {
                // A set step that divides the period.
                let h = SimulationSettings::nearest_dividing_step(h, r);
                t.push_str(&format!("step = {h:?}\n"));
            }
            let (paper, tip) = lqr;
            t.push_str("[control.lqr]\n");
            match paper {
                Some(true) => {
                    let q: Vec<f64> = (0..2 * count).map(|i| 10f64.powi(5 - i as i32)).collect();
                    t.push_str(&format!("preset = \"paper\"\nq = {q:?}\n"));
                }
                Some(false) => t.push_str("preset = \"bryson\"\n"),
                None => {}
            }
            if let Some(w) = tip {
                t.push_str(&format!("bryson_tip = {w:?}\n"));
            }
            let (pairs, named, gap) = extra;
            if let Some(p) = pairs {
                let span = length - 0.04;
                let a: Vec<f64> = (0..p).map(|i| i as f64 * span / p as f64).collect();
                t.push_str(&format!("[placement]\npairs = {a:?}\n"));
                if let Some(g) = gap {
                    let pitch = span / p as f64;
                    if p == 1 || pitch >= 0.04 + g {
                        t.push_str(&format!("min_gap = {g:?}\n"));
                    }
                }
            }
            if named {
                t = format!("name = \"my-arm\"\n{t}");
            }
            t
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn resolved_study_reloads_works(text in study_text()) {
        for needs in PATHS {
            let s = resolve(&text, needs).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
            let written = study_to_toml(&s);
            let back = parse_study(&written, "study.resolved.toml")
                .and_then(|r| r.resolve("study.resolved.toml", needs))
                .map_err(|e| TestCaseError::fail(format!("{e}\n{written}")))?;
            prop_assert_eq!(&back, &s);
            // Written again, byte for byte the same file.
            prop_assert_eq!(study_to_toml(&back), written);
        }
    }
}
