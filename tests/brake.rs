//! Braked stop and loop health (docs/control.md, *Loop health*; docs/simulation.md,
//! *Braked stop*).
//!
//! Reference arm of docs/model.md, *Reference arm* (pairs at 0 and 0.255 m unless stated,
//! 100 elements, ζ = 0, the default scenario of docs/simulation.md, *Scenario*: quintic
//! 0 → 1 rad in t_e = 0.5 s, 2 s, RK4 at 1e-4 s, 2 kHz), with `simulation.brake = true`: at
//! t_e the hub locks impulsively, `q'⁺ = q'⁻ + m_θqᵀ θ'⁻` (M_qq = I), θ' = 0, θ fixed;
//! afterwards `q'' + K q = g_q U`.
//!
//! Independent values used here:
//! - the kinetic energy the lock removes, `½ θ'⁻² (J_0 + qᵀq − |m_θq|²)`, from the state of
//!   an unbraked run ended at t_e (the lock's own return value is not used);
//! - with `smc` (no voltage, no torque after the stop) and ζ = 0 the flexible energy after
//!   the lock is constant, so `J_res = E_vib(t_e⁺) (T − t_e)` exactly;

mod common;

use sfm_place::model::{ControllerKind, Layout, LqrPreset, Study};
use sfm_place::placement::{check_loop, MARGINAL_RADIUS_TOL};
use sfm_place::sim::{Simulator, TimeHistory};
use sfm_place::workflow::{evaluate, plant_model, simulate_model, EvalWorkspace};

/// The built-in default study with the brake and the Bryson preset: `studies/paper-brake.toml`
/// without its pinned published κ (so block-force κ, and the rate gain scaled to it).
fn braked_study() -> Study {
    let mut s = Study::default();
    s.simulation.brake = true;
    s.control.lqr.preset = LqrPreset::Bryson;
    s
}

/// `none`, ζ = 0, FE plant with 4 modes, a free move from q(0), θ'(0) = 0.5 rad/s, and the
/// lock in the middle of a control period (t_e = 0.50025 s, half a period after a sample:
/// the driver splits that period at t_e). The energy is constant before and after the lock
/// to 1e-6 relative, and the jump equals the kinetic energy the lock removes.
///
/// RK4 step 2.5e-5 s (pinned): at 1e-4 s the fourth mode (≈ 0.2 rad per step) loses
/// ≈ (ωh)⁶/72 of its energy per step to RK4's dissipation, a 2e-4 relative drift of the
/// total here — the integrator's error, not the model's; a quarter of the step cuts the
/// per-time error by 4⁵.
#[test]
fn braked_stop_mid_period_energy_works() {
    let mut study = braked_study();
    study.modes.plant = 4;
    study.trajectory.t_end = 0.50025;
    study.simulation.initial_q = vec![0.002, -0.0002, 0.00002];
    study.simulation.initial_rate = 0.5;
    study.simulation.step = 2.5e-5;
    // The fine RK4 (the default ETDRK4 at one step per period drifts by 1.9e-6 before
    // the lock on this four-mode plant, ω_4 T_c ≈ 1: the model is what is tested here).
    study.simulation.integrator = sfm_place::model::IntegratorKind::Rk4;
    let mut ws = EvalWorkspace::new();
    let plant = plant_model(&study, &study.layout, &mut ws.solver).unwrap();
    assert_eq!(plant.modes(), 4);
    let mut sim = Simulator::new();
    let mut hist = TimeHistory::new(1);
    let m = simulate_model(
        &study,
        &plant,
        ControllerKind::None,
        &mut sim,
        Some(&mut hist),
    )
    .unwrap();
    let cols = hist.columns();
    let col = |name: &str| cols.iter().position(|c| c == name).unwrap();
    let (it, ie, ith, itau) = (col("t_s"), col("energy_j"), col("theta_rad"), col("tau_nm"));
    let te = study.trajectory.t_end;
    // Rows are sample starts; the first row after the lock is t = 0.5005 s.
    let k_lock = hist.rows().position(|r| r[it] > te).unwrap();
    let e0 = hist.row(0)[ie];
    let e_after = hist.row(k_lock)[ie];
    let theta_lock = hist.row(k_lock)[ith];
    let (mut before, mut after): (f64, f64) = (0.0, 0.0);
    for (k, r) in hist.rows().enumerate() {
        if k < k_lock {
            before = before.max((r[ie] - e0).abs() / e0);
        } else {
            after = after.max((r[ie] - e_after).abs() / e_after);
            // Hub fixed, no torque.
            assert!(
                (r[ith] - theta_lock).abs() < 1e-15,
                "hub moved after the lock"
            );
            assert!(r[itau].abs() < 1e-300);
        }
    }
    // The state just before the lock, from an unbraked run ended at t_e.
    let mut pre = study.clone();
    pre.simulation.brake = false;
    pre.simulation.duration = te;
    simulate_model(&pre, &plant, ControllerKind::None, &mut sim, None).unwrap();
    let x = sim.final_state().to_vec();
    let n = plant.modes();
    let qq: f64 = x[1..=n].iter().map(|v| v * v).sum();
    let removed = 0.5 * x[n + 1].powi(2) * (plant.j0 + qq - plant.m_theta_q.norm_squared());
    let e_pre = plant.energy(&x);
    println!(
        "mid-period lock, 4 modes: drift before {before:.2e}, after {after:.2e}; E(t_e⁻) {e_pre:.6e} J, E after {e_after:.6e} J, removed {removed:.6e} J"
    );
    assert!(before < 1e-6 && after < 1e-6, "{before:e} {after:e}");
    // Jump at the lock = removed kinetic energy (energies constant to 1e-6 on each side).
    assert!(
        (e_pre - e_after - removed).abs() < 2e-6 * e0,
        "jump {} vs removed {removed}",
        e_pre - e_after
    );
    assert!(removed > 0.1 * e0, "the lock must remove energy");
    // ζ = 0, no input: the arm after the stop is undamped, radius 1 (marginal).
    let after_radius = m.loop_spectral_radius_after_stop.unwrap();
    assert!((after_radius - 1.0).abs() < 1e-6, "{after_radius}");
}

