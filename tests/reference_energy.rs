//! Energy conservation of the nonlinear rigid–flexible model (docs/model.md, *Energy*).
//!
//! With τ = U = 0 and ζ = 0 the energy `E = ½ [θ' q']ᵀ M(q) [θ' q'] + ½ qᵀ K q` is
//! conserved. Free motion from q(0) = [0.001, 0], θ'(0) = 0.5 rad/s, RK4 at h = 1e-4 s
//! over 3 s (30 000 steps). RK4's energy error per step is O(h⁵ ω⁵ E): with ω_2 h ≈ 0.03
//! the drift is far below the 1e-6 relative tolerance checked here; a wrong Coriolis term
//! (counted twice) would change E at first order in θ' qᵀq' and fail it.

use sfm_place::dynamics::ReducedModel;
use sfm_place::sim::{PlantRhs, Rk4};

/// Integrates the free arm at the RK4 step 1e-4 s and returns (max relative energy
/// drift, final state, energy removed by the lock).
pub fn drift(model: &ReducedModel, brake_at: Option<usize>) -> (f64, Vec<f64>, f64) {
    drift_at(model, brake_at, 1e-4, 30_000)
}

/// [`drift`] at the step `h` for `steps` steps.
pub fn drift_at(
    model: &ReducedModel,
    brake_at: Option<usize>,
    h: f64,
    steps: usize,
) -> (f64, Vec<f64>, f64) {
    let n = model.modes();
    let mut x = vec![0.0; 2 * n + 2];
    x[1] = 0.001;
    x[n + 1] = 0.5;
    let u = vec![0.0; model.pairs()];
    let mut rk = Rk4::new(x.len());
    let mut e0 = model.energy(&x);
    let mut worst: f64 = 0.0;
    let mut removed = 0.0;
    let mut braked = false;
    for k in 0..steps {
        if brake_at == Some(k) {
            let before = model.energy(&x);
            // Independent value of the removed energy: ½ θ'⁻² (J_0 + qᵀq − |m_θq|²).
            let thd = x[n + 1];
            let qq: f64 = x[1..=n].iter().map(|v| v * v).sum();
            let expected = 0.5 * thd * thd * (model.j0 + qq - model.m_theta_q.norm_squared());
            removed = model.lock_hub(&mut x);
            e0 = model.energy(&x);
            // Round-off on differences of O(1e-3 J) energies.
            assert!((before - e0 - expected).abs() < 1e-12 * before);
            assert!((removed - expected).abs() < 1e-12 * before);
            braked = true;
        }
        let rhs = PlantRhs {
            model,
            tau: 0.0,
            u: &u,
            braked,
        };
        rk.step(&rhs, k as f64 * h, &mut x, h);
        worst = worst.max((model.energy(&x) - e0).abs() / e0);
    }
    (worst, x, removed)
}

#[test]
fn free_arm_conserves_energy_works() {
    let (worst, x, _) = drift(&ReducedModel::hand_made(), None);
    println!("hand-made model: max relative energy drift over 3 s = {worst:.3e}");
    assert!(worst < 1e-6, "drift {worst:e}");
    // The arm did move (the test is not vacuous): θ advanced by roughly θ'(0)·3 s·J-ratio.
    assert!(x[0].abs() > 0.1);
}

#[test]
fn braked_arm_conserves_energy_works() {
    // Lock after 1 s: the energy jump equals the removed kinetic energy; afterwards the
    // flexible energy ½ q'ᵀq' + ½ qᵀKq is constant.
    let (worst, x, removed) = drift(&ReducedModel::hand_made(), Some(10_000));
    println!("hand-made model, braked at 1 s: drift {worst:.3e}, removed {removed:.6e} J");
    assert!(worst < 1e-6, "drift {worst:e}");
    assert!(removed > 0.0 && x[3].abs() < 1e-300);
}

