//! Black-box tests of `sfm-place simulate` (docs/simulation.md, *Scenario*; docs/formats.md,
//! *Simulation files*): the files written and their columns, the CSV checked against
//! independent values (the quintic of docs/simulation.md, *Desired motion*,
//! e = θ_d − θ, τ = τ_s + τ_f, w_L = Σ φ_k(L) q_k with the shapes of `modes`,
//! ε = 1/ω_1 from `modes.csv`), `--compare`, energy conservation of the free arm, the
//! warning on an unstable sampled loop, and bad flags (exit 2 naming the key, no output).
//!
//! Meshes are coarse (40 elements) and runs short so that each test takes well under a
//! second in release.

mod common;

use std::path::Path;

use common::{read_csv, scratch, sfm, study_file, tree};
use predicates::prelude::*;

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&read(p)).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// The files `simulate` writes (docs/formats.md, *Simulation files*; sorted), with
/// `simulation_compare.csv` under `--compare`.
fn simulate_files(compare: bool) -> Vec<&'static str> {
    let mut files = vec!["simulation.csv", "simulation.json", "simulation.png"];
    if compare {
        files.push("simulation_compare.csv");
    }
    files.push("study.resolved.toml");
    files
}

/// `simulation.csv` header (docs/formats.md, *Time history*) for p pairs and n modes.
fn spec_header(p: usize, n: usize) -> Vec<String> {
    let mut h: Vec<String> = [
        "t_s",
        "theta_d_rad",
        "theta_rad",
        "theta_tip_rad",
        "error_rad",
        "s",
        "psi",
        "tau_nm",
        "tau_s_nm",
        "tau_f_nm",
    ]
    .map(String::from)
    .to_vec();
    h.extend((1..=p).map(|i| format!("u{i}_v")));
    h.extend((1..=n).map(|k| format!("q{k}")));
    h.push("w_tip_m".into());
    h.push("energy_j".into());
    h
}

/// The quintic of docs/simulation.md, *Desired motion*, with the reference values θ_0 = 0,
/// θ_e = 1 rad, t_e = 0.5 s.
fn quintic(t: f64) -> f64 {
    let s = (t / 0.5).min(1.0);
    10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5)
}

const METRIC_KEYS: [&str; 14] = [
    "j_vib",
    "j_res",
    "j_qs",
    "rms_error_rad",
    "max_error_rad",
    "final_error_rad",
    "residual_tip_m",
    "settling_time_s",
    "rms_tip_m",
    "peak_torque_nm",
    "peak_voltage_v",
    "control_energy_v2s",
    "saturation_fraction",
    "chatter_fraction",
];

