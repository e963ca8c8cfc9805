//! The rig's physics: actuation constant with the end-loss correction, sensors, the
//! steady-state Kalman estimator, drive lags and the sampled-loop spectral radius with
//! the estimator (spillover).
//!
//! Reference arm: beam 400 × 35 × 2.7 mm (E = 25.24 GPa), PZT patches 40 × 10 × 0.8 mm
//! (E = 57.3 GPa, d31 = −2.74e-10 m/V), pairs at a = 0 and 0.255 m. 3-D solid-model figures
//! of the tip deflection per volt of one pair (free strain applied by thermal analogy,
//! perfect bond): 1.79e-6, 1.21e-6, 0.54e-6 m/V for a pair at 0, 0.1, 0.255 m.

use nalgebra::{DMatrix, DVector};
use sfm_place::config::{parse_study, study_to_toml};
use sfm_place::control::{
    dare_residual, sampled_loop, sampled_loop_after_stop, spectral_radius, ActuatorBank,
    AfterStopFilter, Controller, Estimator, EstimatorForm, Feedback, Lag, OutputModel,
};
use sfm_place::dynamics::ReducedModel;
use sfm_place::fe::{ModalSolver, Modes};
use sfm_place::model::{
    ActuatorDynamics, Arm, ControllerKind, KappaModel, Layout, PztSettings, SensorSettings, Study,
};
use sfm_place::sim::{NoiseSource, OutputFeedback, RunSettings, SensorBank, Simulator};
use sfm_place::workflow::{build_controller, closed_loop, plant_and_modes};

fn study_with(kappa: KappaModel, plant_modes: usize) -> Study {
    let mut s = Study::default();
    s.arm.actuator.kappa_model = kappa;
    s.modes.plant = plant_modes;
    s
}

fn plant(study: &Study, layout: &Layout) -> (ReducedModel, Modes) {
    plant_and_modes(study, layout, &mut ModalSolver::new()).unwrap()
}

/// The model of `study` on `layout` with the pair moments on the active spans (δ).
fn plant_with_end_loss(study: &Study, layout: &Layout, delta: f64) -> ReducedModel {
    let modes = ModalSolver::new()
        .solve(
            &study.arm,
            layout,
            sfm_place::model::Boundary::Clamped,
            study.mesh.elements,
            study.modes.plant,
        )
        .unwrap();
    ReducedModel::from_fe_with_end_loss(
        &study.arm,
        layout,
        &modes,
        study.control.piezo_hub_coupling,
        study.damping_ratio,
        delta,
    )
    .unwrap()
}

/// Static tip deflection per volt of pair 0 of the model: `Σ_k φ_k(L) g_q[k,0] / ω_k²`.
fn static_tip_per_volt(m: &ReducedModel) -> f64 {
    (0..m.modes())
        .map(|k| m.phi_tip[k] * m.g_q[(k, 0)] / (m.omega[k] * m.omega[k]))
        .sum()
}

#[test]
fn kappa_values_of_the_reference_arm_work() {
    let mut arm = Arm::reference();
    assert_eq!(arm.actuator.kappa_model, KappaModel::BlockForce);
    let block = arm.kappa();
    // E_p b_p |d31| (h_b + h_p) = 57.3e9 · 0.01 · 2.74e-10 · 0.0035.
    assert!((block - 5.49507e-4).abs() < 1e-9, "{block}");
    arm.actuator.kappa_model = KappaModel::Paper;
    let paper = arm.kappa();
    assert!((paper - 2.5167e-4).abs() < 1e-8, "{paper}");
    // The 3-D curvature 1.278e-4 1/(m V) is 1.001 κ_block / EI_c.
    let ei_c = Arm::reference().patched_section().ei;
    assert!((1.278e-4 / (block / ei_c) - 1.001).abs() < 1e-3);
    println!("kappa: paper {paper:.5e} N m/V, block-force {block:.5e} N m/V, EI_c {ei_c:.5} N m^2");
}

