//! Accuracy of the closed-loop integrators on the reference arm, two-pair sweep grid at
//! 5 mm (2145 layouts), controllers `smc`, `composite` and `smc-pzt`, with and without
//! the braked stop (`studies/paper.toml`, `studies/paper-brake.toml`: brake + Bryson LQR
//! preset). Every reference value is computed here, none is stored.
//!
//! **One step per 2 kHz control period**: the default ETDRK4 (`simulation.integrator =
//! "etdrk4"`, [`ETDRK4_STEPS_PER_PERIOD`] = 1) and, as a cross-check, RK4 at
//! `simulation.step = 5e-4`. The metrics of the default slow law are ill-conditioned: its
//! fuzzy gain reads the backward difference `s' = (s_k − s_{k−1})/T_c` (`smc.k2 = 0.025`),
//! and on many layouts the sampled loop chatters chaotically in the boundary layer, so a
//! perturbation of 1e-9 rad/s in θ'(0) changes J_res by up to 19 % and RK4 at 1e-4 s and
//! at 5e-5 s differ by as much (docs/simulation.md#accuracy-of-one-step-per-period). No
//! integrator can be within 0.5 % of one particular discretisation there. The 0.5 % bound
//! is therefore verified on the two parts that are well posed:
//!
//! 1. the integrator along the default law's own trajectory: the inputs applied in the
//!    one-step run are recorded and replayed open-loop with RK4 at T_c/10; J_vib and
//!    J_res agree within 0.5 % (measured on the subset: ETDRK4 1.9e-5 J_vib, 1.6e-4
//!    J_res; RK4 9.8e-5, 8.3e-4; the largest on chattering rows, whose input jumps every
//!    sample);
//! 2. the closed loop with a contracting slow law (`smc.k2 = 0`, the same law without the
//!    s' input): one step per period against RK4 at T_c/10 (converged: the step-halving
//!    differences fall by 16 per halving), within 0.5 % and the same best layout
//!    (measured: ETDRK4 8.6e-8 J_vib, 5.8e-7 J_res; RK4 5.6e-6, 1.2e-5).
//!
//! The ill-conditioning itself is pinned by [`default_law_is_ill_conditioned_works`].
//!
//! The normal suite runs a deterministic subset (every 43rd rank: 50 rows); the full grid
//! is `#[ignore]`d (`cargo test --release --test integrator_accuracy -- --ignored`;
//! measured for ETDRK4: 2.5e-5 J_vib, 2.0e-4 J_res replayed, 8.9e-8, 5.8e-7 contracting,
//! the same best layout everywhere).
//!
//! On the default law directly, ETDRK4 is also compared with the fine RK4 (1e-4 s); its
//! differences there are the ill-conditioning; the test pins that level (10 % and 30 %;
//! an absolute floor of 1e-12 J s covers rows whose J_res vanishes) so that a broken
//! scheme (errors of order one) fails it.

use sfm_place::control::Command;
use sfm_place::model::{
    ControllerKind, IntegratorKind, KappaModel, Layout, LqrPreset, SimulationSettings, Study,
};
use sfm_place::placement::Grid;
use sfm_place::sim::{
    Actuator, Applied, Integration, RunSettings, Saturation, Simulator, ETDRK4_STEPS_PER_PERIOD,
};
use sfm_place::workflow::{build_controller, evaluate, plant_model, EvalWorkspace};

/// The accuracy bound of one step per period on J_vib and J_res (relative).
const BOUND: f64 = 5e-3;

const KINDS: [ControllerKind; 3] = [
    ControllerKind::Smc,
    ControllerKind::Composite,
    ControllerKind::SmcPzt,
];

/// The one-step-per-period schemes checked: the default ETDRK4 and RK4 at `T_c`.
const ETD_ONE: Integration = Integration::Etdrk4 { per_period: 1 };
const RK4_ONE: Integration = Integration::Rk4;

