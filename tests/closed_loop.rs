//! Closed-loop sampled-data simulation (SPEC §5, §6).

use nalgebra::{DMatrix, DVector};
use sfm_place::dynamics::ReducedModel;
use sfm_place::model::{ControllerKind, Study};
use sfm_place::sim::{simulate_model, Simulator, TimeHistory};

/// Hand-made plausible reduced model (J_0 ≈ 0.0101 kg m², f_1 ≈ 6.7 Hz, f_2 ≈ 45 Hz).
fn hand_made() -> ReducedModel {
    ReducedModel {
        j0: 0.0101,
        m_theta_q: DVector::from_vec(vec![0.0975, -0.012]),
        omega: DVector::from_vec(vec![42.0, 280.0]),
        zeta: DVector::from_vec(vec![0.0, 0.0]),
        g_q: DMatrix::from_row_slice(2, 2, &[2.0e-4, 1.0e-4, -5.0e-4, 3.0e-4]),
        g_theta: DVector::from_vec(vec![0.0, 0.0]),
        kappa: 2.5e-4,
        phi_tip: DVector::from_vec(vec![3.5, -3.0]),
        tip_radius: 0.4175,
        half_thickness: 0.00135,
    }
}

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
    braked_energy_check(&hand_made());
}