/// `smc` with the brake: after the stop neither torque nor voltage acts and the energy is
/// conserved, so `J_res = E_vib(t_e⁺) · (T − t_e)` with `E_vib(t_e⁺)` from the state of an
/// unbraked run ended at t_e, pushed through the lock by hand. The after-stop loop is
/// marginal (radius 1) and still a valid candidate.
#[test]
fn smc_braked_residual_energy_works() {
    let study = braked_study();
    let mut ws = EvalWorkspace::new();
    let plant = plant_model(&study, &study.layout, &mut ws.solver).unwrap();
    let m = simulate_model(&study, &plant, ControllerKind::Smc, &mut ws.sim, None).unwrap();
    let mut pre = study.clone();
    pre.simulation.brake = false;
    pre.simulation.duration = study.trajectory.t_end;
    simulate_model(&pre, &plant, ControllerKind::Smc, &mut ws.sim, None).unwrap();
    let mut x = ws.sim.final_state().to_vec();
    let n = plant.modes();
    let thd = x[n + 1];
    for k in 0..n {
        x[n + 2 + k] += plant.m_theta_q[k] * thd;
    }
    x[n + 1] = 0.0;
    let e_vib = plant.vibration_energy(&x);
    let expected = e_vib * (study.simulation.duration - study.trajectory.t_end);
    println!(
        "smc braked: J_res {:.6e}, E_vib(t_e+)·1.5 s {expected:.6e}, radius {:.6} / after {:.12}",
        m.j_res,
        m.loop_spectral_radius,
        m.loop_spectral_radius_after_stop.unwrap()
    );
    // RK4 drift of the undamped arm over 15 000 steps ≪ 1e-6.
    assert!((m.j_res / expected - 1.0).abs() < 1e-6);
    // The independent figure (docs/simulation.md, *Reference figures with the brake*):
    // ≈ 4.8e-4 J s (±25 %).
    assert!((m.j_res / 4.8e-4 - 1.0).abs() < 0.25, "{}", m.j_res);
    let after = m.loop_spectral_radius_after_stop.unwrap();
    assert!((after - 1.0).abs() <= MARGINAL_RADIUS_TOL, "{after}");
    assert!(m.loop_spectral_radius < 1.0);
    check_loop(&m).unwrap();
}

