//! Study files (docs/formats.md, *Study files*): the embedded reference study, the
//! resolved-study round trip, and every validation rule of `StudyFile::into_study`.

use sfm_place::config::{
    load_study, parse_study, study_to_toml, Overrides, EMBEDDED_STUDY, EMBEDDED_STUDY_NAME,
};
use sfm_place::model::{Boundary, KappaModel, LqrPreset, Study};
use sfm_place::Error;

fn parse(text: &str) -> sfm_place::Result<Study> {
    parse_study(text, "t.toml")?.into_study("t.toml")
}

/// Parses `text`, expects a study error naming `key`; returns the reason.
#[track_caller]
fn rejects(text: &str, key: &str) -> String {
    match parse(text) {
        Err(Error::Study {
            file,
            key: k,
            reason,
        }) => {
            assert_eq!(file, "t.toml");
            assert_eq!(k, key, "wrong key for {text:?}: {reason}");
            reason
        }
        other => panic!("{text:?} should be rejected at `{key}`, got {other:?}"),
    }
}

/// The published method's study: the built-in defaults with the `paper` κ and the
/// published rate gain 3000 V s/rad pinned.
fn paper_study() -> Study {
    let mut s = Study::default();
    s.arm.actuator.kappa_model = KappaModel::Paper;
    s.control.pzt.rate_gain = sfm_place::model::PztSettings::PAPER_RATE_GAIN;
    s
}

#[test]
fn embedded_study_is_the_reference_works() {
    let s = parse_study(EMBEDDED_STUDY, EMBEDDED_STUDY_NAME)
        .unwrap()
        .into_study(EMBEDDED_STUDY_NAME)
        .unwrap();
    assert_eq!(s, paper_study());
    assert_eq!(
        load_study(None, &Overrides::default()).unwrap(),
        paper_study()
    );
    // An empty file takes the built-in defaults: the reference values, except the name
    // (the file's stem) and the LQR weights (Bryson's, scaled from the arm, at the
    // reference arm's scales), which the reference study pins.
    let mut expected = Study {
        name: "t".into(),
        ..Study::default()
    };
    expected.control.lqr.preset = sfm_place::model::LqrPreset::Bryson;
    assert_eq!(parse("").unwrap(), expected);
}

#[test]
fn studies_folder_paper_is_the_embedded_one_works() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/paper.toml");
    assert_eq!(
        load_study(Some(&path), &Overrides::default()).unwrap(),
        paper_study()
    );
}

#[test]
fn resolved_round_trip_works() {
    // The reference, and a study with every section changed.
    let text = r#"
name = "other"
[beam]
length = 0.5
youngs_modulus = 70e9
[hub]
radius = 0.0
[tip]
mass = 0.0
rotary_inertia = 1e-6
[actuator]
kappa_model = 0.0123
d31 = -1.9e-10
[placement]
pairs = [0.3, 0.1]
min_gap = 0.01
[mesh]
elements = 37
boundary = "hub"
[modes]
count = 3
plant = 5
[damping]
ratio = 0.02
[trajectory]
theta_end = -0.7
[simulation]
step = 5e-5
control_rate = 1000
initial_q = [1e-3, -2e-4]
brake = true
[control]
piezo_hub_coupling = "paper"
[control.smc]
boundary_layer = 0.0
[control.lqr]
preset = "bryson"
q = [1.0, 2.0]
lqr = "continuous"
fast_state = "scaled"
fast_design = "coupled"
[control.pzt]
rate_gain = 0.0
"#;
    let changed = parse(text).unwrap();
    assert_eq!(changed.arm.actuator.kappa_model, KappaModel::Value(0.0123));
    assert_eq!(changed.layout.starts(), &[0.1, 0.3]);
    assert_eq!(changed.mesh.boundary, Boundary::Hub);
    assert_eq!(changed.control.lqr.preset, LqrPreset::Bryson);
    for study in [Study::default(), changed] {
        let resolved = study_to_toml(&study);
        assert_eq!(parse(&resolved).unwrap(), study, "{resolved}");
    }
    // "block-force" round-trips as a string.
    let s = parse("[actuator]\nkappa_model = \"block-force\"").unwrap();
    assert_eq!(s.arm.actuator.kappa_model, KappaModel::BlockForce);
    assert_eq!(parse(&study_to_toml(&s)).unwrap(), s);
}