#[test]
fn simulate_files_and_columns_work() {
    let dir = scratch();
    sfm(dir.path())
        .args(["--out", "r", "-q", "simulate", "--duration", "1"])
        .args(["--elements", "40", "--preset", "bryson"])
        .assert()
        .success()
        .stdout(predicate::str::is_empty());
    let out = dir.path().join("r");
    assert_eq!(tree(&out), simulate_files(false));
    let (h, rows) = read_csv(&out.join("simulation.csv"));
    assert_eq!(h, spec_header(2, 2));
    // 1 s at 2 kHz: 2000 samples, all recorded, plus the final state at T.
    assert_eq!(rows.len(), 2001);
    let (it, itd, ith, ie) = (0, 1, 2, 4);
    let (itau, its, itf) = (7, 8, 9);
    for (k, r) in rows.iter().enumerate() {
        let t = r[it];
        assert!((t - k as f64 * 5e-4).abs() < 1e-12, "row {k}: t = {t}");
        assert!((r[itd] - quintic(t)).abs() < 1e-12, "θ_d at t = {t}");
        assert!((r[ie] - (r[itd] - r[ith])).abs() < 1e-12, "e at t = {t}");
        // Far from the 5 N m limit: the applied torque is the unsaturated sum.
        assert!(
            (r[itau] - (r[its] + r[itf])).abs() < 1e-12 * (1.0 + r[its].abs()),
            "τ ≠ τ_s + τ_f at t = {t}"
        );
        assert!(r[h.len() - 1] >= 0.0, "negative energy at t = {t}");
    }
    let v = json(&out.join("simulation.json"));
    for key in [
        "epsilon",
        "kappa",
        "g_q",
        "g_theta",
        "a_f",
        "b_f",
        "lqr",
        "control_rate_hz",
        "q",
        "r",
        "k_f",
        "riccati_residual",
        "loop_spectral_radius",
    ] {
        assert!(!v[key].is_null(), "simulation.json lacks {key}");
    }
    for key in METRIC_KEYS {
        assert!(v["metrics"][key].is_number(), "metrics lack {key}");
    }
    // Â, B̂ of two modes: 4×4 and 4×3 (τ_f and two pairs); K_f 3×4; g_q 2×2.
    assert_eq!(v["a_f"].as_array().unwrap().len(), 4);
    assert_eq!(v["b_f"][0].as_array().unwrap().len(), 3);
    assert_eq!(v["k_f"].as_array().unwrap().len(), 3);
    assert_eq!(v["k_f"][0].as_array().unwrap().len(), 4);
    assert_eq!(v["g_q"].as_array().unwrap().len(), 2);
    assert!(v["riccati_residual"].as_f64().unwrap() < 1e-9);
    let m = &v["metrics"];
    let rho = v["loop_spectral_radius"].as_f64().unwrap();
    assert!(rho > 0.0 && rho < 1.0, "loop spectral radius {rho}");
    // Every sample recorded and τ held over each period: the peak equals the CSV's.
    let peak = rows.iter().map(|r| r[itau].abs()).fold(0.0, f64::max);
    let peak_json = m["peak_torque_nm"].as_f64().unwrap();
    assert!(
        (peak_json - peak).abs() < 1e-9 * peak,
        "{peak_json} vs {peak}"
    );
    let last = rows.last().unwrap();
    let final_json = m["final_error_rad"].as_f64().unwrap();
    assert!((final_json - last[ie].abs()).abs() < 1e-12);
    assert!(final_json < 1e-3, "composite does not track: {final_json}");
    // The max error over the sub-steps is at least the sampled one.
    let max_e = rows.iter().map(|r| r[ie].abs()).fold(0.0, f64::max);
    assert!(m["max_error_rad"].as_f64().unwrap() >= max_e * (1.0 - 1e-12));

    // Cross-check with `modes` on the same mesh: ε = 1/ω_1 and w_L = Σ φ_k(L) q_k.
    sfm(dir.path())
        .args(["--out", "m", "-q", "modes", "--elements", "40"])
        .assert()
        .success();
    let (_, freqs) = read_csv(&dir.path().join("m/modes.csv"));
    let eps = 1.0 / (2.0 * std::f64::consts::PI * freqs[0][1]);
    let eps_json = v["epsilon"].as_f64().unwrap();
    assert!((eps_json - eps).abs() < 1e-9 * eps, "ε {eps_json} vs {eps}");
    let (sh, shapes) = read_csv(&dir.path().join("m/mode_shapes.csv"));
    let tip = shapes.last().unwrap();
    assert!((tip[0] - 0.4).abs() < 1e-12);
    let (phi1, phi2) = (tip[col(&sh, "w1")], tip[col(&sh, "w2")]);
    let (iq1, iq2, iw) = (col(&h, "q1"), col(&h, "q2"), col(&h, "w_tip_m"));
    let wmax = rows.iter().map(|r| r[iw].abs()).fold(0.0, f64::max);
    assert!(wmax > 1e-3, "the brisk move deflects the tip by mm: {wmax}");
    for r in &rows {
        let w = phi1 * r[iq1] + phi2 * r[iq2];
        assert!((r[iw] - w).abs() < 1e-9 * wmax, "w_L {} vs {w}", r[iw]);
    }
}

#[test]
fn simulate_compare_works() {
    let dir = scratch();
    let assert = sfm(dir.path())
        .args(["--out", "r", "simulate", "--controller", "smc"])
        .args(["--compare", "composite", "--preset", "bryson"])
        .args(["--elements", "40", "--duration", "1"])
        .assert()
        .success()
        .stdout(predicate::str::contains("ratio"))
        .stdout(predicate::str::contains("loop spectral radius"))
        .stdout(predicate::str::contains(
            "composite: preset bryson, fast design decoupled",
        ));
    let stdout = String::from_utf8(assert.get_output().stdout.clone()).unwrap();
    let header = stdout
        .lines()
        .find(|l| l.starts_with("metric"))
        .expect("table header");
    assert!(
        header.contains("smc") && header.contains("composite"),
        "{header}"
    );
    let out = dir.path().join("r");
    assert_eq!(tree(&out), simulate_files(true));
    let (h, smc) = read_csv(&out.join("simulation.csv"));
    let (h2, comp) = read_csv(&out.join("simulation_compare.csv"));
    assert_eq!(h, h2);
    assert_eq!(smc.len(), comp.len());
    let (u1, u2, tf) = (col(&h, "u1_v"), col(&h, "u2_v"), col(&h, "tau_f_nm"));
    // smc: the slow torque only, no voltages.
    for r in &smc {
        assert!(r[u1] == 0.0 && r[u2] == 0.0 && r[tf] == 0.0, "{r:?}");
    }
    // Bryson composite: the pairs do real work (tens of volts), within the 200 V limit.
    let peak = comp
        .iter()
        .map(|r| r[u1].abs().max(r[u2].abs()))
        .fold(0.0, f64::max);
    assert!((10.0..=200.0).contains(&peak), "peak voltage {peak}");
    let v = json(&out.join("simulation.json"));
    assert_eq!(v["controller"], "smc");
    assert_eq!(v["compare"]["controller"], "composite");
    let pv = v["compare"]["metrics"]["peak_voltage_v"].as_f64().unwrap();
    assert!(pv >= peak * (1.0 - 1e-12), "{pv} < {peak}");
    assert_eq!(v["metrics"]["peak_voltage_v"].as_f64().unwrap(), 0.0);
    // The design is reported although the main run is smc.
    assert_eq!(v["preset"], "bryson");
}