#[test]
fn static_tip_deflection_per_volt_matches_beam_theory_and_3d_works() {
    // 30 clamped modes of a 100-element FE model: the modal sum of the static tip
    // deflection (terms ∝ k⁻³) is converged to < 0.1 % (checked against 20 modes below).
    for (a, three_d) in [(0.0, 1.79e-6), (0.1, 1.21e-6), (0.255, 0.54e-6)] {
        let layout = Layout::new(vec![a]);
        for kappa in [KappaModel::BlockForce, KappaModel::Paper] {
            let study = study_with(kappa, 30);
            let arm = &study.arm;
            let delta = arm.actuator.reference_end_loss();
            let m = plant_with_end_loss(&study, &layout, delta);
            // Without the correction the default model acts on the geometric span.
            let (m0, _) = plant(&study, &layout);
            let ei_c = arm.patched_section().ei;
            let (x0, x1) = arm.active_span(a, delta);
            let (l, lp) = (arm.beam.length, arm.actuator.length);
            let beam = arm.kappa() / ei_c * (x1 - x0) * (l - 0.5 * (x0 + x1));
            let modal = static_tip_per_volt(&m);
            let modal20 = static_tip_per_volt(&m.truncated(20));
            assert!(
                ((modal - modal20) / modal).abs() < 1e-3,
                "truncation a = {a}"
            );
            // Model against the beam formula (with L_eff for block-force): 0.2 %.
            assert!(
                ((modal - beam) / beam).abs() < 2e-3,
                "a = {a}: {modal} vs {beam}"
            );
            let block_geom = arm.kappa() / ei_c * lp * (l - a - 0.5 * lp);
            let geom = static_tip_per_volt(&m0);
            assert!(((geom - block_geom) / block_geom).abs() < 2e-3, "a = {a}");
            if kappa == KappaModel::BlockForce {
                // The end-loss correction against the 3-D figures: 0.92× (root) and 0.85×
                // (elsewhere) the uncorrected block-force value; δ = 3 mm gives 0.929 and
                // 0.850. Tolerance 1.5 % (the 3-D figures have 2–3 digits).
                let factor = if a == 0.0 { 0.92 } else { 0.85 };
                assert!(((modal / block_geom) - factor).abs() < 0.012, "a = {a}");
                assert!(
                    ((modal - three_d) / three_d).abs() < 0.015,
                    "a = {a}: {modal}"
                );
            } else {
                // The paper κ acts on the geometric span; 3-D/paper = 1.85 … 2.02.
                assert!(((modal - block_geom) / block_geom).abs() < 2e-3);
                let r = three_d / modal;
                assert!((1.83..2.03).contains(&r), "a = {a}: 3-D/paper = {r}");
            }
            println!(
                "a = {a}: {kappa:?} model {modal:.4e} m/V (beam formula {beam:.4e}, 3-D {three_d:.2e}, ratio {:.3})",
                three_d / modal
            );
        }
    }
}

#[test]
fn noise_source_is_reproducible_works() {
    let draw = |seed, idx| {
        let mut g = NoiseSource::new(seed, idx);
        (0..1000).map(|_| g.standard_normal()).collect::<Vec<f64>>()
    };
    let a = draw(42, 7);
    let b = draw(42, 7);
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    let c = draw(42, 8);
    let d = draw(43, 7);
    assert!(
        a.iter()
            .zip(&c)
            .filter(|(x, y)| x.to_bits() == y.to_bits())
            .count()
            == 0
    );
    assert!(
        a.iter()
            .zip(&d)
            .filter(|(x, y)| x.to_bits() == y.to_bits())
            .count()
            == 0
    );
    // Standard normal: mean and variance over 2e5 samples within 4 standard errors.
    let mut g = NoiseSource::new(1, 0);
    let n = 200_000;
    let s: Vec<f64> = (0..n).map(|_| g.standard_normal()).collect();
    let mean = s.iter().sum::<f64>() / n as f64;
    let var = s.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
    assert!(mean.abs() < 4.0 / (n as f64).sqrt(), "{mean}");
    assert!((var - 1.0).abs() < 4.0 * (2.0 / n as f64).sqrt(), "{var}");
}