#[test]
fn overrides_work() {
    let o = Overrides {
        placement: Some(vec![0.1]),
        elements: Some(40),
        boundary: Some(Boundary::Hub),
        modes: Some(4),
        feedback: Some(sfm_place::model::FeedbackKind::Output),
    };
    let mut raw = parse_study(EMBEDDED_STUDY, EMBEDDED_STUDY_NAME).unwrap();
    raw.apply(&o);
    assert_eq!(raw.control.feedback, sfm_place::model::FeedbackKind::Output);
    // `modes` uses no controller: the reference study's 2-mode paper Q does not matter.
    let s = raw
        .clone()
        .resolve(EMBEDDED_STUDY_NAME, sfm_place::config::Needs::MODES)
        .unwrap();
    assert_eq!(s.layout.starts(), &[0.1]);
    assert_eq!((s.mesh.elements, s.mesh.boundary), (40, Boundary::Hub));
    // modes.plant follows the count (the reference study leaves it unset).
    assert_eq!((s.modes.count, s.modes.plant), (4, 4));
    // A command with the controller: the pinned paper Q has 4 entries, not 2 x 4.
    let e = raw.into_study(EMBEDDED_STUDY_NAME).unwrap_err().to_string();
    assert!(
        e.contains("control.lqr.q") && e.contains("8 entries"),
        "{e}"
    );
}

#[test]
fn overrides_captures_errors() {
    let cases: [(Overrides, &str); 4] = [
        (
            Overrides {
                placement: Some(vec![0.0, 0.02]),
                ..Default::default()
            },
            "--placement",
        ),
        (
            Overrides {
                elements: Some(0),
                ..Default::default()
            },
            "--elements",
        ),
        (
            Overrides {
                elements: Some(20_001),
                ..Default::default()
            },
            "--elements",
        ),
        (
            Overrides {
                modes: Some(0),
                ..Default::default()
            },
            "--modes",
        ),
    ];
    for (o, flag) in cases {
        match load_study(None, &o) {
            Err(Error::Study { file, key, .. }) => {
                assert_eq!((file.as_str(), key.as_str()), ("command line", flag));
            }
            other => panic!("{o:?}: expected a study error, got {other:?}"),
        }
    }
    // A missing study file is bad input naming --study.
    let e = load_study(
        Some(std::path::Path::new("/no/such/study.toml")),
        &Overrides::default(),
    )
    .unwrap_err();
    assert!(e.is_bad_input());
    assert!(matches!(e, Error::Study { ref key, .. } if key == "--study"));
}

#[test]
fn syntax_and_type_errors_captures_errors() {
    let r = rejects("[beam]\nlength = 0.4\ncolour = 3\n", "beam.colour");
    assert!(r.contains("line 3"), "{r}");
    assert!(r.contains("unknown field"), "{r}");
    rejects("[beam]\nlength = \"long\"\n", "beam.length");
    rejects("[mesh]\nelements = 1.5\n", "mesh.elements");
    rejects("[mesh]\nelements = -3\n", "mesh.elements");
    rejects("[mesh]\nboundary = \"pinned\"\n", "mesh.boundary");
    rejects("[control.lqr]\npreset = \"lqg\"\n", "control.lqr.preset");
    rejects(
        "[actuator]\nkappa_model = \"magic\"\n",
        "actuator.kappa_model",
    );
    rejects("[beams]\nlength = 1.0\n", "beams");
    rejects("nme = \"x\"\n", "nme");
    rejects(
        "[control.smc]\nlambda = 50.0\ngamma = 1.0\n",
        "control.smc.gamma",
    );
    let r = rejects("[beam]\nlength = = 0.4\n", "beam.length");
    assert!(r.contains("line 2"), "{r}");
}

