//! Black-box tests of `sfm-place optimize`: the files it writes, reproducible seeds, bad
//! flags (exit 2, nothing written), feasibility of every evaluated layout, and the
//! regression "SIGKILL in the middle of an optimisation, then `--resume`, gives the final
//! outputs of an uninterrupted run" (timing fields aside).

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::{scratch, sfm, study_file, tree};
use predicates::prelude::*;
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("read json")).expect("json")
}

/// optimize.json without its timing fields (`timing`, and `seconds`/`elapsed` per entry).
fn untimed(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("timing");
    for e in v["history"].as_array_mut().unwrap() {
        let e = e.as_object_mut().unwrap();
        e.remove("seconds");
        e.remove("elapsed");
    }
    v
}

fn placements(v: &Value) -> Vec<Vec<f64>> {
    v["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            e["placement"]
                .as_array()
                .unwrap()
                .iter()
                .map(|a| a.as_f64().unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn optimize_writes_files_works() {
    let dir = scratch();
    sfm(dir.path())
        .args(["--out", "out", "optimize", "--criterion", "max-freq"])
        .args(["--pairs", "2", "--method", "grid", "--step", "0.02"])
        .assert()
        .success()
        .stdout(predicate::str::contains("best layout"))
        .stdout(predicate::str::contains("max_freq"));
    let out = dir.path().join("out");
    assert_eq!(
        tree(&out),
        [
            "optimize.journal.csv",
            "optimize.json",
            "optimize.png",
            "optimize_map.png",
            "study.resolved.toml"
        ]
    );
    let v = json(&out.join("optimize.json"));
    // 20 mm grid: 19 positions 0 … 0.36 m, pairs ≥ 2 steps apart: C(18, 2) = 153 layouts,
    // the count of the sweep's grid (same enumeration).
    let grid =
        sfm_place::placement::Grid::new(&sfm_place::model::Arm::reference(), 0.02, 2, 0.0).unwrap();
    assert_eq!(grid.count(), 153);
    assert_eq!(v["counts"]["grid_points"], 153);
    assert_eq!(v["counts"]["per_start"][0], 153);
    assert_eq!(v["settings"]["method"], "grid");
    let n = v["history"].as_array().unwrap().len();
    assert_eq!(v["counts"]["evaluations"], n);
    // The best value is the best of the history, and it is the criterion's value (> 1:
    // pairs stiffen this beam); the best-so-far column never decreases (maximised).
    let best = v["best"]["value"].as_f64().unwrap();
    assert!(best > 1.0);
    let mut prev = f64::NEG_INFINITY;
    for e in v["history"].as_array().unwrap() {
        let b = e["best_so_far"].as_f64().unwrap();
        assert!(b >= prev);
        prev = b;
    }
    assert!((prev - best).abs() <= 1e-15 * best);
    assert_eq!(v["best"]["frequencies_hz"].as_array().unwrap().len(), 2);
    for f in ["optimize.png", "optimize_map.png"] {
        let png = std::fs::read(out.join(f)).unwrap();
        assert_eq!(&png[..4], b"\x89PNG", "{f}");
    }
    // Three pairs: no map.
    sfm(dir.path())
        .args([
            "-q",
            "--out",
            "three",
            "optimize",
            "--criterion",
            "max-freq",
        ])
        .args(["--pairs", "3", "--budget", "60", "--starts", "2"])
        .assert()
        .success()
        .stdout(predicate::str::is_empty());
    assert!(!dir.path().join("three/optimize_map.png").exists());
    assert!(dir.path().join("three/optimize.png").exists());
}

#[test]
fn optimize_closed_loop_metrics_works() {
    let dir = scratch();
    let study = study_file(
        dir.path(),
        "short.toml",
        "name = \"short\"\n[mesh]\nelements = 40\n[simulation]\nduration = 0.8\n",
    );
    sfm(dir.path())
        .args(["--study", study.to_str().unwrap(), "--out", "o", "optimize"])
        .args([
            "--criterion",
            "residual-vibration",
            "--pairs",
            "1",
            "--controller",
            "smc",
        ])
        .args(["--budget", "30", "--starts", "2", "--map-step", "0.04"])
        .assert()
        .success()
        .stdout(predicate::str::contains("loop spectral radius"))
        .stdout(predicate::str::contains("peak voltage"));
    let v = json(&dir.path().join("o/optimize.json"));
    let m = &v["best"]["metrics"];
    // The value is the run's J_res, and the table's metrics are those of that run.
    let j_res = m["j_res"].as_f64().unwrap();
    assert!((v["best"]["value"].as_f64().unwrap() - j_res).abs() <= 1e-15 * j_res);
    assert!(m["loop_spectral_radius"].as_f64().unwrap() < 1.0);
    assert_eq!(v["settings"]["controller"], "smc");
    assert_eq!(v["counts"]["map_points"], 10);
}

#[test]
fn optimize_seeds_reproduce_works() {
    let dir = scratch();
    let run = |out: &str, seed: &str| {
        sfm(dir.path())
            .args(["-q", "--out", out, "optimize", "--criterion", "max-freq"])
            .args([
                "--pairs",
                "2",
                "--method",
                "pso",
                "--seed",
                seed,
                "--map-step",
                "0",
            ])
            .assert()
            .success();
        json(&dir.path().join(out).join("optimize.json"))
    };
    let a = run("a", "3");
    let b = run("b", "3");
    let c = run("c", "4");
    assert_eq!(untimed(a.clone()), untimed(b));
    // Another seed takes another path to the same optimum (pairs touching at the root,
    // within the 0.1 mm placement resolution plus the swarm's polish: 1 mm).
    assert_ne!(placements(&a), placements(&c));
    for (x, y) in a["best"]["placement"]
        .as_array()
        .unwrap()
        .iter()
        .zip(c["best"]["placement"].as_array().unwrap())
    {
        assert!(
            (x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < 1e-3,
            "{a} {c}"
        );
    }
}

#[test]
fn optimize_bad_flags_captures_errors() {
    let dir = scratch();
    let bad: &[&[&str]] = &[
        &["--criterion", "max-freq", "--pairs", "0"],
        &["--criterion", "max-freq", "--pairs", "5"],
        &["--criterion", "max-freq", "--method", "foo"],
        &["--criterion", "fastest"],
        &["--criterion", "controllability"],
        &["--criterion", "max-freq", "--weights", "1,2,3"],
        &["--criterion", "max-freq", "--weights", "-1,2"],
        &["--criterion", "vibration-energy", "--weights", "1,1"],
        &[
            "--criterion",
            "max-freq",
            "--method",
            "grid",
            "--budget",
            "10",
        ],
        &["--criterion", "max-freq", "--step", "0"],
        &["--criterion", "max-freq", "--starts", "0"],
        &["--criterion", "max-freq", "--resolution", "-1"],
    ];
    for args in bad {
        sfm(dir.path())
            .args(["--out", "out", "optimize"])
            .args(*args)
            .assert()
            .code(2)
            .stderr(predicate::str::is_empty().not());
        assert!(!dir.path().join("out").exists(), "{args:?} wrote output");
    }
    // The message names the key.
    sfm(dir.path())
        .args(["--out", "out", "optimize", "--criterion", "controllability"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("damping.ratio"));
    // Resume against a journal of other settings: refused, exit 2.
    sfm(dir.path())
        .args(["-q", "--out", "r", "optimize", "--criterion", "max-freq"])
        .args(["--pairs", "1", "--budget", "20", "--starts", "1"])
        .assert()
        .success();
    sfm(dir.path())
        .args(["-q", "--out", "r", "optimize", "--criterion", "max-freq"])
        .args([
            "--pairs", "1", "--budget", "21", "--starts", "1", "--resume",
        ])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("other settings"));
}

#[test]
fn optimize_never_evaluates_infeasible_layouts_works() {
    // Three pairs with a gap on a damped study: every evaluated layout is ordered, on the
    // beam and keeps the gap.
    let dir = scratch();
    let study = study_file(
        dir.path(),
        "gap.toml",
        "name = \"gap\"\n[placement]\nmin_gap = 0.01\n[damping]\nratio = 0.01\n[mesh]\nelements = 40\n",
    );
    for (method, criterion) in [
        ("pso", "max-freq"),
        ("anneal", "controllability"),
        ("nelder-mead", "max-freq"),
    ] {
        sfm(dir.path())
            .args(["-q", "--study", study.to_str().unwrap(), "--out", method])
            .args(["optimize", "--criterion", criterion, "--pairs", "3"])
            .args(["--method", method, "--budget", "300"])
            .assert()
            .success();
        let v = json(&dir.path().join(method).join("optimize.json"));
        let tol = 1e-12;
        for a in placements(&v) {
            assert_eq!(a.len(), 3);
            assert!(a[0] >= -tol && a[2] <= 0.36 + tol, "{method}: {a:?}");
            assert!(
                a.windows(2).all(|w| w[1] - w[0] >= 0.05 - tol),
                "{method}: {a:?}"
            );
        }
        assert_eq!(v["counts"]["failed"], 0, "{method}");
    }
}

/// Regression: SIGKILL in the middle of an optimisation, then `--resume`, must give the
/// final outputs of an uninterrupted run; only the timing fields may differ.
#[test]
fn resume_after_sigkill_regression() {
    let dir = scratch();
    let study = study_file(
        dir.path(),
        "short.toml",
        "name = \"short\"\n[mesh]\nelements = 40\n[simulation]\nduration = 0.8\n",
    );
    let args = |out: &str| -> Vec<String> {
        [
            "-q",
            "--study",
            study.to_str().unwrap(),
            "--out",
            out,
            "optimize",
            "--criterion",
            "vibration-energy",
            "--controller",
            "smc",
            "--pairs",
            "2",
            "--method",
            "nelder-mead",
            "--budget",
            "240",
            "--map-step",
            "0.04",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    sfm(dir.path()).args(args("full")).assert().success();
    let full = json(&dir.path().join("full/optimize.json"));

    // Start the same run, kill it with SIGKILL once some evaluations are journalled.
    let journal = dir.path().join("cut/optimize.journal.csv");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_sfm-place"))
        .current_dir(dir.path())
        .args(args("cut"))
        .spawn()
        .unwrap();
    let t = Instant::now();
    let rows = || {
        std::fs::read_to_string(&journal)
            .map(|s| s.lines().count().saturating_sub(2))
            .unwrap_or(0)
    };
    while rows() < 15 && t.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let journalled = rows();
    let total = full["timing"]["evaluated"].as_u64().unwrap() as usize;
    assert!(
        journalled >= 15 && journalled < total,
        "killed after {journalled} of {total} evaluations"
    );
    assert!(!dir.path().join("cut/optimize.json").exists());

    let out = sfm(dir.path())
        .args(args("cut"))
        .arg("--resume")
        .assert()
        .success();
    drop(out);
    let resumed = json(&dir.path().join("cut/optimize.json"));
    assert_eq!(
        resumed["timing"]["journal_rows_loaded"].as_u64().unwrap() as usize,
        journalled
    );
    // Fewer evaluations than the full run (parallel starts may both compute a layout
    // they meet at the same moment, so the count is not exactly total − journalled).
    let evaluated = resumed["timing"]["evaluated"].as_u64().unwrap() as usize;
    assert!(
        evaluated + 10 <= total,
        "{evaluated} of {total} evaluated again"
    );
    assert_eq!(untimed(resumed), untimed(full));
    assert_eq!(
        std::fs::read(dir.path().join("cut/study.resolved.toml")).unwrap(),
        std::fs::read(dir.path().join("full/study.resolved.toml")).unwrap()
    );
}