#[test]
fn scalar_kalman_gain_closed_form_works() {
    // x⁺ = a x + w, y = x + v, W = w, V = v: P² − (a²−1) v P − ... closed form
    // P = [ (w + (a²−1) v) + √((w + (a²−1) v)² + 4 w v) ] / 2, L = P/(P + v).
    let (a, w, v) = (0.9_f64, 0.3_f64, 0.5_f64);
    let m = |x: f64| DMatrix::from_element(1, 1, x);
    let est = Estimator::from_matrices(m(a), m(1.0), m(1.0), m(0.0), m(w), m(v)).unwrap();
    let bq = w + (a * a - 1.0) * v;
    let p = 0.5 * (bq + (bq * bq + 4.0 * w * v).sqrt());
    assert!((est.covariance()[(0, 0)] - p).abs() < 1e-12 * p);
    assert!((est.l()[(0, 0)] - p / (p + v)).abs() < 1e-12);
    assert_eq!(est.form(), EstimatorForm::Current);
    // Error pole a (1 − L).
    let pole = est.error_transition()[(0, 0)];
    assert!((pole - a * (1.0 - p / (p + v))).abs() < 1e-12);
}

/// The reference arm's composite controller model (2 modes) with encoder + gauges.
fn reference_estimator(plant_modes: usize) -> (Study, ReducedModel, Modes, OutputModel, Estimator) {
    let study = study_with(KappaModel::Paper, plant_modes);
    let layout = study.layout.clone();
    let (plant, modes) = plant(&study, &layout);
    let model = plant.truncated(study.modes.count);
    let sensors = SensorSettings::default();
    let out = OutputModel::new(&sensors, &study.arm, &layout, &model, &modes).unwrap();
    let period = 1.0 / study.simulation.control_rate;
    let est = Estimator::new(&model, &out, &sensors, period).unwrap();
    (study, plant, modes, out, est)
}

#[test]
fn kalman_gain_on_the_reference_arm_works() {
    let (_, _, _, out, est) = reference_estimator(2);
    assert_eq!(out.outputs(), 3); // encoder + 2 gauges
                                  // Filter DARE residual of the dual problem (Aᵀ, Cᵀ, W, V).
    let res = dare_residual(
        &est.a_d().transpose(),
        &est.c_d().transpose(),
        est.w(),
        est.v(),
        est.covariance(),
    );
    assert!(res < 1e-9, "residual {res:e}");
    let rho = spectral_radius(&est.error_transition());
    assert!(rho < 1.0, "observer radius {rho}");
    // V holds the encoder's q²/12: q = 2π/8192.
    let q = std::f64::consts::TAU / 8192.0;
    assert!((est.v()[(0, 0)] - q * q / 12.0).abs() < 1e-12 * q * q);
    println!("reference estimator: DARE residual {res:.2e}, observer radius {rho:.6}");
}

#[test]
fn estimation_error_decays_at_the_observer_rate_works() {
    // Linear sampled model, no noise, wrong initial estimate: e_k = (A − LCA)^k e_0, so
    // ‖e_k‖^(1/k) → ρ(A − LCA). Over k = 400 the ratio of the k-th roots over two windows
    // approaches ρ within 2 % (transient constants).
    let (_, _, _, _, mut est) = reference_estimator(2);
    let a = est.a_d().clone();
    let b = est.b_d().clone();
    let c = est.c_d().clone();
    let nx = a.nrows();
    let nu = b.ncols();
    let rho = spectral_radius(&est.error_transition());
    let mut x = DVector::from_fn(nx, |i, _| 1e-3 * (1.0 + i as f64).sin());
    est.reset(&vec![0.0; nx]);
    let u = DVector::from_fn(nu, |i, _| 0.01 * (i as f64 + 1.0));
    let mut errs = Vec::new();
    let mut u_prev = DVector::zeros(nu);
    for _ in 0..600 {
        let y = &c * &x;
        let xh = est.update(y.as_slice(), u_prev.as_slice()).clone();
        errs.push((&x - xh).norm());
        x = &a * &x + &b * &u;
        u_prev.copy_from(&u);
    }
    let (k1, k2) = (200, 600);
    let rate = (errs[k2 - 1] / errs[k1 - 1]).powf(1.0 / (k2 - k1) as f64);
    assert!((rate - rho).abs() < 0.02 * rho, "rate {rate} vs ρ {rho}");
    println!("observer: measured error rate {rate:.6}, ρ(A − LCA) = {rho:.6}");
}

