//! Output feedback through the closed-loop driver: exact sensors reproduce full-state
//! feedback, a wrong initial estimate decays at the observer's rate, the Kalman gain's
//! Riccati residual and poles.

use sfm_place::control::OutputModel;
use sfm_place::model::{ControllerKind, Encoder, FeedbackKind, SensorSettings, Study};
use sfm_place::sim::{OutputFeedback, RunSettings, Saturation, SensorBank, Simulator};
use sfm_place::workflow::{build_controller, closed_loop, plant_and_modes};

/// Exact sensors for the estimator's design: no quantisation; the design noise levels
/// (encoder 1e-6 rad, gauges 1e-7) only shape the gain — the measurements are exact.
fn exact_sensors() -> SensorSettings {
    let mut s = SensorSettings {
        encoder: Some(Encoder {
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

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// With exact measurements, ideal drives and the filter started at the true state, the
/// fed state stays at the plant state up to the filter's linear-model error, so every
/// metric matches full-state feedback within 1 % (the task's tolerance), each controller.
#[test]
fn exact_output_feedback_matches_state_feedback_works() {
    let study = Study {
        sensors: exact_sensors(),
        ..Study::default()
    };
    let mut solver = sfm_place::fe::ModalSolver::new();
    let (plant, modes) = plant_and_modes(&study, &study.layout, &mut solver).unwrap();
    let settings = RunSettings::from_study(&study);
    for kind in [
        ControllerKind::Smc,
        ControllerKind::SmcPzt,
        ControllerKind::Composite,
    ] {
        let mut sim = Simulator::new();
        let full = sim
            .run(
                &plant,
                build_controller(kind, &study, &plant).unwrap().as_mut(),
                &settings,
                None,
            )
            .unwrap();
        let model = plant.truncated(study.modes.count);
        let on_plant =
            OutputModel::new(&study.sensors, &study.arm, &study.layout, &plant, &modes).unwrap();
        let on_model =
            OutputModel::new(&study.sensors, &study.arm, &study.layout, &model, &modes).unwrap();
        let bank = SensorBank::new(on_plant, 7, 0, false);
        let mut fb = OutputFeedback::new(
            bank,
            &model,
            &on_model,
            &study.sensors,
            settings.period(),
            settings.max_torque,
            settings.max_voltage,
        )
        .unwrap();
        let mut c = build_controller(kind, &study, &plant).unwrap();
        let mut act = Saturation {
            max_torque: settings.max_torque,
            max_voltage: settings.max_voltage,
        };
        let out = sim
            .run_observed(&plant, c.as_mut(), &mut act, Some(&mut fb), &settings, None)
            .unwrap();
        for (name, a, b) in [
            ("j_vib", out.j_vib, full.j_vib),
            ("j_res", out.j_res, full.j_res),
            ("rms_error", out.rms_error_rad, full.rms_error_rad),
            ("residual_tip", out.residual_tip_m, full.residual_tip_m),
            ("energy", out.control_energy_v2s, full.control_energy_v2s),
        ] {
            eprintln!(
                "{kind:?} {name}: output {a:e} state {b:e} rel {:e}",
                rel(a, b)
            );
            // Below 1e-6 V² s (voltages under 1 mV rms: the composite law's PZT channel on
            // this study) the energy is numerical noise; compare absolutely there.
            let small = name == "energy" && a.max(b) < 1e-6;
            assert!(rel(a, b) < 0.01 || small, "{kind:?} {name}: {a} vs {b}");
        }
    }
}

/// Kalman gain of the default sensors: DARE relative residual below 1e-9 and the error
/// transition `A − L C A` inside the unit circle.
#[test]
fn kalman_gain_residual_and_poles_works() {
    let study = Study {
        control: sfm_place::model::ControlSettings {
            feedback: FeedbackKind::Output,
            ..Default::default()
        },
        ..Study::default()
    };
    let mut solver = sfm_place::fe::ModalSolver::new();
    let (plant, modes) = plant_and_modes(&study, &study.layout, &mut solver).unwrap();
    let mut sim = Simulator::new();
    let run = closed_loop(
        &study,
        &plant,
        Some((&study.layout, &modes)),
        ControllerKind::Composite,
        &mut sim,
        None,
        0,
    )
    .unwrap();
    let obs = run.observer.unwrap();
    eprintln!(
        "residual {:e}, error radius {}, loop radius {}, rms tip error {:e} m, J_res {:e}",
        obs.estimator.riccati_residual(),
        obs.error_radius,
        run.metrics.loop_spectral_radius,
        obs.error.rms_tip_m,
        run.metrics.j_res
    );
    assert!(obs.estimator.riccati_residual() < 1e-9);
    assert!(obs.error_radius < 1.0);
    assert!(run.metrics.loop_spectral_radius < 1.0);
}

/// A wrong initial estimate on the uncontrolled arm (small free vibration, exact
/// measurements, same model in plant and filter): the modal estimation error at sample k
/// is `[(A − L C A)^k (I − L C) δ]_q` (the first update only corrects the wrong start
/// `x0 + δ`). Checked at k = 40 against the driver's estimate and the recorded plant
/// state; tolerance 1e-4 of the predicted error's norm (the plant is nonlinear, the
/// filter's model is its linearisation at rest: O(q²) terms with q ~ 1e-4; measured
/// agreement ≈ 1e-8 relative).
#[test]
fn wrong_initial_estimate_decays_at_observer_rate_works() {
    let mut study = Study {
        sensors: exact_sensors(),
        ..Study::default()
    };
    study.simulation.initial_q = vec![1e-4, 0.0];
    let mut solver = sfm_place::fe::ModalSolver::new();
    let (plant, modes) = plant_and_modes(&study, &study.layout, &mut solver).unwrap();
    let n = plant.modes();
    let mut settings = RunSettings::from_study(&study);
    let k = 40usize;
    settings.duration = (k + 1) as f64 * settings.period();
    settings.trajectory.t_end = 10.0;
    settings.trajectory.theta_end = settings.trajectory.theta0;
    let on = OutputModel::new(&study.sensors, &study.arm, &study.layout, &plant, &modes).unwrap();
    let bank = SensorBank::new(on.clone(), 1, 0, false);
    let mut x0 = vec![0.0; 2 * n + 2];
    x0[0] = settings.trajectory.theta0;
    x0[1] = 1e-4;
    let mut delta = vec![0.0; 2 * n + 2];
    delta[1] = -2e-3;
    delta[2] = 5e-4;
    delta[n + 2] = 0.3;
    let wrong: Vec<f64> = x0.iter().zip(&delta).map(|(a, b)| a + b).collect();
    let mut fb = OutputFeedback::new(
        bank,
        &plant,
        &on,
        &study.sensors,
        settings.period(),
        settings.max_torque,
        settings.max_voltage,
    )
    .unwrap()
    .with_initial_estimate(wrong);
    let mut c = build_controller(ControllerKind::None, &study, &plant).unwrap();
    let mut act = Saturation {
        max_torque: settings.max_torque,
        max_voltage: settings.max_voltage,
    };
    let mut h = sfm_place::sim::TimeHistory::new(1);
    let mut sim = Simulator::new();
    sim.run_observed(
        &plant,
        c.as_mut(),
        &mut act,
        Some(&mut fb),
        &settings,
        Some(&mut h),
    )
    .unwrap();
    let est = fb.estimator();
    let nx = 2 * n + 2;
    let d = nalgebra::DVector::from_vec(delta);
    let i_lc = nalgebra::DMatrix::identity(nx, nx) - est.l() * est.c_d();
    let mut e = &i_lc * d;
    let t = est.error_transition();
    for _ in 0..k {
        e = &t * e;
    }
    let p = plant.pairs();
    let row = h.row(k);
    let rho = sfm_place::control::spectral_radius(&t);
    for j in 0..n {
        let actual = est.estimate()[1 + j] - row[10 + p + j];
        let predicted = e[1 + j];
        eprintln!("q{j}: actual error {actual:e}, predicted {predicted:e}, radius {rho}");
        assert!((actual - predicted).abs() < 1e-4 * e.norm().max(1e-12));
    }
    assert!(rho < 1.0);
}