/// Controllers after the stop (docs/control.md, *After a braked stop*): the torque is 0 for
/// all, `smc` puts no voltage on the pairs, `composite` and `smc-pzt` keep acting through
/// the pairs and damp the arm (after-stop radius < 1), `smc-pzt`'s voltage is its rate law
/// `−k_r ṙ`.
#[test]
fn controllers_after_stop_work() {
    let study = braked_study();
    let mut ws = EvalWorkspace::new();
    let plant = plant_model(&study, &study.layout, &mut ws.solver).unwrap();
    for kind in [
        ControllerKind::Smc,
        ControllerKind::SmcPzt,
        ControllerKind::Composite,
    ] {
        let mut hist = TimeHistory::new(1);
        let m = simulate_model(&study, &plant, kind, &mut ws.sim, Some(&mut hist)).unwrap();
        let cols = hist.columns();
        let col = |name: &str| cols.iter().position(|c| c == name).unwrap();
        let (it, itau, iu1, iu2) = (col("t_s"), col("tau_nm"), col("u1_v"), col("u2_v"));
        let mut peak_u_after: f64 = 0.0;
        for r in hist
            .rows()
            .filter(|r| r[it] >= study.trajectory.t_end - 1e-12)
        {
            assert!(r[itau].abs() < 1e-300, "{kind}: torque after the stop");
            peak_u_after = peak_u_after.max(r[iu1].abs()).max(r[iu2].abs());
        }
        let after = m.loop_spectral_radius_after_stop.unwrap();
        println!("{kind}: peak |U| after the stop {peak_u_after:.2} V, radius after {after:.9}");
        match kind {
            ControllerKind::Smc => assert!(peak_u_after < 1e-300),
            _ => {
                assert!(peak_u_after > 1.0, "{kind}: pairs idle after the stop");
                assert!(after < 1.0 - 1e-5, "{kind}: no damping after the stop");
            }
        }
    }
    // smc-pzt's voltages at one sample after the stop equal −k_r (g_q/κ)ᵀ q', with q'
    // recovered by a central difference of the recorded q (sampled at 2 kHz, so only
    // to ≈ 1 %: the check is of the law's sign and size, not of round-off).
    let mut hist = TimeHistory::new(1);
    simulate_model(
        &study,
        &plant,
        ControllerKind::SmcPzt,
        &mut ws.sim,
        Some(&mut hist),
    )
    .unwrap();
    let cols = hist.columns();
    let col = |name: &str| cols.iter().position(|c| c == name).unwrap();
    let (iq1, iq2, iu1) = (col("q1"), col("q2"), col("u1_v"));
    let k = 1200; // t = 0.6 s, 0.1 s after the stop
    let dt = 1.0 / study.simulation.control_rate;
    let qd: Vec<f64> = [iq1, iq2]
        .iter()
        .map(|&i| (hist.row(k + 1)[i] - hist.row(k - 1)[i]) / (2.0 * dt))
        .collect();
    let rd: f64 = (0..2)
        .map(|j| plant.g_q[(j, 0)] / plant.kappa * qd[j])
        .sum();
    let expected = (-study.control.pzt.rate_gain * rd).clamp(-200.0, 200.0);
    let got = hist.row(k)[iu1];
    println!("smc-pzt at 0.6 s: U_1 {got:.3} V, −k_r ṙ_1 from q differences {expected:.3} V");
    assert!((got - expected).abs() < 0.05 * expected.abs().max(1.0));
}