#[test]
fn perfect_sensors_track_exactly_works() {
    // Started at the true state with noise-free measurements y = C x + D u⁻, the
    // innovation is zero at every sample: x̂ = x to round-off (1e-12 relative over 500
    // samples, growth of round-off bounded by the stable error dynamics).
    let (_, _, _, _, mut est) = reference_estimator(2);
    let (a, b, c, d) = (
        est.a_d().clone(),
        est.b_d().clone(),
        est.c_d().clone(),
        est.d_d().clone(),
    );
    let nx = a.nrows();
    let nu = b.ncols();
    let mut x = DVector::from_fn(nx, |i, _| 1e-3 * (0.3 + i as f64).cos());
    est.reset(x.as_slice());
    let mut u_prev = DVector::zeros(nu);
    let mut worst: f64 = 0.0;
    for k in 0..500 {
        let y = &c * &x + &d * &u_prev;
        let xh = est.update(y.as_slice(), u_prev.as_slice()).clone();
        worst = worst.max((&x - xh).norm() / x.norm());
        let u = DVector::from_fn(nu, |i, _| 0.05 * ((k + i) as f64 * 0.1).sin());
        x = &a * &x + &b * &u;
        u_prev = u;
    }
    assert!(worst < 1e-12, "{worst:e}");
}

#[test]
fn lag_advance_is_exact_works() {
    // Linear lag: over substeps the end value is c + (y0 − c) e^{−ω t} and the mean over
    // [0, h] is c + (y0 − c)(1 − e^{−ωh})/(ωh). Tolerance 1e-13 (a few ulps).
    let mut lag = Lag::new(100.0, 0.0);
    lag.set_command(2.0);
    let w = std::f64::consts::TAU * 100.0;
    let h = 1e-4;
    let mean = lag.advance(h);
    let e = (-w * h).exp();
    assert!((mean - (2.0 - 2.0 * (1.0 - e) / (w * h))).abs() < 1e-13);
    for _ in 1..10 {
        lag.advance(h);
    }
    assert!((lag.value() - 2.0 * (1.0 - (-w * 10.0 * h).exp())).abs() < 1e-13);
    // Slew-limited: S = 1e3/s, ω = 2π·1000; a step of 10 ramps for (10 − S/ω)/S.
    let mut lag = Lag::new(1000.0, 1e3);
    lag.set_command(10.0);
    let m = lag.advance(1e-3);
    assert!((lag.value() - 1.0).abs() < 1e-12 && (m - 0.5).abs() < 1e-12);
    // Rate limiter without lag reaches the command and stays.
    let mut lim = Lag::new(0.0, 100.0);
    lim.set_command(0.5);
    let m = lim.advance(0.01);
    // Ramp 0 → 0.5 in 5 ms, then flat: mean = (0.5·0.005/2 + 0.5·0.005)/0.01 = 0.375.
    assert!((lim.value() - 0.5).abs() < 1e-15 && (m - 0.375).abs() < 1e-12);
    // Ideal channel.
    let mut ideal = Lag::new(0.0, 0.0);
    ideal.set_command(3.0);
    assert!((ideal.advance(1e-3) - 3.0).abs() < 1e-15);
    // State space: one state per lagged channel, A = −ω.
    let bank = ActuatorBank::new(&ActuatorDynamics::bench(), 2);
    let (aa, ba, ca, da) = bank.state_space();
    assert_eq!(
        (aa.nrows(), ba.ncols(), ca.nrows(), da.nrows()),
        (3, 3, 3, 3)
    );
    assert!((aa[(0, 0)] + std::f64::consts::TAU * 1000.0).abs() < 1e-9);
    assert!(da.iter().all(|v| v.abs() < 1e-15));
    let ideal = ActuatorBank::new(&ActuatorDynamics::default(), 2);
    let (aa, _, _, da) = ideal.state_space();
    assert_eq!(aa.nrows(), 0);
    assert!((da - DMatrix::identity(3, 3)).norm() < 1e-15);
}

fn composite(study: &Study, plant: &ReducedModel) -> Box<dyn Controller> {
    build_controller(ControllerKind::Composite, study, plant).unwrap()
}

