//! Lockstep runs against the single run: every lane of a [`Lockstep`] run must give the
//! metrics and extremes of [`Simulator::run`] on the same plant and controller bit for
//! bit (the lockstep step performs the same operations in the same order per lane), for
//! every controller, with and without the brake, with padding lanes, a lane that fails
//! in set-up and a lane that blows up mid-run.

use sfm_place::config::{parse_study, Needs};
use sfm_place::dynamics::ReducedModel;
use sfm_place::fe::ModalSolver;
use sfm_place::model::{ControllerKind, Layout, Study};
use sfm_place::sim::StrainProbes;
use sfm_place::sim::{
    build_controller, evaluate_checked, evaluate_checked_many, plant_and_modes, strain_probes,
    EvalWorkspace, Lockstep, LockstepRun, Metrics, RunExtremes, RunSettings, Simulator, LANES,
};

/// The plants and strain probes of `layouts` on `study`.
fn plants(study: &Study, layouts: &[Layout]) -> Vec<(ReducedModel, StrainProbes)> {
    let mut solver = ModalSolver::new();
    layouts
        .iter()
        .map(|l| {
            let (plant, modes) = plant_and_modes(study, l, &mut solver).expect("plant");
            let probes = strain_probes(study, l, &plant, &modes);
            (plant, probes)
        })
        .collect()
}

/// The single run of `kind` (designed for `design`) on `plant` (strain tracked).
fn single(
    study: &Study,
    kind: ControllerKind,
    (plant, probes): &(ReducedModel, StrainProbes),
    design: &ReducedModel,
) -> Result<(Metrics, RunExtremes), String> {
    let s = RunSettings::from_study(study);
    let mut sim = Simulator::new();
    sim.set_strain_probes(Some(probes.clone()));
    let mut c = build_controller(kind, study, design).expect("controller");
    sim.run(plant, c.as_mut(), &s, None)
        .map(|mut m| {
            (m.loop_spectral_radius, m.loop_spectral_radius_after_stop) = (0.0, None);
            (m, sim.extremes())
        })
        .map_err(|e| e.to_string())
}

/// The lockstep run of `kind` (designed for `designs`) on `plants` (strain tracked).
fn lockstep(
    study: &Study,
    kind: ControllerKind,
    plants: &[(ReducedModel, StrainProbes)],
    designs: &[(ReducedModel, StrainProbes)],
) -> Vec<Result<(Metrics, RunExtremes), String>> {
    let s = RunSettings::from_study(study);
    let mut controllers: Vec<_> = designs
        .iter()
        .map(|(p, _)| build_controller(kind, study, p).expect("controller"))
        .collect();
    let mut runs: Vec<LockstepRun<'_>> = plants
        .iter()
        .zip(controllers.iter_mut())
        .map(|((plant, probes), c)| LockstepRun {
            plant,
            controller: c.as_mut(),
            probes: Some(probes),
        })
        .collect();
    Lockstep::new()
        .run(&mut runs, &s)
        .into_iter()
        .map(|r| r.map_err(|e| e.to_string()))
        .collect()
}

