//! Closed-loop sampled-data simulation (docs/control.md; docs/simulation.md, *Scenario*).

use sfm_place::dynamics::ReducedModel;
use sfm_place::model::{ControllerKind, Study};
use sfm_place::sim::{Simulator, TimeHistory};
use sfm_place::workflow::simulate_model;

/// `none`, ζ = 0, braked stop at t_e = 0.5 s from q(0) = [0.001, 0], θ'(0) = 0.5 rad/s:
/// the energy is constant before the lock and after it (RK4 at 1e-4 s: drift ≪ 1e-6),
/// and the jump at the lock equals `½ θ'⁻² (J_0 + qᵀq − |m_θq|²)` computed from the
/// state of an unbraked run stopped at t_e.
fn braked_energy_check(plant: &ReducedModel) {
    let mut study = Study::default();
    study.simulation.initial_q = vec![0.001];
    study.simulation.initial_rate = 0.5;
    study.simulation.brake = true;
    let mut sim = Simulator::new();
    let mut hist = TimeHistory::new(1);
    let m = simulate_model(
        &study,
        plant,
        ControllerKind::None,
        &mut sim,
        Some(&mut hist),
    )
    .unwrap();
    assert!(m.loop_spectral_radius_after_stop.is_some());
    let cols = hist.columns();
    let ie = cols.iter().position(|c| c == "energy_j").unwrap();
    let it = cols.iter().position(|c| c == "t_s").unwrap();
    let e0 = hist.row(0)[ie];
    let k_lock = hist
        .rows()
        .position(|r| r[it] >= 0.5 - 1e-12)
        .expect("lock sample");
    let (mut before, mut after): (f64, f64) = (0.0, 0.0);
    let e_after = hist.row(k_lock)[ie];
    for (k, r) in hist.rows().enumerate() {
        if k < k_lock {
            before = before.max((r[ie] - e0).abs() / e0);
        } else {
            after = after.max((r[ie] - e_after).abs() / e_after);
        }
    }
    // State just before the lock: the same run without brake, ended at t_e.
    let mut pre = study.clone();
    pre.simulation.brake = false;
    pre.simulation.duration = 0.5;
    simulate_model(&pre, plant, ControllerKind::None, &mut sim, None).unwrap();
    let x = sim.final_state().to_vec();
    let n = plant.modes();
    let qq: f64 = x[1..=n].iter().map(|v| v * v).sum();
    let removed = 0.5 * x[n + 1].powi(2) * (plant.j0 + qq - plant.m_theta_q.norm_squared());
    let jump = hist.row(k_lock - 1)[ie] - e_after;
    println!(
        "braked none: drift before {before:.2e}, after {after:.2e}; jump {jump:.6e} J, removed kinetic energy {removed:.6e} J"
    );
    assert!(before < 1e-6 && after < 1e-6);
    // The jump is measured from the last sample before the lock (energy constant to
    // `before` relative) so the tolerance is 1e-6 of E_0.
    assert!((jump - removed).abs() < 1e-6 * e0, "{jump} vs {removed}");
    assert!(
        removed > 0.01 * e0,
        "the lock must remove energy (test not vacuous)"
    );
}

#[test]
fn braked_stop_energy_hand_made_works() {
    braked_energy_check(&ReducedModel::hand_made());
}

// ---------------------------------------------------------------------------------------
// Reference arm (docs/model.md, *Reference arm*; pairs at 0 and 0.255 m, 100 elements, 2
// clamped modes, ζ = 0, the default scenario of docs/simulation.md, *Scenario*: quintic
// 0 → 1 rad in 0.5 s, 2 s, RK4 1e-4 s, 2 kHz).

use sfm_place::model::{FastDesign, LqrPreset};
use sfm_place::sim::Metrics;
use sfm_place::workflow::{evaluate, plant_model, EvalWorkspace};