/// The study of a configuration, with the default slow law or the contracting one
/// (`k2 = 0`); the RK4 step is one control period (used by [`RK4_ONE`] only).
fn period_step_study(brake: bool, contracting: bool) -> Study {
    let mut s = Study::default();
    s.arm.actuator.kappa_model = KappaModel::Paper;
    if brake {
        s.simulation.brake = true;
        s.control.lqr.preset = LqrPreset::Bryson;
    }
    if contracting {
        s.control.smc.k2 = 0.0;
    }
    s.simulation.step = 1.0 / s.simulation.control_rate;
    s
}

/// The run settings of `st` with the integrator `fast`.
fn with_scheme(st: &Study, fast: Integration) -> RunSettings {
    let mut s = RunSettings::from_study(st);
    s.integration = fast;
    s
}

/// The converged reference: RK4 at T_c/10.
fn converged(st: &Study) -> RunSettings {
    let mut s = RunSettings::from_study(st);
    s.integration = Integration::Rk4;
    s.step = 0.1 / s.control_rate;
    assert_eq!(s.substeps().unwrap(), 10);
    s
}

fn layouts(ranks: &[u64]) -> Vec<(u64, Layout)> {
    let base = Study::default();
    let grid = Grid::new(&base.arm, 0.005, 2, base.min_gap).unwrap();
    assert_eq!(grid.count(), 2145);
    let mut idx = [0usize; 2];
    ranks
        .iter()
        .map(|&r| {
            grid.unrank(r, &mut idx);
            (
                r,
                Layout::new(idx.iter().map(|&i| grid.position(i)).collect()),
            )
        })
        .collect()
}

fn rel(reference: f64, value: f64) -> f64 {
    (value - reference).abs() / reference.abs().max(1e-12)
}

/// Part 2: the contracting law, `fast` against converged RK4, every controller and brake
/// setting; asserts `bound` and the same best (smallest J_res) layout. Returns the worst
/// relative J_vib, J_res differences.
fn contracting_loop(ranks: &[u64], fast: Integration, bound: f64) -> (f64, f64) {
    let mut ws = EvalWorkspace::new();
    let mut sim = Simulator::new();
    let rows = layouts(ranks);
    let (mut wv, mut wr) = (0.0f64, 0.0f64);
    for brake in [false, true] {
        let st = period_step_study(brake, true);
        let (quick, fine) = (with_scheme(&st, fast), converged(&st));
        for kind in KINDS {
            let (mut best_fine, mut best_fast) = ((f64::INFINITY, 0), (f64::INFINITY, 0));
            for (r, layout) in &rows {
                let plant = plant_model(&st, layout, &mut ws.solver).unwrap();
                let mut c = build_controller(kind, &st, &plant).unwrap();
                let a = sim.run(&plant, c.as_mut(), &fine, None).unwrap();
                let b = sim.run(&plant, c.as_mut(), &quick, None).unwrap();
                let (dv, dr) = (rel(a.j_vib, b.j_vib), rel(a.j_res, b.j_res));
                assert!(
                    dv < bound && dr < bound,
                    "{fast:?} {kind:?} brake {brake} rank {r}: J_vib {} vs {}, J_res {} vs {}",
                    a.j_vib,
                    b.j_vib,
                    a.j_res,
                    b.j_res
                );
                (wv, wr) = (wv.max(dv), wr.max(dr));
                if a.j_res < best_fine.0 {
                    best_fine = (a.j_res, *r);
                }
                if b.j_res < best_fast.0 {
                    best_fast = (b.j_res, *r);
                }
            }
            assert_eq!(
                best_fine.1, best_fast.1,
                "{fast:?} {kind:?} brake {brake}: best layout"
            );
        }
    }
    println!(
        "contracting law, {fast:?} vs RK4 at T_c/10 ({} rows): worst J_vib {wv:.2e}, J_res {wr:.2e}",
        ranks.len()
    );
    (wv, wr)
}