#[test]
fn full_state_loop_reduces_to_the_simulation_radius_works() {
    // Full state, ideal drives: the analytic loop [[Φ + ΓF_x, ΓF_m], [G_x, G_m]] against
    // the driver's finite-difference period map (RK4 at the study step). Both linearise the
    // controller by central differences; the plant map differs by the RK4 truncation
    // error of the driver ((ωh)⁵/120 per RK4 step for the highest mode, amplified by the
    // eigenvector conditioning of the loop) and its difference error (1e-7 step):
    // tolerance 1e-5 relative on the radius (observed: 1e-9 for the composite loop, 1.5e-6
    // for the unstable smc-pzt loop with the block-force κ).
    for (kind, kappa) in [
        (ControllerKind::Composite, KappaModel::Paper),
        (ControllerKind::SmcPzt, KappaModel::BlockForce),
        (ControllerKind::Smc, KappaModel::Paper),
    ] {
        let study = study_with(kappa, 3);
        let (plant, _) = plant(&study, &study.layout);
        let s = RunSettings::from_study(&study);
        let mut ctl = build_controller(kind, &study, &plant).unwrap();
        let today = Simulator::new()
            .loop_spectral_radius(&plant, ctl.as_mut(), &s, false)
            .unwrap();
        let t0 = s.trajectory.t_end + s.period();
        let ours = sampled_loop(
            &plant,
            ctl.as_mut(),
            s.trajectory.at(t0),
            t0,
            s.period(),
            &ActuatorDynamics::default(),
            Feedback::State,
        )
        .unwrap();
        println!(
            "{kind:?}: radius analytic {:.9}, driver {today:.9}",
            ours.radius
        );
        assert!(
            (ours.radius - today).abs() < 1e-5 * today,
            "{kind:?}: {} vs {today}",
            ours.radius
        );
    }
}

#[test]
fn spillover_loop_radius_works() {
    // Observer on the controller's 2 modes; plant on 2, 3 and 4 modes; reference layout
    // (0, 0.255), composite design, paper κ; encoder + one gauge under each pair.
    let mut radii = Vec::new();
    for n_plant in [2, 3, 4] {
        let (study, plant, modes, _, est) = reference_estimator(4);
        let plant = plant.truncated(n_plant);
        let sensors = SensorSettings::default();
        let on_plant =
            OutputModel::new(&sensors, &study.arm, &study.layout, &plant, &modes).unwrap();
        let s = RunSettings::from_study(&study);
        let t0 = s.trajectory.t_end + s.period();
        let mut ctl = composite(&study, &plant);
        let full = sampled_loop(
            &plant,
            ctl.as_mut(),
            s.trajectory.at(t0),
            t0,
            s.period(),
            &ActuatorDynamics::default(),
            Feedback::State,
        )
        .unwrap();
        let with_est = sampled_loop(
            &plant,
            ctl.as_mut(),
            s.trajectory.at(t0),
            t0,
            s.period(),
            &ActuatorDynamics::default(),
            Feedback::Estimated {
                sensors: &on_plant,
                estimator: &est,
            },
        )
        .unwrap();
        let lagged = sampled_loop(
            &plant,
            ctl.as_mut(),
            s.trajectory.at(t0),
            t0,
            s.period(),
            &ActuatorDynamics::bench(),
            Feedback::Estimated {
                sensors: &on_plant,
                estimator: &est,
            },
        )
        .unwrap();
        println!(
            "plant {n_plant} modes, observer 2: radius full state {:.6}, estimated {:.6}, estimated + bench lags {:.6}",
            full.radius, with_est.radius, lagged.radius
        );
        assert!(with_est.radius.is_finite() && lagged.radius.is_finite());
        if n_plant == 2 {
            // Separation principle: with no spillover the loop's eigenvalues are those of
            // the full-state loop and of the observer (A − LCA) plus zeros of the delayed
            // input copy: the radius is the larger of the two (1e-6: the controller's
            // finite-difference linearisation).
            let obs = spectral_radius(&est.error_transition());
            assert!(
                (with_est.radius - full.radius.max(obs)).abs() < 1e-6,
                "{} vs max({}, {obs})",
                with_est.radius,
                full.radius
            );
        }
        radii.push(with_est.radius);
    }
}