/// Issue 4 "Must show": `--controller none`, ζ = 0, q(0) = [0.001, 0], θ'(0) = 0.5 rad/s:
/// the energy column drifts by less than 1e-6 relative over 3 s at the default step.
#[test]
fn simulate_free_arm_conserves_energy_works() {
    let dir = scratch();
    let study = study_file(
        dir.path(),
        "free.toml",
        "name = \"free\"\n[damping]\nratio = 0.0\n[simulation]\nduration = 3.0\n\
         initial_q = [0.001, 0.0]\ninitial_rate = 0.5\n",
    );
    sfm(dir.path())
        .arg("--study")
        .arg(&study)
        .args(["-q", "simulate", "--controller", "none", "--elements", "40"])
        .assert()
        .success();
    let (h, rows) = read_csv(&dir.path().join("results/free/simulation.csv"));
    let ie = col(&h, "energy_j");
    let e0 = rows[0][ie];
    // ½ J θ'² alone is about 3e-5 J; the modal energy adds to it.
    assert!(e0 > 1e-5, "E(0) = {e0}");
    let drift = rows
        .iter()
        .map(|r| (r[ie] - e0).abs() / e0)
        .fold(0.0, f64::max);
    assert!(drift < 1e-6, "relative energy drift {drift}");
    assert!((rows.last().unwrap()[0] - 3.0).abs() < 1e-12);
    // The arm turns: θ grows by about 0.5 rad/s × 3 s (the beam's vibration around it).
    let th = rows.last().unwrap()[col(&h, "theta_rad")];
    assert!((th - 1.5).abs() < 0.2, "θ(3 s) = {th}");
}

/// docs/simulation.md, *Reference figures with the brake*: k_r = 3e4 makes the sampled loop
/// of smc-pzt unstable before the stop; the command warns and reports the spectral radius.
#[test]
fn simulate_unstable_loop_warns_works() {
    let dir = scratch();
    sfm(dir.path())
        .args(["--out", "r", "simulate", "--controller", "smc-pzt"])
        .args([
            "--rate-gain",
            "30000",
            "--elements",
            "40",
            "--duration",
            "1",
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains(
            "warning: smc-pzt: loop spectral radius",
        ));
    let v = json(&dir.path().join("r/simulation.json"));
    let rho = v["loop_spectral_radius"].as_f64().unwrap();
    assert!(rho > 1.0, "{rho}");
    // Two warnings: the unstable loop, and the run outside the physical limits (the
    // amplifiers sit at U_max in most samples, far above limits.max_voltage_saturation).
    let warnings = v["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 2, "{warnings:?}");
    let has = |s: &str| warnings.iter().any(|w| w.as_str().unwrap().contains(s));
    assert!(has("loop spectral radius"), "{warnings:?}");
    assert!(has("voltage saturation"), "{warnings:?}");
    assert_eq!(v["validity"]["valid"], false);
    assert!(v["k_f"].is_null(), "no fast design for smc-pzt");
}

#[test]
fn simulate_help_works() {
    let dir = scratch();
    sfm(dir.path())
        .args(["simulate", "--help"])
        .assert()
        .success()
        .stdout(predicate::str::contains("Examples:"))
        .stdout(predicate::str::contains("--compare smc"))
        .stdout(predicate::str::contains("--plant-modes"));
    assert!(tree(dir.path()).is_empty());
}

#[test]
fn simulate_bad_input_captures_errors() {
    let dir = scratch();
    let unknown = study_file(
        dir.path(),
        "u.toml",
        "[control.lqr]\npresett = \"bryson\"\n",
    );
    // q is used (and checked) by the paper preset only; Bryson's rule is the default.
    let short_q = study_file(
        dir.path(),
        "q.toml",
        "[control.lqr]\npreset = \"paper\"\nq = [1.0, 2.0]\n",
    );
    let u = unknown.display().to_string();
    let q = short_q.display().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["simulate", "--controller", "foo"], "--controller"),
        (vec!["simulate", "--compare", "lqr"], "--compare"),
        (vec!["simulate", "--preset", "x"], "--preset"),
        (vec!["simulate", "--fast-design", "x"], "--fast-design"),
        (vec!["simulate", "--plant-modes", "1"], "--plant-modes"),
        (vec!["simulate", "--plant-modes", "-3"], "--plant-modes"),
        (vec!["simulate", "--placement", "0.5"], "--placement"),
        (vec!["simulate", "--placement", "0.0,0.02"], "--placement"),
        (vec!["simulate", "--placement", "0.0,abc"], "--placement"),
        (vec!["simulate", "--duration", "0"], "--duration"),
        (vec!["simulate", "--rate-gain", "nan"], "--rate-gain"),
        (vec!["--study", &u, "simulate"], "presett"),
        (vec!["--study", &q, "simulate"], "control.lqr.q"),
    ];
    for (args, key) in cases {
        sfm(dir.path())
            .args(["--out", "r"])
            .args(&args)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(key));
        assert!(
            !dir.path().join("r").exists(),
            "{args:?} left an output folder"
        );
    }
}