/// The published method's study (the `paper` κ and k_r = 3000 pinned, as in
/// `studies/paper.toml`).
fn paper_study() -> Study {
    let mut s = Study::default();
    s.arm.actuator.kappa_model = sfm_place::model::KappaModel::Paper;
    s.control.pzt.rate_gain = sfm_place::model::PztSettings::PAPER_RATE_GAIN;
    s
}

fn reference_plant() -> ReducedModel {
    let s = paper_study();
    plant_model(&s, &s.layout, &mut EvalWorkspace::new().solver).unwrap()
}

fn run(brake: bool, kind: ControllerKind, preset: LqrPreset, design: FastDesign) -> Metrics {
    let mut s = paper_study();
    s.simulation.brake = brake;
    s.control.lqr.preset = preset;
    s.control.lqr.fast_design = design;
    let m = evaluate(&s, &s.layout, kind, &mut EvalWorkspace::new()).unwrap();
    println!(
        "brake={brake} {kind} {preset:?} {design:?}: j_vib {:.3e} j_res {:.3e} j_qs {:.3e} rms_e {:.3e} max_e {:.3e} final_e {:.2e} res_tip {:.3e} settle {:.3} rms_tip {:.3e} tau {:.3} U {:.1} E_u {:.3e} sat {:.3} chatter {:.4} rho {:.5} rho_stop {:?}",
        m.j_vib, m.j_res, m.j_qs, m.rms_error_rad, m.max_error_rad, m.final_error_rad,
        m.residual_tip_m, m.settling_time_s, m.rms_tip_m, m.peak_torque_nm, m.peak_voltage_v,
        m.control_energy_v2s, m.saturation_fraction, m.chatter_fraction,
        m.loop_spectral_radius, m.loop_spectral_radius_after_stop
    );
    m
}

/// [`run`] with the decoupled fast design.
fn run_decoupled(brake: bool, kind: ControllerKind, preset: LqrPreset) -> Metrics {
    run(brake, kind, preset, FastDesign::Decoupled)
}

/// Asserts `|v − reference| ≤ rel · reference`, naming the quantity `what`.
#[track_caller]
fn assert_within(what: &str, v: f64, reference: f64, rel: f64) {
    assert!(
        (v - reference).abs() <= rel * reference,
        "{what} {v} not within {rel} of {reference}"
    );
}

#[test]
fn braked_stop_energy_fe_works() {
    braked_energy_check(&reference_plant());
}

#[test]
fn reference_arm_smc_matches_independent_figures_works() {
    // docs/simulation.md, *Reference figures without the brake*: J_res ≈ 1.3e-5 J s,
    // residual tip ≈ 1.7 mm, settling ≈ 0.24 s, RMS error ≈ 1.1 mrad, peak τ ≈ 0.3 N m.
    // "Roughly" read as ±20 % (±25 % on J_res).
    let m = run_decoupled(false, ControllerKind::Smc, LqrPreset::Paper);
    assert_within("m.j_res", m.j_res, 1.3e-5, 0.25);
    assert_within("m.residual_tip_m", m.residual_tip_m, 1.7e-3, 0.2);
    assert_within("m.settling_time_s", m.settling_time_s, 0.24, 0.2);
    assert_within("m.rms_error_rad", m.rms_error_rad, 1.1e-3, 0.2);
    assert_within("m.peak_torque_nm", m.peak_torque_nm, 0.3, 0.2);
    assert!(m.final_error_rad < 1e-3 && m.chatter_fraction < 0.1);
    assert!(m.saturation_fraction < 1e-12 && m.loop_spectral_radius < 1.0);
}