/// The root pair under k_r = 3e4 (docs/simulation.md, *Reference figures with the brake*:
/// "makes the sampled loop of smc-pzt unstable before the stop"): the run still returns
/// numbers, but the health check rejects them.
#[test]
fn unstable_loop_is_rejected_works() {
    let mut study = braked_study();
    study.control.pzt.rate_gain = 3e4;
    let mut ws = EvalWorkspace::new();
    let root = Layout::new(vec![0.0]);
    match evaluate(&study, &root, ControllerKind::SmcPzt, &mut ws) {
        Ok(m) => {
            println!(
                "k_r = 3e4, pair at 0: J_res {:.4e} (a number that must not be ranked), radius {:.6}, saturated samples {:.3}",
                m.j_res, m.loop_spectral_radius, m.saturation_fraction
            );
            assert!(m.loop_spectral_radius > 1.0);
            // Lower than any stable one-pair layout at this gain (the next test's sweep
            // and optimize find ≈ 6.4–7.2e-5 just outside the unstable region, a ≈ 0.016
            // to 0.02 m): ranking it would pick an unstable loop held by saturation.
            assert!(m.j_res < 6.3e-5, "{}", m.j_res);
            let err = check_loop(&m).unwrap_err().to_string();
            assert!(err.contains("unstable"), "{err}");
        }
        Err(e) => println!("k_r = 3e4, pair at 0: run failed: {e}"),
    }
    // The reference gain at the same layout is healthy.
    study.control.pzt.rate_gain = 3000.0;
    let m = evaluate(&study, &root, ControllerKind::SmcPzt, &mut ws).unwrap();
    assert!(m.loop_spectral_radius < 1.0);
    check_loop(&m).unwrap();
}

const KR30K: &str =
    "name = \"kr30k\"\n[simulation]\nbrake = true\n[control.pzt]\nrate_gain = 3e4\n";

/// Black box: a one-pair braked sweep with k_r = 3e4. The layouts near the root are
/// unstable: `status` says so and their values are empty; every `ok` row has
/// `loop_radius` < 1 and `loop_radius_after_stop` < 1; `sweep.json`'s best `j_res` is the
/// minimum over the `ok` rows and not an unstable layout. `optimize` on the same grid
/// records the unstable layouts as failures and returns a stable best.
#[test]
fn sweep_and_optimize_skip_unstable_candidates_works() {
    let dir = common::scratch();
    let study = common::study_file(dir.path(), "kr30k.toml", KR30K);
    common::sfm(dir.path())
        .args(["--quiet", "--study"])
        .arg(&study)
        .args(["--out", "sweep", "sweep", "--pairs", "1", "--step", "0.01"])
        .args([
            "--criteria",
            "residual-vibration",
            "--controller",
            "smc-pzt",
        ])
        .assert()
        .success();
    let text = std::fs::read_to_string(dir.path().join("sweep/sweep.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|c| *c == n).unwrap();
    let (ij, ir, ia, is) = (
        col("j_res"),
        col("loop_radius"),
        col("loop_radius_after_stop"),
        header.len() - 1,
    );
    let (mut unstable, mut best): (Vec<f64>, Option<(f64, f64)>) = (Vec::new(), None);
    let mut ok_rows = 0;
    for l in lines {
        // The status of a failed row is quoted and may contain commas.
        let f: Vec<&str> = l.splitn(is + 1, ',').collect();
        let a: f64 = f[0].parse().unwrap();
        if f[is] == "ok" {
            ok_rows += 1;
            let (j, r, ra): (f64, f64, f64) = (
                f[ij].parse().unwrap(),
                f[ir].parse().unwrap(),
                f[ia].parse().unwrap(),
            );
            assert!(r < 1.0 && ra < 1.0, "row {a}: radii {r} {ra}");
            if best.is_none_or(|(_, b)| j < b) {
                best = Some((a, j));
            }
        } else {
            assert!(f[is].contains("unstable"), "row {a}: {}", f[is]);
            assert!(f[ij].is_empty(), "row {a}: an unstable row keeps no J_res");
            unstable.push(a);
        }
    }
    println!("k_r = 3e4: unstable one-pair starts {unstable:?}, best ok {best:?}");
    assert!(unstable.contains(&0.0) && ok_rows >= 20);
    let (a_best, j_best) = best.unwrap();
    assert!(!unstable.contains(&a_best));
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("sweep/sweep.json")).unwrap(),
    )
    .unwrap();
    let b = &json["best"]["j_res"];
    assert!((b["placement"][0].as_f64().unwrap() - a_best).abs() < 1e-12);
    assert!((b["value"].as_f64().unwrap() - j_best).abs() <= 1e-15 * j_best);

    common::sfm(dir.path())
        .args(["--quiet", "--study"])
        .arg(&study)
        .args([
            "--out",
            "opt",
            "optimize",
            "--criterion",
            "residual-vibration",
        ])
        .args([
            "--controller",
            "smc-pzt",
            "--pairs",
            "1",
            "--method",
            "grid",
        ])
        .args(["--step", "0.01"])
        .assert()
        .success();
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("opt/optimize.json")).unwrap(),
    )
    .unwrap();
    let hist = json["history"].as_array().unwrap();
    let failed: Vec<f64> = hist
        .iter()
        .filter(|h| h["error"].as_str().is_some_and(|e| e.contains("unstable")))
        .map(|h| h["placement"][0].as_f64().unwrap())
        .collect();
    assert!(failed.contains(&0.0), "the root was evaluated and rejected");
    let best = &json["best"];
    let m = &best["metrics"];
    let (a, v) = (
        best["placement"][0].as_f64().unwrap(),
        best["value"].as_f64().unwrap(),
    );
    println!(
        "optimize k_r = 3e4: best a = {a}, J_res {v:.4e}; {} rejected",
        failed.len()
    );
    assert!(m["loop_spectral_radius"].as_f64().unwrap() < 1.0);
    assert!(m["loop_spectral_radius_after_stop"].as_f64().unwrap() < 1.0);
    assert!(!failed.iter().any(|f| (f - a).abs() < 1e-12));
    // The refinement may only improve on the grid's best.
    assert!(v <= j_best * (1.0 + 1e-12));
}