/// The rate gain of the PZT rate feedback the study picks when `control.pzt.rate_gain` is
/// not set: the published 3000 V s/rad with the paper κ, the same loop gain `κ k_r` with
/// any other κ. With the block-force κ the published gain destabilises the smc-pzt loop
/// (radius 2.18); the derived gain keeps it stable.
#[test]
fn default_rate_gain_follows_kappa_works() {
    let mut arm = Arm::reference();
    let block = PztSettings::for_arm(&arm).rate_gain;
    let kappa_block = arm.kappa();
    arm.actuator.kappa_model = KappaModel::Paper;
    let paper = PztSettings::for_arm(&arm).rate_gain;
    assert!(
        (paper - PztSettings::PAPER_RATE_GAIN).abs() < 1e-9,
        "{paper}"
    );
    // Same loop gain: κ_block k_block = κ_paper · 3000 (round-off only).
    assert!((kappa_block * block - arm.kappa() * paper).abs() < 1e-12 * paper);
    // 3000 · 2.5167e-4 / 5.49507e-4 = 1374.0.
    assert!((block - 1374.0).abs() < 0.5, "{block}");
    arm.actuator.kappa_model = KappaModel::Value(2.0 * arm.kappa());
    assert!((PztSettings::for_arm(&arm).rate_gain - 1500.0).abs() < 1e-9);

    // A study file without the key gets the derived gain, written into the resolved
    // study (reloading it is the same run); the key pins it.
    let text = "name = \"k\"\n[actuator]\nkappa_model = \"block-force\"\n";
    let study = parse_study(text, "k.toml")
        .unwrap()
        .into_study("k.toml")
        .unwrap();
    assert!((study.control.pzt.rate_gain - block).abs() < 1e-9);
    let resolved = study_to_toml(&study);
    assert!(resolved.contains("rate_gain"), "{resolved}");
    let again = parse_study(&resolved, "r.toml")
        .unwrap()
        .into_study("r.toml")
        .unwrap();
    assert_eq!(again, study);
    let pinned = parse_study(
        "name = \"k\"\n[control.pzt]\nrate_gain = 3000.0\n",
        "k.toml",
    )
    .unwrap()
    .into_study("k.toml")
    .unwrap();
    assert!((pinned.control.pzt.rate_gain - 3000.0).abs() < 1e-12);

    // Closed loop (smc-pzt, block-force κ, reference layout, full state, plant on 3 modes):
    // the published gain is unstable, the derived one stable.
    for (gain, stable) in [(3000.0, false), (block, true)] {
        let mut s = study_with(KappaModel::BlockForce, 3);
        s.control.pzt.rate_gain = gain;
        let (plant, _) = plant(&s, &s.layout);
        let rs = RunSettings::from_study(&s);
        let mut ctl = build_controller(ControllerKind::SmcPzt, &s, &plant).unwrap();
        let r = Simulator::new()
            .loop_spectral_radius(&plant, ctl.as_mut(), &rs, false)
            .unwrap();
        println!("smc-pzt, block-force kappa, k_r = {gain:.1}: loop radius {r:.6}");
        assert_eq!(r < 1.0, stable, "k_r = {gain}: radius {r}");
    }
}

/// `actuator.end_loss` in a study file reaches the reduced model of every command (the
/// plant of `plant_and_modes`): tip deflection per volt of one pair at 0, 0.1, 0.255 m
/// with δ = 3 mm against the 3-D figures (1.5 %, their 2–3 digits) and against the beam
/// formula `κ/EI_c · L_eff · (L − (x_0 + x_1)/2)` (0.2 %: 30 modes of a 100-element mesh).
#[test]
fn end_loss_study_key_works() {
    for (a, three_d) in [(0.0, 1.79e-6), (0.1, 1.21e-6), (0.255, 0.54e-6)] {
        let text = format!(
            "name = \"e\"\n[actuator]\nend_loss = 0.003\n[placement]\npairs = [{a:?}]\n\
             [modes]\nplant = 30\n"
        );
        let study = parse_study(&text, "e.toml")
            .unwrap()
            .into_study("e.toml")
            .unwrap();
        assert!((study.arm.actuator.end_loss - 0.003).abs() < 1e-15);
        let (m, _) = plant(&study, &study.layout);
        let modal = static_tip_per_volt(&m);
        let arm = &study.arm;
        let (x0, x1) = arm.active_span(a, 0.003);
        let l_eff = if a == 0.0 { 0.037 } else { 0.034 };
        assert!((x1 - x0 - l_eff).abs() < 1e-12);
        let beam =
            arm.kappa() / arm.patched_section().ei * l_eff * (arm.beam.length - 0.5 * (x0 + x1));
        assert!(
            ((modal - beam) / beam).abs() < 2e-3,
            "a = {a}: {modal} vs {beam}"
        );
        assert!(
            ((modal - three_d) / three_d).abs() < 0.015,
            "a = {a}: {modal}"
        );
        println!("end_loss 3 mm, a = {a}: {modal:.4e} m/V (beam {beam:.4e}, 3-D {three_d:.2e})");
    }
    // The default is the geometric span; an end loss eating the patch is refused.
    let study = parse_study("name = \"e\"\n", "e.toml")
        .unwrap()
        .into_study("e.toml")
        .unwrap();
    assert!(study.arm.actuator.end_loss.abs() < 1e-300);
    let err = parse_study("name = \"e\"\n[actuator]\nend_loss = 0.02\n", "e.toml")
        .unwrap()
        .into_study("e.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("actuator.end_loss") && err.contains("0.0030"),
        "{err}"
    );
}

