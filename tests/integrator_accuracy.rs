//! Accuracy of the opt-in exponential integrator (ETDRK4, two steps per control period)
//! against the fine RK4 (1e-4 s, five steps per period) on the closed loop.
//!
//! Reference arm, two-pair sweep grid at 5 mm (2145 layouts), controllers `smc`,
//! `composite` and `smc-pzt`, with and without the braked stop (`studies/paper.toml`,
//! `studies/paper-brake.toml`: brake + Bryson LQR preset). The reference values are
//! computed here with the RK4 path, not stored. Measured: the switching loops amplify
//! the integrators' small per-step differences; on the 50-row subset the worst relative
//! differences are 5.8 % (J_vib) and 19.9 % (J_res, `smc` without brake), far above the
//! 0.5 % a default integrator would need, which is why `etdrk4` stays opt-in. The test
//! pins that measured level (10 % and 30 %; an absolute floor of 1e-12 J s covers rows
//! whose J_res vanishes) so that a broken scheme (errors of order one) fails it.
//!
//! The normal suite runs a deterministic subset (every 43rd rank: 50 rows); the full grid
//! is `#[ignore]`d (`cargo test --release --test integrator_accuracy -- --ignored`).

use sfm_place::model::{ControllerKind, IntegratorKind, Layout, LqrPreset, Study};
use sfm_place::placement::Grid;
use sfm_place::sim::{Integration, RunSettings, Simulator, ETDRK4_STEPS_PER_PERIOD};
use sfm_place::workflow::{build_controller, evaluate, plant_model, EvalWorkspace};

const VIB_TOL: f64 = 0.10;
const RES_TOL: f64 = 0.30;
const ABS_FLOOR: f64 = 1e-12;

fn study(brake: bool, integrator: IntegratorKind) -> Study {
    let mut s = Study::default();
    // The bounds below were measured on the reference arm with the published κ and k_r.
    s.arm.actuator.kappa_model = sfm_place::model::KappaModel::Paper;
    s.control.pzt.rate_gain = sfm_place::model::PztSettings::PAPER_RATE_GAIN;
    if brake {
        s.simulation.brake = true;
        s.control.lqr.preset = LqrPreset::Bryson;
    }
    s.simulation.integrator = integrator;
    s
}

/// Worst relative J_vib / J_res differences over the ranks `ranks` of the 5 mm grid, for
/// every controller and brake setting; asserts the tolerances and the same best layout
/// (smallest J_res; it agrees on the subset despite the row differences).
fn compare(ranks: &[u64]) -> (f64, f64) {
    let base = study(false, IntegratorKind::Rk4);
    let grid = Grid::new(&base.arm, 0.005, 2, base.min_gap).unwrap();
    assert_eq!(grid.count(), 2145);
    let mut ws = EvalWorkspace::new();
    let mut idx = [0usize; 2];
    let (mut worst_vib, mut worst_res) = (0.0f64, 0.0f64);
    for brake in [false, true] {
        let fine = study(brake, IntegratorKind::Rk4);
        let fast = study(brake, IntegratorKind::Etdrk4);
        for kind in [
            ControllerKind::Smc,
            ControllerKind::Composite,
            ControllerKind::SmcPzt,
        ] {
            let (mut best_fine, mut best_fast) = ((f64::INFINITY, 0u64), (f64::INFINITY, 0u64));
            for &r in ranks {
                grid.unrank(r, &mut idx);
                let layout = Layout::new(idx.iter().map(|&i| grid.position(i)).collect());
                let a = evaluate(&fine, &layout, kind, &mut ws).unwrap();
                let b = evaluate(&fast, &layout, kind, &mut ws).unwrap();
                let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(ABS_FLOOR);
                let (dv, dr) = (rel(a.j_vib, b.j_vib), rel(a.j_res, b.j_res));
                assert!(
                    dv < VIB_TOL && dr < RES_TOL,
                    "{kind:?} brake {brake} rank {r}: J_vib {} vs {}, J_res {} vs {}",
                    a.j_vib,
                    b.j_vib,
                    a.j_res,
                    b.j_res
                );
                worst_vib = worst_vib.max(dv);
                worst_res = worst_res.max(dr);
                if a.j_res < best_fine.0 {
                    best_fine = (a.j_res, r);
                }
                if b.j_res < best_fast.0 {
                    best_fast = (b.j_res, r);
                }
            }
            assert_eq!(
                best_fine.1, best_fast.1,
                "{kind:?} brake {brake}: best layout"
            );
        }
    }
    println!("worst relative difference: J_vib {worst_vib:.3e}, J_res {worst_res:.3e}");
    (worst_vib, worst_res)
}