/// A slow instability after the stop that the health check must catch: the composite gain
/// (designed for the free hub, docs/control.md, *Design models*) on one pair at
/// a = 0.076 m, whose span hardly bends mode 2 (g_q ≈ −2.9e-5 vs 2.5e-4 on mode 1), pumps
/// energy into mode 2 after the lock: radius ≈ 1 + 1.6e-6 per period. Independent
/// confirmation: over a 60 s run the energy grows between t = 20 s and 59 s
/// (by ≈ e^(2·1.6e-6·2000·39) ≈ 1.28), while at a = 0.082 m (radius < 1) it decays by
/// orders of magnitude.
#[test]
fn composite_spillover_after_stop_is_rejected_works() {
    let energy_at = |a: f64| {
        let mut s = braked_study();
        s.simulation.duration = 60.0;
        s.layout = Layout::new(vec![a]);
        let mut ws = EvalWorkspace::new();
        let plant = plant_model(&s, &s.layout, &mut ws.solver).unwrap();
        let mut h = TimeHistory::new(2000);
        let m = simulate_model(
            &s,
            &plant,
            ControllerKind::Composite,
            &mut ws.sim,
            Some(&mut h),
        )
        .unwrap();
        let ie = h.columns().iter().position(|c| c == "energy_j").unwrap();
        (m, h.row(20)[ie], h.row(59)[ie])
    };
    let (m, e20, e59) = energy_at(0.076);
    let after = m.loop_spectral_radius_after_stop.unwrap();
    println!("composite, a = 0.076: radius after {after:.9}, E(20 s) {e20:.4e}, E(59 s) {e59:.4e}");
    assert!(
        after > 1.0 + MARGINAL_RADIUS_TOL && after < 1.0 + 1e-5,
        "{after}"
    );
    assert!(check_loop(&m).is_err());
    let growth = e59 / e20;
    let predicted = after.powf(2.0 * 2000.0 * 39.0);
    assert!(growth > 1.05, "energy must grow: {growth}");
    // The energy at 20 s still holds a decaying mode-1 remainder: a loose match.
    assert!(
        (growth / predicted - 1.0).abs() < 0.2,
        "{growth} vs {predicted}"
    );
    let (m, e20, e59) = energy_at(0.082);
    println!(
        "composite, a = 0.082: radius after {:.9}, E(20 s) {e20:.4e}, E(59 s) {e59:.4e}",
        m.loop_spectral_radius_after_stop.unwrap()
    );
    check_loop(&m).unwrap();
    assert!(e59 < 1e-3 * e20);
}