/// The reference study's smc-pzt controller with its sensors and filters (free and
/// locked), plant on `n_plant` modes (filters on 2); output feedback, brake.
fn braked_rig(
    n_plant: usize,
    sensors: SensorSettings,
) -> (Study, ReducedModel, OutputModel, OutputFeedback) {
    let mut study = study_with(KappaModel::BlockForce, 4);
    study.simulation.brake = true;
    study.sensors = sensors;
    let layout = study.layout.clone();
    let (plant4, modes) = plant(&study, &layout);
    let plant = plant4.truncated(n_plant);
    let model = plant.truncated(study.modes.count);
    let on_plant = OutputModel::new(&study.sensors, &study.arm, &layout, &plant, &modes).unwrap();
    let on_model = OutputModel::new(&study.sensors, &study.arm, &layout, &model, &modes).unwrap();
    let period = 1.0 / study.simulation.control_rate;
    let fb = OutputFeedback::new(
        SensorBank::new(on_plant.clone(), 1, 0, true),
        &model,
        &on_model,
        &study.sensors,
        period,
        5.0,
        200.0,
    )
    .unwrap();
    (study, plant, on_plant, fb)
}

/// Exact sensors: design noise encoder 1e-6 rad, gauges 1e-7 (the gain only).
fn exact_sensors() -> SensorSettings {
    let mut s = SensorSettings {
        encoder: Some(sfm_place::model::Encoder {
            counts_per_rev: 0.0,
            noise: 1e-6,
        }),
        ..SensorSettings::default()
    };
    if let Some(g) = s.gauges.as_mut() {
        g.noise = 1e-7;
    }
    s
}