/// The same free motion with the default closed-loop integrator, ETDRK4 at one control
/// period (h = T_c = 5e-4 s, 6000 steps over 3 s), on the hand-made model and on the
/// reference arm, free and locked at 1 s: the linear part is exact and the error comes
/// from the small nonlinear hub coupling only (order four), so the energy holds to 1e-6
/// relative at a five times longer step than the RK4 above (measured 2.1e-9 hand-made, 2.5e-8 reference arm; a locked
/// run is linear and exact to round-off).
#[test]
fn free_arm_conserves_energy_with_etdrk4_works() {
    use sfm_place::model::Study;
    use sfm_place::sim::{plant_model, Etdrk4, EvalWorkspace, RunSettings};
    let study = Study::default();
    let settings = RunSettings::from_study(&study);
    let h = settings.max_step();
    assert!((h - 1.0 / study.simulation.control_rate).abs() < 1e-15);
    let reference = plant_model(&study, &study.layout, &mut EvalWorkspace::new().solver).unwrap();
    for (name, model) in [
        ("hand-made", ReducedModel::hand_made()),
        ("reference arm", reference),
    ] {
        let n = model.modes();
        let u = vec![0.0; model.pairs()];
        let mut etd = Etdrk4::new();
        etd.load(&model, 0);
        for brake_at in [None, Some(2000)] {
            let mut x = vec![0.0; 2 * n + 2];
            x[1] = 0.001;
            x[n + 1] = 0.5;
            let mut e0 = model.energy(&x);
            let mut worst: f64 = 0.0;
            let mut braked = false;
            for k in 0..6000 {
                if brake_at == Some(k) {
                    model.lock_hub(&mut x);
                    e0 = model.energy(&x);
                    braked = true;
                }
                let rhs = PlantRhs {
                    model: &model,
                    tau: 0.0,
                    u: &u,
                    braked,
                };
                etd.step(&rhs, k as f64 * h, &mut x, h, braked);
                worst = worst.max((model.energy(&x) - e0).abs() / e0);
            }
            println!(
                "{name}, ETDRK4 h = {h:e} s, brake {brake_at:?}: max relative energy drift = {worst:.3e}"
            );
            assert!(worst < 1e-6, "{name} {brake_at:?}: drift {worst:e}");
            assert!(x[0].abs() > 0.1);
            // The beam still vibrates (the test is not vacuous after the lock).
            assert!(x[1..=n].iter().any(|q| q.abs() > 1e-5));
        }
    }
}

/// The same free motion at one RK4 step per control period (`simulation.step = 5e-4` at
/// 2 kHz, the fast closed-loop setting; `RunSettings::rk4_substeps` refines it only beyond
/// `ω_f h = 0.5`, and both models here have ω_f T_c ≈ 0.17 … 0.24), 6000 steps over 3 s,
/// free and locked at 1 s. RK4 damps an undamped oscillator by `(ω h)⁶/144` in amplitude
/// per step, so the energy of the fastest mode decays by at most `N (ω_f h)⁶/72` relative
/// over N steps; that bound is asserted. It is far above the 1e-6 of the default 1e-4 s (the
/// drift grows as h⁵: measured 1.2e-4 on the hand-made model against 3.9e-8 at 1e-4 s),
/// which is why the default at one step per period is ETDRK4, not RK4
/// (docs/simulation.md#accuracy-of-one-step-per-period).
#[test]
fn free_arm_energy_at_one_step_per_period_works() {
    use sfm_place::model::Study;
    use sfm_place::sim::{fastest_frequency, plant_model, EvalWorkspace, RunSettings};
    let mut study = Study::default();
    let tc = 1.0 / study.simulation.control_rate;
    study.simulation.step = tc;
    study.simulation.integrator = sfm_place::model::IntegratorKind::Rk4;
    let settings = RunSettings::from_study(&study);
    let reference = plant_model(&study, &study.layout, &mut EvalWorkspace::new().solver).unwrap();
    for (name, model) in [
        ("hand-made", ReducedModel::hand_made()),
        ("reference arm", reference),
    ] {
        let sub = settings.rk4_substeps(&model).unwrap();
        let wh = fastest_frequency(&model) * tc;
        assert_eq!(sub, 1, "{name}: ω_f T_c = {wh}");
        let steps = 6000;
        let bound = steps as f64 * wh.powi(6) / 72.0;
        for brake_at in [None, Some(steps / 3)] {
            let (worst, x, _) = drift_at(&model, brake_at, tc, steps);
            println!(
                "{name}, h = {tc:e} s (ω_f h = {wh:.3}), brake {brake_at:?}: max relative energy drift {worst:.3e} (bound {bound:.1e})"
            );
            assert!(worst < bound, "{name}: drift {worst:e}");
            assert!(x[0].abs() > 0.1);
        }
    }
}