/// Saturation that records the applied input of every sample (`[τ, U…]` rows).
struct Recording {
    inner: Saturation,
    log: Vec<f64>,
}

impl Actuator for Recording {
    fn sample(&mut self, cmd: &Command, braked: bool, out: &mut Applied) -> bool {
        let sat = self.inner.sample(cmd, braked, out);
        self.log.push(out.tau);
        self.log.extend_from_slice(&out.u);
        sat
    }
}

/// Applies the recorded inputs in order, whatever the controller commands.
struct Replay<'a> {
    log: &'a [f64],
    k: usize,
}

impl Actuator for Replay<'_> {
    fn sample(&mut self, _cmd: &Command, _braked: bool, out: &mut Applied) -> bool {
        let w = 1 + out.u.len();
        let row = &self.log[self.k * w..(self.k + 1) * w];
        out.tau = row[0];
        out.u.copy_from_slice(&row[1..]);
        self.k += 1;
        false
    }
}

/// Part 1: the default law under `fast`, its inputs replayed with RK4 at T_c/10; asserts
/// `bound`. Returns the worst relative J_vib, J_res differences.
fn replayed_default_law(ranks: &[u64], fast: Integration, bound: f64) -> (f64, f64) {
    let mut ws = EvalWorkspace::new();
    let mut sim = Simulator::new();
    let rows = layouts(ranks);
    let (mut wv, mut wr) = (0.0f64, 0.0f64);
    for brake in [false, true] {
        let st = period_step_study(brake, false);
        let (quick, fine) = (with_scheme(&st, fast), converged(&st));
        assert_eq!(quick.substeps().unwrap(), 1);
        let limits = Saturation {
            max_torque: quick.max_torque,
            max_voltage: quick.max_voltage,
        };
        for kind in KINDS {
            for (r, layout) in &rows {
                let plant = plant_model(&st, layout, &mut ws.solver).unwrap();
                let mut c = build_controller(kind, &st, &plant).unwrap();
                let mut rec = Recording {
                    inner: limits,
                    log: Vec::new(),
                };
                let a = sim
                    .run_with(&plant, c.as_mut(), &mut rec, &quick, None)
                    .unwrap();
                assert_eq!(rec.log.len(), quick.samples() * (1 + plant.pairs()));
                let mut replay = Replay {
                    log: &rec.log,
                    k: 0,
                };
                let b = sim
                    .run_with(&plant, c.as_mut(), &mut replay, &fine, None)
                    .unwrap();
                let (dv, dr) = (rel(b.j_vib, a.j_vib), rel(b.j_res, a.j_res));
                assert!(
                    dv < bound && dr < bound,
                    "{fast:?} {kind:?} brake {brake} rank {r}: J_vib {} vs {}, J_res {} vs {}",
                    b.j_vib,
                    a.j_vib,
                    b.j_res,
                    a.j_res
                );
                (wv, wr) = (wv.max(dv), wr.max(dr));
            }
        }
    }
    println!(
        "default law replayed, {fast:?} vs RK4 at T_c/10 ({} rows): worst J_vib {wv:.2e}, J_res {wr:.2e}",
        ranks.len()
    );
    (wv, wr)
}

fn subset() -> Vec<u64> {
    (0..50).map(|i| i * 43).collect()
}

#[test]
fn one_step_per_period_contracting_loop_subset_works() {
    // Measured: ETDRK4 8.6e-8 J_vib, 5.8e-7 J_res; RK4 at T_c 5.6e-6, 1.2e-5. A scheme
    // that lost an order (or the exact linear part) would be far above these limits.
    for (fast, limit) in [(ETD_ONE, 1e-5), (RK4_ONE, 1e-4)] {
        let (v, r) = contracting_loop(&subset(), fast, BOUND);
        assert!(v < limit && r < limit, "{fast:?}: {v:e} {r:e}");
    }
}

