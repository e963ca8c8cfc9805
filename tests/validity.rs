//! Physical validity of closed-loop runs and closed-loop failures confined to their
//! columns.
//!
//! - a too-fast move is flagged before any simulation, and the advised `t_end` clears it;
//! - a sweep whose every closed loop is unstable keeps its frequencies and `max_freq`,
//!   says why in `status` and `sweep.json`, and exits with status 3;
//! - a sweep whose best raw J_res is outside the limits ranks the best valid row instead;
//! - the strain formula `ε = (h/2) Σ φ_k'' q_k` against the static cantilever's root strain
//!   `F L (h/2) / (E I)`.

mod common;

use std::path::Path;

use sfm_place::config::{load_study, Overrides};
use sfm_place::fe::ModalSolver;
use sfm_place::model::{Boundary, ControllerKind, Layout, Study};
use sfm_place::workflow::{evaluate_checked, move_check, plant_model, EvalWorkspace};

fn study_from(path: &Path) -> Study {
    load_study(Some(path), &Overrides::default()).unwrap()
}

const FAST: &str = "name = \"fast\"\n[trajectory]\nt_end = 0.15\n";

/// The reference move in 0.15 s instead of its default time: `J_0 · (10√3/3) Δθ / t_e²` is above half
/// the torque limit. The advice (rounded up to 1 ms) is checked by rerunning the check
/// with it: the flag clears, and the rigid torque at the exact advised time is the
/// allowed fraction (1e-12, a few roundings).
#[test]
fn too_fast_move_is_flagged_and_advice_clears_it_works() {
    let dir = common::scratch();
    let study = study_from(&common::study_file(dir.path(), "fast.toml", FAST));
    let plant = plant_model(&study, &study.layout, &mut ModalSolver::new()).unwrap();
    let c = move_check(&study, &plant);
    let dtheta = (study.trajectory.theta_end - study.trajectory.theta0).abs();
    let hand = plant.j0 * 10.0 * 3f64.sqrt() / 3.0 * dtheta / (0.15 * 0.15);
    assert!((c.rigid_torque_nm - hand).abs() < 1e-12 * hand);
    assert!(!c.is_feasible(), "{c:?}");
    let w = c.warning().unwrap();
    let advised: f64 = w
        .split("to at least ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(advised > 0.15 && advised >= c.advised_t_end);
    let mut slower = study.clone();
    slower.trajectory.t_end = advised;
    assert!(move_check(&slower, &plant).is_feasible());
    slower.trajectory.t_end = c.advised_t_end;
    let at = move_check(&slower, &plant);
    assert!((at.fraction - study.limits.rigid_torque_fraction).abs() < 1e-12);

    // Black box: simulate writes the warning and the validity into simulation.json.
    common::sfm(dir.path())
        .args([
            "--quiet",
            "--study",
            "fast.toml",
            "--out",
            "sim",
            "simulate",
        ])
        .assert()
        .success();
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("sim/simulation.json")).unwrap(),
    )
    .unwrap();
    let warnings = json["warnings"].as_array().unwrap();
    assert!(warnings
        .iter()
        .any(|w| w.as_str().unwrap().contains("lengthen trajectory.t_end")));
    assert!(json["validity"]["checks"].as_array().unwrap().len() >= 5);
}

const HOT: &str = "name = \"hot\"\n[control.pzt]\nrate_gain = 1e6\n";