/// Bit-for-bit equality of two results (the Debug form of f64 is its shortest
/// round-trip representation: equal strings are equal bits, signs of zero included).
fn same(a: &Result<(Metrics, RunExtremes), String>, b: &Result<(Metrics, RunExtremes), String>) {
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

fn layouts() -> Vec<Layout> {
    [(0.0, 0.1), (0.04, 0.255), (0.1, 0.3), (0.2, 0.35)]
        .into_iter()
        .map(|(a, b)| Layout::new(vec![a, b]))
        .collect()
}

#[test]
fn lockstep_equals_single_runs_works() {
    for brake in [false, true] {
        let mut study = Study::default();
        study.simulation.brake = brake;
        let ps = plants(&study, &layouts());
        for kind in [
            ControllerKind::Composite,
            ControllerKind::Smc,
            ControllerKind::SmcPzt,
        ] {
            let got = lockstep(&study, kind, &ps, &ps);
            assert_eq!(got.len(), LANES);
            for (g, p) in got.iter().zip(&ps) {
                assert!(g.is_ok(), "{kind:?} brake {brake}: {g:?}");
                same(g, &single(&study, kind, p, &p.0));
            }
        }
    }
}

#[test]
fn lockstep_padding_and_failures_works() {
    let study = Study::default();
    let designs = plants(&study, &layouts()[..3]);
    let mut ps = designs.clone();
    // Lane 1 fails in set-up (negative damping), lane 2 blows up mid-run (the tip test
    // against a tiny arm length).
    ps[1].0.zeta[0] = -0.1;
    ps[2].0.tip_radius = 1e-7;
    let kind = ControllerKind::Composite;
    let got = lockstep(&study, kind, &ps, &designs);
    assert_eq!(got.len(), 3);
    assert!(got[0].is_ok());
    assert!(
        got[1].as_ref().is_err_and(|e| e.contains("damping")),
        "{:?}",
        got[1]
    );
    assert!(
        got[2].as_ref().is_err_and(|e| e.contains("tip deflection")),
        "{:?}",
        got[2]
    );
    for ((g, p), d) in got.iter().zip(&ps).zip(&designs) {
        same(g, &single(&study, kind, p, &d.0));
    }
    // One lane alone.
    let got = lockstep(&study, kind, &ps[..1], &designs[..1]);
    same(&got[0], &single(&study, kind, &ps[0], &designs[0].0));
}

#[test]
fn lockstep_other_arm_works() {
    // An arm unlike the reference (short brass beam, light tip), three plant modes.
    let text = r#"
[beam]
length = 0.3
thickness = 0.0015
youngs_modulus = 100e9
density = 8500.0
[tip]
mass = 0.01
[modes]
plant = 3
"#;
    let study = parse_study(text, "brass.toml")
        .and_then(|f| {
            f.resolve(
                "brass.toml",
                Needs {
                    layout: false,
                    controller: true,
                    simulation: true,
                },
            )
        })
        .expect("study");
    let ls: Vec<Layout> = [(0.0, 0.08), (0.02, 0.16), (0.1, 0.2)]
        .into_iter()
        .map(|(a, b)| Layout::new(vec![a, b]))
        .collect();
    let ps = plants(&study, &ls);
    for kind in [ControllerKind::Composite, ControllerKind::Smc] {
        let got = lockstep(&study, kind, &ps, &ps);
        for (g, p) in got.iter().zip(&ps) {
            assert!(g.is_ok(), "{g:?}");
            same(g, &single(&study, kind, p, &p.0));
        }
    }
}

/// [`evaluate_checked_many`] against [`evaluate_checked`] one by one: metrics (loop radii
/// included), validity and errors, bit for bit.
fn many_equals_single(study: &Study, kind: ControllerKind, layouts: &[Layout]) {
    let mut ws = EvalWorkspace::new();
    let got = evaluate_checked_many(study, layouts, kind, &mut ws);
    let mut ws1 = EvalWorkspace::new();
    for (g, l) in got.iter().zip(layouts) {
        let one = evaluate_checked(study, l, kind, &mut ws1);
        assert_eq!(format!("{g:?}"), format!("{one:?}"), "{l:?}");
    }
}

#[test]
fn evaluate_checked_many_works() {
    let mut ls = layouts();
    // Overlapping pairs: the plant cannot be built, the row fails before its run.
    ls[2] = Layout::new(vec![0.1, 0.11]);
    for brake in [false, true] {
        let mut study = Study::default();
        study.simulation.brake = brake;
        for kind in [ControllerKind::Composite, ControllerKind::SmcPzt] {
            many_equals_single(&study, kind, &ls);
            many_equals_single(&study, kind, &ls[..3]);
        }
    }
    // Where the single path is not the plain run (RK4), each candidate goes alone.
    let mut rk4 = Study::default();
    rk4.simulation.integrator = sfm_place::model::IntegratorKind::Rk4;
    many_equals_single(&rk4, ControllerKind::Smc, &ls[..2]);
}