#[test]
fn one_step_per_period_replayed_inputs_subset_works() {
    // Measured: ETDRK4 1.9e-5 J_vib, 1.6e-4 J_res; RK4 at T_c 9.8e-5, 8.3e-4. (The
    // default law's trajectory is chaotic, so another summation order moves these by
    // 10–20 %: an earlier ETDRK4 step gave 1.7e-5, 1.5e-4.)
    for fast in [ETD_ONE, RK4_ONE] {
        replayed_default_law(&subset(), fast, BOUND);
    }
}

#[test]
fn default_is_etdrk4_one_step_per_period_works() {
    // The checks above are of the default study integrator.
    let s = RunSettings::from_study(&Study::default());
    assert_eq!(s.integration, ETD_ONE);
    assert_eq!(ETDRK4_STEPS_PER_PERIOD, 1);
}

#[test]
#[ignore = "full 2145-row grid, 6 configurations (15 minutes on the loaded 2-core machine)"]
fn one_step_per_period_full_sweep_works() {
    let ranks: Vec<u64> = (0..2145).collect();
    contracting_loop(&ranks, ETD_ONE, BOUND);
    replayed_default_law(&ranks, ETD_ONE, BOUND);
}

/// The ill-conditioning of the default law that the two checks above step around: with
/// `smc.k2 = 0.025` the fine RK4 steps 1e-4 s and 5e-5 s disagree on J_res by more than
/// 1 % on some subset row (`smc`, no brake; measured 20 %), with `k2 = 0` by less than
/// 1e-6 (measured 1.8e-8). If the first fails the law has become well posed and the 0.5 %
/// bound can be asserted on the closed loop directly.
#[test]
fn default_law_is_ill_conditioned_works() {
    let mut ws = EvalWorkspace::new();
    for (contracting, low, high) in [(false, 1e-2, f64::INFINITY), (true, 0.0, 1e-6)] {
        let mut a = period_step_study(false, contracting);
        assert!((Study::default().simulation.step - 1e-4).abs() < 1e-20);
        a.simulation.integrator = IntegratorKind::Rk4;
        a.simulation.step = 1e-4;
        let mut b = a.clone();
        b.simulation.step = 5e-5;
        let worst = layouts(&subset())
            .iter()
            .map(|(_, l)| {
                let x = evaluate(&a, l, ControllerKind::Smc, &mut ws).unwrap();
                let y = evaluate(&b, l, ControllerKind::Smc, &mut ws).unwrap();
                rel(y.j_res, x.j_res)
            })
            .fold(0.0, f64::max);
        println!("k2 = 0: {contracting}; J_res 1e-4 s vs 5e-5 s: worst {worst:.2e}");
        assert!(worst > low && worst < high, "{contracting}: {worst:e}");
    }
}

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
    // The fine reference step (the default is one step per period).
    s.simulation.step = SimulationSettings::REFERENCE_STEP;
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

/// A-posteriori check by step doubling on the reference layout, with the contracting
/// slow law (`smc.k2 = 0`: with the default law the reference layout's J_res is itself
/// ill-conditioned, see above): the default two versus
/// four ETDRK4 steps per control period. For an order-four scheme the one-step error is about
/// `16/15 |J(h) − J(h/2)|`; it must be below 1 % relative, and the estimate must be
/// consistent with the actual difference to the fine RK4 (within a factor 3 plus the
/// RK4 reference's own error floor of 1e-5 relative).
#[test]
fn etdrk4_step_doubling_estimate_works() {
    for brake in [false, true] {
        let mut st = study(brake, IntegratorKind::Etdrk4);
        st.control.smc.k2 = 0.0;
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
        IntegratorKind::Etdrk4
    );
    let r = parse("[simulation]\nintegrator = \"rk4\"\n").unwrap();
    assert_eq!(r.simulation.integrator, IntegratorKind::Rk4);
    assert_eq!(RunSettings::from_study(&r).integration, Integration::Rk4);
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