/// The loop after the braked stop with the filter of the locked beam.
///
/// - Full state: the analytic locked loop against the driver's finite-difference
///   after-stop radius (1e-5 relative, as for the loop before the stop; 1e-4 with 4 modes).
/// - No spillover (plant on the filter's 2 modes): separation, the radius is the larger
///   of the full-state one and the locked filter's error radius (1e-6: the controller's
///   finite-difference linearisation). With the stated sensors (1 µε) the locked
///   filter's error poles (0.99975) are slower than the controlled beam's (0.99958) and
///   set the radius; with exact sensors the full-state radius is left.
/// - The radius is the decay rate of the loop: 200000 periods of the linear loop
///   `v_{k+1} = T v_k` from a fixed start, the ratio of `|v_k|` (averaged over five turns
///   of the leading pair) at k = 200000 and 100000, to the power 1/100000 (the next
///   eigenvalue, 0.99958 against 0.99975, has faded by e^-17 by then; tolerance 2e-6 for
///   what is left of it and of the pair's beat).
/// - Spillover (plant on 3 and 4 modes): finite, printed (3 modes: 1 + 9e-6 through the
///   locked filter, flagged; 4 modes: the full-state locked loop itself is unstable).
#[test]
fn loop_after_the_braked_stop_with_the_locked_filter_works() {
    for (n_plant, sensors_kind, sensors) in [
        (2, "stated", SensorSettings::default()),
        (2, "exact", exact_sensors()),
        (3, "stated", SensorSettings::default()),
        (4, "stated", SensorSettings::default()),
    ] {
        let (study, plant, on_plant, fb) = braked_rig(n_plant, sensors);
        let locked = fb
            .locked_estimator()
            .expect("gauges observe the locked beam");
        let rs = RunSettings::from_study(&study);
        let t0 = rs.trajectory.t_end + rs.period();
        let rest = rs.trajectory.at(t0);
        let mut ctl = build_controller(ControllerKind::SmcPzt, &study, &plant).unwrap();
        let driver = Simulator::new()
            .loop_spectral_radius(&plant, ctl.as_mut(), &rs, true)
            .unwrap();
        let ideal = ActuatorDynamics::default();
        let full = sampled_loop_after_stop(
            &plant,
            ctl.as_mut(),
            rest,
            t0,
            rs.period(),
            &ideal,
            Feedback::State,
            None,
        )
        .unwrap();
        // RK4 truncation of the driver's map, (ω_N h)⁵/120 per step: 1e-5 up to 3 modes,
        // 1e-4 with mode 4 (ω_4 h ≈ 0.4).
        let tol = if n_plant < 4 { 1e-5 } else { 1e-4 };
        assert!(
            (full.radius - driver).abs() < tol * driver,
            "{} vs {driver}",
            full.radius
        );
        let est = Feedback::Estimated {
            sensors: &on_plant,
            estimator: fb.estimator(),
        };
        let with = sampled_loop_after_stop(
            &plant,
            ctl.as_mut(),
            rest,
            t0,
            rs.period(),
            &ideal,
            est,
            Some(AfterStopFilter::Locked(locked)),
        )
        .unwrap();
        let obs = spectral_radius(&locked.error_transition());
        println!(
            "after stop, plant {n_plant} modes, {sensors_kind} sensors: full state {:.7} (driver {driver:.7}), locked filter {:.7}, filter error radius {obs:.5}",
            full.radius, with.radius
        );
        assert!(with.radius.is_finite());
        if n_plant == 2 {
            assert!(
                (with.radius - full.radius.max(obs)).abs() < 1e-6,
                "{} vs max({}, {obs})",
                with.radius,
                full.radius
            );
            if !matches!(sensors_kind, "stated") {
                assert!(
                    (with.radius - full.radius).abs() < 1e-6,
                    "exact sensors: {} vs {}",
                    with.radius,
                    full.radius
                );
            }
            // Decay of the linear loop.
            let d = with.matrix.nrows();
            let mut v = DVector::from_fn(d, |i, _| (1.0 + i as f64).sin());
            // |v_k|² summed over 1508 periods (five turns of the leading pair, whose
            // angle is 0.0208 rad per period) at k = 100000 and 200000: the oscillation
            // of |v_k| with the pair's phase averages out.
            let (mut s1, mut s2) = (0.0, 0.0);
            for k in 0..201_508 {
                v = &with.matrix * v;
                if (100_000..101_508).contains(&k) {
                    s1 += v.norm_squared();
                } else if k >= 200_000 {
                    s2 += v.norm_squared();
                }
            }
            let rate = (s2 / s1).powf(0.5 / 100_000.0);
            println!("  decay rate of the linear loop {rate:.7}");
            assert!(
                (rate - with.radius).abs() < 2e-6,
                "{rate} vs {}",
                with.radius
            );
        }
    }
}

/// The run reports the after-stop radius of the loop it closes: under output feedback
/// with the brake, `closed_loop`'s `loop_spectral_radius_after_stop` is the locked-filter
/// loop (here no spillover: the larger of the driver's full-state radius and the locked
/// filter's error radius, 1e-6).
#[test]
fn output_feedback_run_reports_the_after_stop_loop_works() {
    let mut study = study_with(KappaModel::BlockForce, 2);
    study.simulation.brake = true;
    study.control.feedback = sfm_place::model::FeedbackKind::Output;
    let (plant, modes) = plant(&study, &study.layout);
    let run = closed_loop(
        &study,
        &plant,
        Some((&study.layout, &modes)),
        ControllerKind::SmcPzt,
        &mut Simulator::new(),
        None,
        0,
    )
    .unwrap();
    let after = run.metrics.loop_spectral_radius_after_stop.unwrap();
    let (_, _, _, fb) = braked_rig(2, SensorSettings::default());
    let obs = spectral_radius(&fb.locked_estimator().unwrap().error_transition());
    let rs = RunSettings::from_study(&study);
    let mut ctl = build_controller(ControllerKind::SmcPzt, &study, &plant).unwrap();
    let driver = Simulator::new()
        .loop_spectral_radius(&plant, ctl.as_mut(), &rs, true)
        .unwrap();
    println!("output feedback run: after-stop radius {after:.7} (full state {driver:.7}, filter {obs:.5})");
    assert!(
        (after - driver.max(obs)).abs() < 1e-6,
        "{after} vs {driver}, {obs}"
    );
}