#[test]
fn etdrk4_matches_fine_rk4_on_sweep_subset_works() {
    let ranks: Vec<u64> = (0..50).map(|i| i * 43).collect();
    compare(&ranks);
}

#[test]
#[ignore = "full 2145-row grid, 6 configurations, both integrators (about a minute)"]
fn etdrk4_matches_fine_rk4_on_full_sweep_works() {
    let ranks: Vec<u64> = (0..2145).collect();
    compare(&ranks);
}

/// A-posteriori check by step doubling on the reference layout: the default two versus
/// four ETDRK4 steps per control period. For an order-four scheme the one-step error is about
/// `16/15 |J(h) − J(h/2)|`; it must be below 1 % relative, and the estimate must be
/// consistent with the actual difference to the fine RK4 (within a factor 3 plus the
/// RK4 reference's own error floor of 1e-5 relative).
#[test]
fn etdrk4_step_doubling_estimate_works() {
    for brake in [false, true] {
        let st = study(brake, IntegratorKind::Etdrk4);
        let mut ws = EvalWorkspace::new();
        let plant = plant_model(&st, &st.layout, &mut ws.solver).unwrap();
        for kind in [
            ControllerKind::Smc,
            ControllerKind::Composite,
            ControllerKind::SmcPzt,
        ] {
            let run = |integration: Integration| {
                let mut s = RunSettings::from_study(&st);
                s.integration = integration;
                let mut c = build_controller(kind, &st, &plant).unwrap();
                Simulator::new().run(&plant, c.as_mut(), &s, None).unwrap()
            };
            let one = run(Integration::Etdrk4 {
                per_period: ETDRK4_STEPS_PER_PERIOD,
            });
            let two = run(Integration::Etdrk4 {
                per_period: 2 * ETDRK4_STEPS_PER_PERIOD,
            });
            let fine = run(Integration::Rk4);
            for (name, j1, j2, jf) in [
                ("J_vib", one.j_vib, two.j_vib, fine.j_vib),
                ("J_res", one.j_res, two.j_res, fine.j_res),
            ] {
                let scale = jf.abs().max(ABS_FLOOR);
                let estimate = 16.0 / 15.0 * (j1 - j2).abs() / scale;
                let actual = (j1 - jf).abs() / scale;
                println!(
                    "{kind:?} brake {brake} {name}: estimate {estimate:.2e}, vs RK4 {actual:.2e}"
                );
                assert!(estimate < 1e-2, "{kind:?} {brake} {name}: {estimate:e}");
                assert!(
                    actual < 3.0 * estimate + 1e-5,
                    "{kind:?} {brake} {name}: {actual:e} vs {estimate:e}"
                );
            }
        }
    }
}

#[test]
fn integrator_key_parses_works() {
    use sfm_place::config::parse_study;
    let parse = |t: &str| parse_study(t, "t.toml").and_then(|f| f.into_study("t.toml"));
    assert_eq!(
        parse("").unwrap().simulation.integrator,
        IntegratorKind::Rk4
    );
    let s = parse("[simulation]\nintegrator = \"etdrk4\"\n").unwrap();
    assert_eq!(s.simulation.integrator, IntegratorKind::Etdrk4);
    assert_eq!(
        RunSettings::from_study(&s).integration,
        Integration::Etdrk4 {
            per_period: ETDRK4_STEPS_PER_PERIOD
        }
    );
    assert!(parse("[simulation]\nintegrator = \"euler\"\n").is_err());
}