#[test]
fn number_rules_captures_errors() {
    // (text, key): each breaks exactly one rule.
    let cases = [
        ("name = \"\"", "name"),
        ("name = \"a/b\"", "name"),
        ("[beam]\nlength = -0.4", "beam.length"),
        ("[beam]\nlength = nan", "beam.length"),
        ("[beam]\nwidth = 0.0", "beam.width"),
        ("[beam]\nthickness = inf", "beam.thickness"),
        ("[beam]\ndensity = -1.0", "beam.density"),
        ("[beam]\nyoungs_modulus = 0", "beam.youngs_modulus"),
        ("[hub]\ninertia = 0.0", "hub.inertia"),
        ("[hub]\nradius = -0.01", "hub.radius"),
        ("[tip]\nmass = -0.03", "tip.mass"),
        ("[tip]\nrotary_inertia = nan", "tip.rotary_inertia"),
        ("[actuator]\nlength = 0.0", "actuator.length"),
        ("[actuator]\nwidth = -1.0", "actuator.width"),
        ("[actuator]\nthickness = 0.0", "actuator.thickness"),
        ("[actuator]\ndensity = 0.0", "actuator.density"),
        (
            "[actuator]\nyoungs_modulus = -5.0",
            "actuator.youngs_modulus",
        ),
        ("[actuator]\nd31 = 0.0", "actuator.d31"),
        ("[actuator]\nd31 = nan", "actuator.d31"),
        ("[actuator]\nmax_voltage = 0.0", "actuator.max_voltage"),
        ("[actuator]\nkappa_model = -0.01", "actuator.kappa_model"),
        (
            "[actuator]\nlength = 0.5\n[placement]\npairs = []",
            "actuator.length",
        ),
        ("[placement]\npairs = [0.37]", "placement.pairs"),
        ("[placement]\npairs = [-0.01]", "placement.pairs"),
        ("[placement]\npairs = [0.0, 0.03]", "placement.pairs"),
        ("[placement]\npairs = [0.0, nan]", "placement.pairs"),
        (
            "[placement]\npairs = [0.0, 0.04]\nmin_gap = 0.01",
            "placement.pairs",
        ),
        ("[placement]\nmin_gap = -0.01", "placement.min_gap"),
        ("[mesh]\nelements = 0", "mesh.elements"),
        ("[mesh]\nelements = 20001", "mesh.elements"),
        ("[modes]\ncount = 0", "modes.count"),
        ("[modes]\ncount = 3\nplant = 2", "modes.plant"),
        ("[mesh]\nelements = 1\n[modes]\nplant = 3", "modes.plant"),
        ("[damping]\nratio = 1.0", "damping.ratio"),
        ("[damping]\nratio = -0.1", "damping.ratio"),
        ("[trajectory]\ntheta0 = nan", "trajectory.theta0"),
        ("[trajectory]\ntheta_end = inf", "trajectory.theta_end"),
        ("[trajectory]\nt_end = 0.0", "trajectory.t_end"),
        ("[simulation]\nduration = 0.0", "simulation.duration"),
        ("[simulation]\nstep = 0.0", "simulation.step"),
        ("[simulation]\nstep = 3e-4", "simulation.step"),
        ("[simulation]\nstep = 1e-3", "simulation.step"),
        (
            "[simulation]\ncontrol_rate = -1.0",
            "simulation.control_rate",
        ),
        (
            "[simulation]\ninitial_q = [0.0, nan]",
            "simulation.initial_q",
        ),
        (
            "[simulation]\ninitial_q = [0.0, 0.0, 0.0]",
            "simulation.initial_q",
        ),
        (
            "[simulation]\ninitial_rate = inf",
            "simulation.initial_rate",
        ),
        ("[control]\nmax_torque = 0.0", "control.max_torque"),
        ("[control.smc]\nlambda = 0.0", "control.smc.lambda"),
        ("[control.smc]\ndelta = -0.1", "control.smc.delta"),
        ("[control.smc]\nk1 = 0.0", "control.smc.k1"),
        ("[control.smc]\nk2 = nan", "control.smc.k2"),
        ("[control.smc]\nk3 = -3.0", "control.smc.k3"),
        (
            "[control.smc]\nboundary_layer = -0.03",
            "control.smc.boundary_layer",
        ),
        ("[control.lqr]\nq = [1.0, 2.0, -3.0, 4.0]", "control.lqr.q"),
        ("[control.lqr]\nq = [1.0, 2.0, nan, 4.0]", "control.lqr.q"),
        (
            "[control.lqr]\npreset = \"paper\"\nq = [1.0, 2.0]",
            "control.lqr.q",
        ),
        ("[control.lqr]\nr_torque = 0.0", "control.lqr.r_torque"),
        ("[control.lqr]\nr_voltage = -3.0", "control.lqr.r_voltage"),
        ("[control.lqr]\nbryson_tip = 0.0", "control.lqr.bryson_tip"),
        (
            "[control.lqr]\nbryson_torque = 0.0",
            "control.lqr.bryson_torque",
        ),
        (
            "[control.lqr]\nbryson_voltage = 0.0",
            "control.lqr.bryson_voltage",
        ),
        (
            "[control.lqr]\nbryson_scale = 0.0",
            "control.lqr.bryson_scale",
        ),
        ("[control.pzt]\nrate_gain = -1.0", "control.pzt.rate_gain"),
    ];
    for (text, key) in cases {
        rejects(text, key);
    }
}

#[test]
fn boundary_values_accepted_works() {
    // Edges of the rules that must pass: zero tip mass and hub radius, a pair flush with
    // the tip, pairs exactly touching, the Q length not checked for the Bryson preset,
    // a step equal to the control period, the largest mesh (1000 elements).
    let ok = [
        "[tip]\nmass = 0.0\n[hub]\nradius = 0.0",
        "[placement]\npairs = [0.36]",
        "[placement]\npairs = [0.0, 0.04, 0.08]",
        "[placement]\npairs = []",
        "[control.lqr]\npreset = \"bryson\"\nq = []",
        "[simulation]\nstep = 5e-4",
        "[simulation]\nstep = 2.5e-5",
        "[mesh]\nelements = 1000",
        "[actuator]\nkappa_model = 1",
        "[beam]\nlength = 1",
    ];
    for text in ok {
        parse(text).unwrap_or_else(|e| panic!("{text:?} rejected: {e}"));
    }
}