#[test]
fn reference_arm_all_controllers_track_works() {
    // Every controller and preset: final error < 1 mrad, chatter < 10 %, no saturation,
    // sampled loop stable — except composite/paper/coupled, which does not track
    // (measured: final error ≈ 2.6 mrad, chatter ≈ 16 %; its gain's rigid columns undo
    // most of the slow loop's rate feedback). That case is pinned as the finding it is:
    // J_res several times smc's (docs/simulation.md, *Reference figures without the
    // brake*: ≈ 4×).
    let smc = run_decoupled(false, ControllerKind::Smc, LqrPreset::Paper);
    let pzt = run_decoupled(false, ControllerKind::SmcPzt, LqrPreset::Paper);
    let mut all = vec![("smc", smc), ("smc-pzt", pzt)];
    for preset in [LqrPreset::Paper, LqrPreset::Bryson] {
        for design in [FastDesign::Decoupled, FastDesign::Coupled] {
            let m = run(false, ControllerKind::Composite, preset, design);
            if preset == LqrPreset::Paper && design == FastDesign::Coupled {
                assert!(m.j_res > 2.5 * smc.j_res && m.j_res < 6.0 * smc.j_res);
                assert!(
                    m.final_error_rad > 1e-3,
                    "paper/coupled now tracks: update the docs"
                );
                continue;
            }
            all.push(("composite", m));
        }
    }
    for (name, m) in &all {
        assert!(
            m.final_error_rad < 1e-3,
            "{name}: final error {}",
            m.final_error_rad
        );
        assert!(
            m.chatter_fraction < 0.1,
            "{name}: chatter {}",
            m.chatter_fraction
        );
        assert!(m.saturation_fraction < 1e-12, "{name}: saturation");
        assert!(
            m.loop_spectral_radius < 1.0,
            "{name}: rho {}",
            m.loop_spectral_radius
        );
    }
    // Reference figures without the brake (docs/simulation.md): composite/paper J_res ≈ 5×
    // smc's with idle PZTs; composite/bryson J_res ≈ smc's with the PZTs at ≈ 85 V.
    let paper = all[2].1;
    assert!(paper.j_res > 3.0 * smc.j_res && paper.j_res < 8.0 * smc.j_res);
    assert!(paper.peak_voltage_v < 1.0);
    let bryson = all[3].1;
    assert_within("bryson.j_res", bryson.j_res, smc.j_res, 0.3);
    assert_within("bryson.peak_voltage_v", bryson.peak_voltage_v, 85.0, 0.25);
}

#[test]
fn reference_arm_braked_matches_independent_figures_works() {
    // Reference figures with the brake (docs/simulation.md; ζ = 0, Bryson preset):
    // J_res ≈ 4.8e-4 (smc), ≈ 2.2e-4 (composite), ≈ 1.7e-4 (smc-pzt, k_r = 3000);
    // "roughly" read as ±25 %.
    let smc = run_decoupled(true, ControllerKind::Smc, LqrPreset::Bryson);
    let comp = run_decoupled(true, ControllerKind::Composite, LqrPreset::Bryson);
    let pzt = run_decoupled(true, ControllerKind::SmcPzt, LqrPreset::Bryson);
    assert_within("smc.j_res", smc.j_res, 4.8e-4, 0.25);
    assert_within("comp.j_res", comp.j_res, 2.2e-4, 0.25);
    assert_within("pzt.j_res", pzt.j_res, 1.7e-4, 0.25);
    // After the stop: smc leaves the undamped arm (ρ = 1 to round-off); the pairs damp it.
    let after = |m: &Metrics| m.loop_spectral_radius_after_stop.unwrap();
    assert!((after(&smc) - 1.0).abs() < 1e-9);
    assert!(after(&comp) < 1.0 && after(&pzt) < 1.0);
    // Coupled and paper presets run too (reported, not compared).
    for preset in [LqrPreset::Paper, LqrPreset::Bryson] {
        for design in [FastDesign::Decoupled, FastDesign::Coupled] {
            run(true, ControllerKind::Composite, preset, design);
        }
    }
}

#[test]
fn scaled_fast_state_warns_works() {
    let mut s = paper_study();
    s.control.lqr.fast_state = sfm_place::model::FastState::Scaled;
    let plant = reference_plant();
    match sfm_place::workflow::composite_design(&s, &plant) {
        Ok(d) => {
            assert!(!d.warnings.is_empty());
            println!("scaled: K_f max |entry| {:.3e}", d.k_f.amax());
        }
        Err(e) => println!("scaled: design fails: {e}"),
    }
}
