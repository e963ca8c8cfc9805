//! One sample of the composite and smc-pzt laws against the matrix formulas of
//! docs/control.md, *Composite law* and *PZT rate feedback*, written here with nalgebra
//! from the design's public gains:
//!
//! - composite, hub free: `τ_f = −K_m z − K_r [θ − θ_d, θ' − θ_d']`,
//!   `U = −K_m z − K_r [⋯]` (rows 1…p), `z = [q − c τ_s, q']`, `τ = τ_s + τ_f`;
//! - composite, braked: `U = −K_m [q, q']` (rows 1…p), `τ = 0`;
//! - smc-pzt: `U = −k_r (g_q/κ)ᵀ q'`.
//!
//! Both sides sum the same products, so they agree to rounding of a dot product of 2n
//! terms: 1e-12 relative to the largest term.

use nalgebra::DVector;
use sfm_place::control::{
    Command, CompositeController, Controller, PztRateFeedback, Reference, SlidingMode,
    SmcPztController,
};
use sfm_place::fe::ModalSolver;
use sfm_place::model::Study;
use sfm_place::sim::{composite_design, observe, plant_model};

/// A deterministic pseudo-random state of length `ns` (scale 1e-3) for sample `k`.
fn state(ns: usize, k: usize) -> Vec<f64> {
    (0..ns)
        .map(|i| 1e-3 * ((k * 7 + i * 13) as f64 * 0.618).sin())
        .collect()
}

#[test]
fn composite_sample_matches_matrix_formula_works() {
    let study = Study::default();
    let plant = plant_model(&study, &study.layout, &mut ModalSolver::new()).unwrap();
    let design = composite_design(&study, &plant).unwrap();
    let period = 1.0 / study.simulation.control_rate;
    let slow = SlidingMode::new(study.control.smc, plant.j0, period);
    let mut c = CompositeController::new(slow.clone(), design.clone());
    let mut reference_slow = slow;
    let (n, big_n, p) = (design.q_bar_per_torque.len(), plant.modes(), plant.pairs());
    let mut cmd = Command::zeros(p);
    for k in 0..50 {
        let x = state(plant.state_len(), k);
        let r = Reference {
            angle: 0.01 * k as f64,
            rate: 0.2,
            accel: -0.1,
        };
        let braked = k >= 40;
        c.command(&observe(k as f64 * period, r, &x, braked), &mut cmd);
        let (q, qd) = (&x[1..=big_n], &x[big_n + 2..2 * big_n + 2]);
        let tau_s = if braked {
            0.0
        } else {
            reference_slow.update(&r, x[0], x[big_n + 1]).tau_s
        };
        let qbar = if braked { 0.0 } else { tau_s };
        let z = DVector::from_fn(2 * n, |j, _| {
            if j < n {
                q[j] - design.q_bar_per_torque[j] * qbar
            } else {
                qd[j - n]
            }
        });
        let rigid = DVector::from_vec(vec![x[0] - r.angle, x[big_n + 1] - r.rate]);
        let mut uf = -(&design.gain_modal * &z);
        if !braked {
            uf -= &design.gain_rigid * &rigid;
        }
        let scale = design.gain_modal.amax() * z.amax() + design.gain_rigid.amax() * 1e-2;
        let tol = 1e-12 * scale.max(f64::MIN_POSITIVE);
        for i in 0..p {
            assert!(
                (cmd.u[i] - uf[1 + i]).abs() <= tol,
                "sample {k} U_{i}: {} vs {}",
                cmd.u[i],
                uf[1 + i]
            );
        }
        if braked {
            assert!(cmd.tau.abs() < 1e-300 && cmd.tau_f.abs() < 1e-300);
        } else {
            assert!((cmd.tau_f - uf[0]).abs() <= tol, "sample {k} τ_f");
            assert!((cmd.tau_s - tau_s).abs() <= 1e-15 * tau_s.abs().max(1.0));
            assert!((cmd.tau - (tau_s + uf[0])).abs() <= tol + 1e-15 * tau_s.abs());
        }
    }
}

#[test]
fn smc_pzt_sample_matches_matrix_formula_works() {
    let study = Study::default();
    let plant = plant_model(&study, &study.layout, &mut ModalSolver::new()).unwrap();
    let period = 1.0 / study.simulation.control_rate;
    let gain = 0.7;
    let mut c = SmcPztController {
        slow: SlidingMode::new(study.control.smc, plant.j0, period),
        pzt: PztRateFeedback::new(&plant, gain),
    };
    let (big_n, p) = (plant.modes(), plant.pairs());
    let mut cmd = Command::zeros(p);
    for k in 0..20 {
        let x = state(plant.state_len(), k);
        let braked = k % 2 == 1;
        c.command(&observe(0.0, Reference::default(), &x, braked), &mut cmd);
        let qd = DVector::from_column_slice(&x[big_n + 2..2 * big_n + 2]);
        let u = -gain * (plant.g_q.transpose() * &qd) / plant.kappa;
        let tol = 1e-12 * (gain * plant.g_q.amax() / plant.kappa * qd.amax() * big_n as f64);
        for i in 0..p {
            assert!((cmd.u[i] - u[i]).abs() <= tol, "sample {k} U_{i}");
        }
    }
}