/// Every closed loop unstable (a rate gain far too high): the frequencies and max_freq
/// stay, status names the unstable loop, sweep.json says none is valid, exit status 3.
#[test]
fn unstable_closed_loop_keeps_frequencies_and_exits_3_works() {
    let dir = common::scratch();
    common::study_file(dir.path(), "hot.toml", HOT);
    let out = common::sfm(dir.path())
        .args(["--quiet", "--study", "hot.toml", "--out", "sw", "sweep"])
        .args(["--pairs", "1", "--step", "0.05"])
        .args(["--criteria", "max-freq,residual-vibration"])
        .args(["--controller", "smc-pzt"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("no valid closed-loop run"), "{stderr}");
    let text = std::fs::read_to_string(dir.path().join("sw/sweep.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|c| *c == n).unwrap();
    let (f1, mf, jr) = (col("f1_hz"), col("max_freq"), col("j_res"));
    let mut unstable = 0;
    for l in lines {
        let f: Vec<&str> = l.splitn(header.len(), ',').collect();
        assert!(f[f1].parse::<f64>().unwrap() > 0.0, "{l}");
        assert!(f[mf].parse::<f64>().unwrap() > 0.0, "{l}");
        let status = f[header.len() - 1];
        assert!(status.starts_with("closed loop failed") || status.starts_with("invalid"));
        if status.contains("unstable") {
            unstable += 1;
            assert!(f[jr].is_empty(), "{l}");
        }
    }
    assert!(unstable >= 1);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sw/sweep.json")).unwrap())
            .unwrap();
    assert_eq!(json["closed_loop"]["none_valid"], true);
    assert!(json["best"]["max_freq"]["value"].as_f64().unwrap() > 1.0);
    assert!(json["best"].get("j_res").is_none());
}

/// A sweep whose best raw J_res is outside the limits: the patch-strain limit is set just
/// below that row's peak patch strain (computed here through the library), so sweep.json's
/// best J_res must be the minimum over the rows the library finds valid, never the raw
/// best.
#[test]
fn invalid_best_is_not_ranked_works() {
    let dir = common::scratch();
    let base = "name = \"ranked\"\n";
    let study = study_from(&common::study_file(dir.path(), "base.toml", base));
    let mut ws = EvalWorkspace::new();
    let starts: Vec<f64> = (0..8).map(|i| 0.05 * i as f64).collect();
    let runs: Vec<(f64, f64, f64)> = starts
        .iter()
        .filter_map(|&a| {
            let (m, v) =
                evaluate_checked(&study, &Layout::new(vec![a]), ControllerKind::Smc, &mut ws)
                    .ok()?;
            let strain = v
                .checks
                .iter()
                .find(|c| c.name == "patch surface strain")
                .unwrap()
                .value;
            Some((a, m.j_res, strain))
        })
        .collect();
    let raw = runs
        .iter()
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .copied()
        .unwrap();
    let limit_ue = 0.999 * raw.2;
    let valid_best = runs
        .iter()
        .filter(|r| r.2 <= limit_ue)
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .copied()
        .expect("some row below the limit");
    let text = format!("{base}[limits]\npatch_strain = {:e}\n", limit_ue * 1e-6);
    common::study_file(dir.path(), "ranked.toml", &text);
    common::sfm(dir.path())
        .args(["--quiet", "--study", "ranked.toml", "--out", "sw", "sweep"])
        .args(["--pairs", "1", "--step", "0.05"])
        .args(["--criteria", "residual-vibration", "--controller", "smc"])
        .assert()
        .success();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sw/sweep.json")).unwrap())
            .unwrap();
    let best = &json["best"]["j_res"];
    let a = best["placement"][0].as_f64().unwrap();
    println!("raw best {raw:?}, valid best {valid_best:?}, sweep best a = {a}");
    assert!((a - raw.0).abs() > 1e-9, "the invalid raw best was ranked");
    assert!((a - valid_best.0).abs() < 1e-9);
    assert!(json["closed_loop"]["invalid"].as_u64().unwrap() >= 1);
    let csv = std::fs::read_to_string(dir.path().join("sw/sweep.csv")).unwrap();
    assert!(csv.contains("invalid: patch surface strain"));
}

/// Static tip load F on the bare clamped beam: the modal solution `q_k = φ_k(L) F / ω_k²`
/// (mass-normalised modes) gives the root strain `(h/2) Σ φ_k''(0) q_k`, which must equal
/// `F L (h/2) / (E I)`. With all 30 modes of a 15-element mesh the modal sum is the FE
/// static solution, and cubic elements represent the linear bending moment of a tip load
/// exactly, so only round-off remains (tolerance 1e-6 relative).
#[test]
fn strain_formula_matches_static_cantilever_works() {
    let study = Study::default();
    let arm = &study.arm;
    let modes = ModalSolver::new()
        .solve(arm, &Layout::bare(), Boundary::Clamped, 15, 30)
        .unwrap();
    let (l, h, e) = (arm.beam.length, arm.beam.thickness, arm.beam.youngs_modulus);
    let i = arm.beam.width * h.powi(3) / 12.0;
    let f = 1.0;
    // A static load needs no tip mass: the projection below uses the clamped beam's own
    // modes, whose mass matrix includes the tip mass, which does not matter statically.
    let mut eps = 0.0;
    let hz = modes.frequencies_hz();
    for (k, f_hz) in hz.iter().enumerate() {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let q = modes.shape_at(k, l).w * f / (w * w);
        eps += 0.5 * h * modes.shape_at(k, 0.0).curvature * q;
    }
    let exact = f * l * 0.5 * h / (e * i);
    println!("root strain {eps:e} vs {exact:e}");
    assert!((eps - exact).abs() < 1e-6 * exact);
}

/// The heavy steel arm of `studies/steel-long.toml` with the default move (1 rad in
/// 0.5 s instead of 1.5 s): its rigid torque is 103 % of the torque limit (flagged, the
/// advice is t_end ≥ 0.718 s), and every run is outside the limits (peak tracking error).
const HEAVY: &str = "name = \"heavy\"\n[beam]\nlength = 0.8\nwidth = 0.035\nthickness = 0.003\n\
density = 7850.0\nyoungs_modulus = 200e9\n[hub]\ninertia = 5e-3\n[tip]\nmass = 0.1\n\
[placement]\npairs = [0.0, 0.4]\n[modes]\ncount = 3\n[simulation]\nduration = 4.0\n";

/// `optimize` on a closed-loop criterion with no valid candidate: exit status 3 like the
/// sweep, the summary names the `limits.*` keys and the advice, and optimize.json says
/// so (`closed_loop.none_valid`, no `best`, every evaluation in the history with its
/// reason). The same search with the slower move of `steel-long` ranks a best layout.
#[test]
fn optimize_without_valid_closed_loop_exits_3_works() {
    let dir = common::scratch();
    common::study_file(dir.path(), "heavy.toml", HEAVY);
    let search = |out: &str, extra: &[&str]| {
        common::sfm(dir.path())
            .args(["--quiet", "--study", "heavy.toml", "--out", out, "optimize"])
            .args(["--criterion", "residual-vibration", "--pairs", "1"])
            .args(["--starts", "1", "--budget", "6", "--map-step", "0"])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = search("o", &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stderr}");
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("no valid closed-loop run among"),
        "{stderr}"
    );
    assert!(stderr.contains("(limits.max_peak_error)"), "{stderr}");
    assert!(stderr.contains("`trajectory.t_end`"), "{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("o/optimize.json")).unwrap())
            .unwrap();
    assert!(json.get("best").is_none());
    let c = &json["closed_loop"];
    assert_eq!(c["none_valid"], true);
    assert_eq!(c["valid"], 0);
    let n = json["counts"]["evaluations"].as_u64().unwrap();
    assert_eq!(
        c["invalid"].as_u64().unwrap() + c["failed"].as_u64().unwrap(),
        n
    );
    assert!(c["first_problem"]
        .as_str()
        .unwrap()
        .starts_with("invalid: "));
    assert!(json["advice"]
        .as_str()
        .unwrap()
        .contains("limits.max_peak_error"));
    let history = json["history"].as_array().unwrap();
    assert_eq!(history.len() as u64, n);
    assert!(history
        .iter()
        .all(|h| h["value"].is_null() && h["error"].as_str().unwrap().contains("invalid: ")));
    assert!(dir.path().join("o/study.resolved.toml").is_file());

    // The advised change (a slower move) makes the same search rank a valid best.
    std::fs::write(
        dir.path().join("heavy.toml"),
        format!("{HEAVY}[trajectory]\nt_end = 1.5\n"),
    )
    .unwrap();
    let out = search("slow", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("slow/optimize.json")).unwrap(),
    )
    .unwrap();
    assert!(json["best"]["value"].as_f64().unwrap() > 0.0);
    assert_eq!(json["closed_loop"]["none_valid"], false);
}

/// The design-time check on an unstable smc-pzt design (rate gain 1e6 V s/rad): its
/// sampled-loop radius is ≥ 1, and the rate gain it advises gives, in a fresh run, a
/// stable loop (the run's own loop radius, computed by the simulator, below 1). The
/// sweep prints the advice before its rows.
#[test]
fn design_check_advice_makes_the_loop_stable_works() {
    use sfm_place::sim::{check_loop, design_check, loop_radius};
    let dir = common::scratch();
    let study = study_from(&common::study_file(dir.path(), "hot.toml", HOT));
    let check = design_check(&study, &study.layout, ControllerKind::SmcPzt).unwrap();
    assert!(!check.is_stable(), "{check:?}");
    let w = check.warning().unwrap();
    println!("{w}");
    let (key, r) = check
        .fixes
        .iter()
        .find(|(k, _)| k.starts_with("control.pzt.rate_gain = "))
        .expect("a rate gain that stabilises");
    assert!(*r < 1.0 && w.contains(key.as_str()));
    let gain: f64 = key.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(gain < study.control.pzt.rate_gain);
    let mut fixed = study.clone();
    fixed.control.pzt.rate_gain = gain;
    let mut solver = ModalSolver::new();
    let again = loop_radius(&fixed, &fixed.layout, ControllerKind::SmcPzt, &mut solver).unwrap();
    assert!((again - r).abs() < 1e-12, "{again} vs {r}");
    let (m, _) = evaluate_checked(
        &fixed,
        &fixed.layout,
        ControllerKind::SmcPzt,
        &mut EvalWorkspace::new(),
    )
    .unwrap();
    assert!(check_loop(&m).is_ok(), "{}", m.loop_spectral_radius);
    // The reference design is stable and gets no advice.
    let reference = Study::default();
    let ok = design_check(&reference, &reference.layout, ControllerKind::Composite).unwrap();
    assert!(ok.is_stable() && ok.warning().is_none() && ok.fixes.is_empty());

    let out = common::sfm(dir.path())
        .args(["--quiet", "--study", "hot.toml", "--out", "sw", "sweep"])
        .args([
            "--pairs",
            "1",
            "--step",
            "0.1",
            "--criteria",
            "residual-vibration",
        ])
        .args(["--controller", "smc-pzt"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("smc-pzt design's sampled loop is unstable")
            && stderr.contains(key.as_str()),
        "{stderr}"
    );
}

/// `study --quick` with limits no run can meet (a peak tracking error of 1 nrad): the
/// study carries on with every stage that does not need a valid closed loop — modes, the
/// frequency sweeps, the Pareto set of max_freq and controllability, the frequency
/// optimisers, the frequency side of the sensitivity — states in report.md and
/// summary.json which stages could not rank and why, lists the rejected candidates, and
/// exits with status 3. With three modes, the report covers every one of them.
#[test]
fn study_without_valid_closed_loop_carries_on_works() {
    let dir = common::scratch();
    common::study_file(
        dir.path(),
        "strict.toml",
        "name = \"strict\"\n[modes]\ncount = 3\n[limits]\nmax_peak_error = 1e-9\n",
    );
    let out = common::sfm(dir.path())
        .args([
            "--quiet",
            "--study",
            "strict.toml",
            "--out",
            "st",
            "study",
            "--quick",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stderr}");
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("limits.max_peak_error"), "{stderr}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("st/summary.json")).unwrap())
            .unwrap();
    // What could run, ran.
    assert!(s["two_pair"]["best"]["max_freq"]["value"].as_f64().unwrap() > 1.0);
    assert!(s["tradeoff"].is_null());
    let front = &s["pareto"][0];
    assert_eq!(front["objectives"][1][0], "controllability");
    assert!(!front["layouts"].as_array().unwrap().is_empty());
    let optimised: Vec<&str> = s["optimise"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["criterion"].as_str().unwrap())
        .collect();
    assert_eq!(optimised, ["max-freq", "controllability"]);
    let sens = s["sensitivity"].as_array().unwrap();
    assert!(sens.len() > 1);
    assert!(sens
        .iter()
        .all(|r| r["max_freq_best"]["value"].as_f64().unwrap() > 1.0 && r["j_vib_best"].is_null()));
    // What could not rank, and why.
    let stages: Vec<&str> = s["not_ranked"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["stage"].as_str().unwrap())
        .collect();
    for want in [
        "two-pair sweep: J_vib, J_res",
        "optimisers: vibration-energy",
        "optimisers: residual-vibration",
        "closed-loop runs: composite",
        "sensitivity: J_vib",
    ] {
        assert!(stages.contains(&want), "{want} not in {stages:?}");
    }
    for n in s["not_ranked"].as_array().unwrap() {
        assert!(!n["advice"].as_str().unwrap().is_empty(), "{n}");
    }
    let rejected = s["rejected"].as_array().unwrap();
    let two = rejected
        .iter()
        .find(|r| r["stage"] == "two-pair sweep")
        .unwrap();
    assert_eq!(two["rejected"], two["of"]);
    assert!(two["examples"][0][1]
        .as_str()
        .unwrap()
        .contains("(limits.max_peak_error)"));
    for run in s["closed_loop"].as_array().unwrap() {
        assert!(
            run["rejected"].as_str().unwrap().starts_with("invalid: "),
            "{run}"
        );
    }
    let report = std::fs::read_to_string(dir.path().join("st/report.md")).unwrap();
    assert!(report.contains("## Stages that could not rank"));
    assert!(report.contains("## Rejected candidates"));
    assert!(report.contains("limits.max_peak_error"));
    assert!(report.contains("f3 (Hz)") && report.contains("sweep-2pair/sweep_f3.png"));
    assert!(dir.path().join("st/report.html").is_file());
}
