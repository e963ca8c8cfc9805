//! Black-box tests of `sfm-place sweep` and `sfm-place merge`: determinism across thread
//! counts, shards merged equal to the unsharded run, interrupted runs (SIGINT, SIGKILL)
//! resumed to the byte-identical CSV, the one-pair summary, bad flags (exit 2, no output).
//!
//! Grids and meshes are coarse so that each test takes about a second.

mod common;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{scratch, sfm, study_file, tree};
use predicates::prelude::*;

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The arguments of a quick two-pair sweep (10 mm grid, 40 elements: 561 layouts).
const QUICK: [&str; 7] = [
    "sweep",
    "--pairs",
    "2",
    "--step",
    "10mm",
    "--elements",
    "40",
];

#[test]
fn sweep_thread_count_invariant_works() {
    let dir = scratch();
    for (threads, out) in [("1", "t1"), ("2", "t2")] {
        sfm(dir.path())
            .env("RAYON_NUM_THREADS", threads)
            .args(["--out", out, "-q"])
            .args(QUICK)
            .args(["--criteria", "max-freq", "--chunk", "100"])
            .assert()
            .success()
            .stdout(predicate::str::is_empty());
    }
    let a = read(&dir.path().join("t1/sweep.csv"));
    let b = read(&dir.path().join("t2/sweep.csv"));
    assert_eq!(a, b, "sweep.csv differs between 1 and 2 threads");
    // C(37 − 3, 2) = 561 layouts (37 grid points, separation 4 steps).
    assert_eq!(a.lines().count(), 1 + 561);
    assert_eq!(
        a.lines().next().unwrap(),
        "a1_m,a2_m,f1_hz,f2_hz,max_freq,mac_f1,mac_f2,status"
    );
    assert_eq!(
        tree(&dir.path().join("t2")),
        [
            "study.resolved.toml",
            "sweep.csv",
            "sweep.json",
            "sweep_f1.png",
            "sweep_f2.png",
            "sweep_max_freq.png"
        ]
    );
    // The maps (drawn in parallel) and the summary: the same for 1 and 2 threads.
    for png in ["sweep_f1.png", "sweep_f2.png", "sweep_max_freq.png"] {
        let a = std::fs::read(dir.path().join("t1").join(png)).unwrap();
        let b = std::fs::read(dir.path().join("t2").join(png)).unwrap();
        assert!(a == b, "{png} differs between 1 and 2 threads");
    }
    let summary = |t: &str| {
        let mut v: serde_json::Value =
            serde_json::from_str(&read(&dir.path().join(t).join("sweep.json"))).unwrap();
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    assert_eq!(summary("t1"), summary("t2"));
    let json: serde_json::Value =
        serde_json::from_str(&read(&dir.path().join("t2/sweep.json"))).unwrap();
    assert_eq!(json["rows"], 561);
    assert_eq!(json["failed"], 0);
    // Two pairs: the best f1 has both pairs at the root end (the stiffest spot).
    let best = &json["best"]["f1_hz"]["placement"];
    assert!(best[0].as_f64().unwrap().abs() < 1e-12, "{best}");
}

#[test]
fn sweep_shards_merge_works() {
    let dir = scratch();
    sfm(dir.path())
        .args(["--out", "full", "-q"])
        .args(QUICK)
        .assert()
        .success();
    for k in ["1/2", "2/2"] {
        sfm(dir.path())
            .args(["--out", "shards", "-q"])
            .args(QUICK)
            .args(["--shard", k])
            .assert()
            .success();
    }
    // Shards write their own files and no plots.
    assert_eq!(
        tree(&dir.path().join("shards")),
        [
            "study.resolved.toml",
            "sweep.shard-1-of-2.csv",
            "sweep.shard-1-of-2.json",
            "sweep.shard-2-of-2.csv",
            "sweep.shard-2-of-2.json"
        ]
    );
    // Any order on the command line.
    sfm(dir.path())
        .args([
            "--out",
            "merged",
            "merge",
            "shards/sweep.shard-2-of-2.csv",
            "shards/sweep.shard-1-of-2.csv",
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains("merged 2 shards"))
        .stdout(predicate::str::contains("561 layouts"));
    assert_eq!(
        read(&dir.path().join("merged/sweep.csv")),
        read(&dir.path().join("full/sweep.csv"))
    );
    assert_eq!(
        read(&dir.path().join("merged/study.resolved.toml")),
        read(&dir.path().join("full/study.resolved.toml"))
    );
    assert!(dir.path().join("merged/sweep_f2.png").exists());
    let full: serde_json::Value =
        serde_json::from_str(&read(&dir.path().join("full/sweep.json"))).unwrap();
    let merged: serde_json::Value =
        serde_json::from_str(&read(&dir.path().join("merged/sweep.json"))).unwrap();
    assert_eq!(full["best"], merged["best"]);
    assert_eq!(full["mode_identity"], merged["mode_identity"]);
    // A missing shard is bad input and writes nothing.
    sfm(dir.path())
        .args(["--out", "partial", "merge", "shards/sweep.shard-1-of-2.csv"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("1 of 2 shards"));
    assert!(!dir.path().join("partial").exists());
}

#[test]
fn sweep_large_grid_keeps_digest_by_default_works() {
    // Three pairs at 1 mm: C(361 − 2·39, 3) = 3,737,581 layouts on the grid, above the
    // 1,000,000 of the full CSV; shard 1 of 100,000 evaluates the first 37 of them.
    let dir = scratch();
    let args = [
        "sweep",
        "--pairs",
        "3",
        "--step",
        "1mm",
        "--elements",
        "40",
        "--shard",
        "1/100000",
    ];
    for t in ["1", "2"] {
        sfm(dir.path())
            .env("RAYON_NUM_THREADS", t)
            .args(["--out", &format!("auto{t}"), "-q"])
            .args(args)
            .assert()
            .success()
            .stderr(predicate::str::contains(
                "3737581 layouts on the grid (more than 1000000): keeping the digest (--keep best:100)",
            ));
    }
    let stem = "sweep.shard-1-of-100000";
    assert_eq!(
        tree(&dir.path().join("auto1")),
        [
            "study.resolved.toml".to_string(),
            format!("{stem}.best.csv"),
            format!("{stem}.digest.json"),
            format!("{stem}.marginal.csv"),
        ]
    );
    // The digest does not depend on the thread count (timing aside).
    for f in ["best.csv", "marginal.csv"] {
        let name = format!("{stem}.{f}");
        assert_eq!(
            read(&dir.path().join("auto1").join(&name)),
            read(&dir.path().join("auto2").join(&name))
        );
    }
    let digest = |t: &str| {
        let p = dir.path().join(t).join(format!("{stem}.digest.json"));
        let mut v: serde_json::Value = serde_json::from_str(&read(&p)).unwrap();
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    let d = digest("auto1");
    assert_eq!(d, digest("auto2"));
    assert_eq!(
        (d["keep"].as_u64(), d["done"].as_u64()),
        (Some(100), Some(37))
    );
    // An explicit --keep all writes the full CSV of the slice, without the note.
    sfm(dir.path())
        .args(["--out", "all", "-q"])
        .args(args)
        .args(["--keep", "all"])
        .assert()
        .success()
        .stderr(predicate::str::contains("keeping the digest").not());
    let csv = read(&dir.path().join("all").join(format!("{stem}.csv")));
    assert_eq!(csv.lines().count(), 1 + 37);
}

/// A sweep slow enough to be stopped part-way (≈ 3 s: 721 one-pair layouts at 0.5 mm,
/// each a closed-loop run for the residual-vibration column), flushed every 8 layouts.
const SLOW: [&str; 9] = [
    "sweep",
    "--pairs",
    "1",
    "--step",
    "0.5mm",
    "--criteria",
    "residual-vibration",
    "--chunk",
    "8",
];

fn spawn_slow(dir: &Path, out: &str) -> Child {
    Command::new(env!("CARGO_BIN_EXE_sfm-place"))
        .current_dir(dir)
        .args(["--out", out])
        .args(SLOW)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn sfm-place")
}

/// Waits until `csv` has at least `rows` complete data rows; panics after 60 s.
fn wait_rows(csv: &Path, rows: usize, child: &mut Child) {
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_to_string(csv)
            .map(|t| t.matches('\n').count().saturating_sub(1))
            .unwrap_or(0);
        if n >= rows {
            return;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep ended before it could be interrupted"
        );
        assert!(t0.elapsed() < Duration::from_secs(60), "no rows after 60 s");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Interrupts a sweep with `signal` once it has written some rows, resumes it, and checks
/// the CSV against an uninterrupted run. Returns the rows saved at the interruption.
fn interrupt_and_resume(signal: &str) -> usize {
    let dir = scratch();
    let mut child = spawn_slow(dir.path(), "cut");
    let csv = dir.path().join("cut/sweep.csv");
    wait_rows(&csv, 16, &mut child);
    let pid = child.id().to_string();
    let killed = Command::new("kill")
        .args([signal, &pid])
        .status()
        .expect("run kill");
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let text = read(&csv);
    let saved = text.lines().count() - 1;
    assert!(saved < 721, "not interrupted: {saved} rows ({stderr})");
    if signal == "-INT" {
        // Clean stop: status 130, every row complete, how to resume printed.
        assert_eq!(out.status.code(), Some(130), "{stderr}");
        assert!(text.ends_with('\n'));
        assert!(stderr.contains("resume with:"), "{stderr}");
        assert!(stderr.contains("--resume"), "{stderr}");
        assert!(
            stderr.contains(&format!("interrupted: {saved} of 721 layouts")),
            "{stderr}"
        );
    } else {
        assert_eq!(out.status.code(), None, "killed by a signal");
    }
    assert!(!dir.path().join("cut/sweep.json").exists());

    sfm(dir.path())
        .args(["--out", "cut", "-q"])
        .args(SLOW)
        .arg("--resume")
        .assert()
        .success();
    sfm(dir.path())
        .args(["--out", "whole", "-q"])
        .args(SLOW)
        .assert()
        .success();
    assert_eq!(
        read(&dir.path().join("cut/sweep.csv")),
        read(&dir.path().join("whole/sweep.csv")),
        "resumed CSV differs from the uninterrupted one"
    );
    let json: serde_json::Value =
        serde_json::from_str(&read(&dir.path().join("cut/sweep.json"))).unwrap();
    assert_eq!(json["rows"], 721);
    assert_eq!(json["timing"]["resumed_rows"].as_u64(), Some(saved as u64));
    saved
}

#[test]
fn sweep_sigint_resume_works() {
    let saved = interrupt_and_resume("-INT");
    assert!(saved >= 16);
}

#[test]
fn sweep_sigkill_resume_works() {
    let saved = interrupt_and_resume("-KILL");
    assert!(saved >= 16);
}

#[test]
fn sweep_one_pair_summary_works() {
    let dir = scratch();
    sfm(dir.path())
        .args(["--out", "one", "sweep", "--pairs", "1", "--step", "0.01"])
        .args(["--elements", "40", "--criteria", "max-freq"])
        .assert()
        .success()
        .stdout(predicate::str::contains("37 layouts"))
        .stdout(predicate::str::contains("layouts/s"))
        .stdout(predicate::str::contains("best layout per column"))
        .stdout(predicate::str::contains("local maxima along a"))
        .stdout(predicate::str::contains("placement rule"))
        .stdout(predicate::str::contains("mode identity"));
    let out = dir.path().join("one");
    assert_eq!(
        tree(&out),
        [
            "study.resolved.toml",
            "sweep.csv",
            "sweep.json",
            "sweep.png"
        ]
    );
    let json: serde_json::Value = serde_json::from_str(&read(&out.join("sweep.json"))).unwrap();
    // One pair on the reference arm: f1 is largest with the pair at the root (a = 0), an
    // end point; the rule's first pair is there.
    let lm = json["local_maxima"]["f1_hz"].as_array().unwrap();
    assert!(lm[0].as_f64().unwrap().abs() < 1e-12, "{lm:?}");
    let rule = &json["placement_rule"];
    assert!(rule["f1_peak_m"].as_f64().unwrap().abs() < 1e-12, "{rule}");
    let a2 = rule["f2_interior_maximum_m"].as_f64().unwrap();
    assert!(a2 > 0.1 && a2 < 0.36, "{rule}");
    assert_eq!(rule["feasible"], true);
    let png = std::fs::read(out.join("sweep.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
}

#[test]
fn sweep_resume_other_study_captures_errors() {
    let dir = scratch();
    sfm(dir.path())
        .args(["--out", "r", "-q"])
        .args(QUICK)
        .assert()
        .success();
    let before = read(&dir.path().join("r/sweep.csv"));
    // Same header and candidates, other mesh: must not be mixed into the file.
    sfm(dir.path())
        .args(["--out", "r", "sweep", "--pairs", "2", "--step", "10mm"])
        .args(["--elements", "41", "--resume"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("`--resume`"));
    assert_eq!(read(&dir.path().join("r/sweep.csv")), before);
}

/// Runs `sweep` with `args`; expects exit 2, `needle` in the message and no output.
#[track_caller]
fn bad_sweep(args: &[&str], needle: &str) {
    let dir = scratch();
    let study = study_file(dir.path(), "s.toml", "name = \"undamped\"\n");
    let cmd = sfm(dir.path())
        .args(["--study", study.to_str().unwrap(), "--out", "out", "sweep"])
        .args(args)
        .assert()
        .code(2)
        .stderr(predicate::str::contains(needle));
    drop(cmd);
    assert_eq!(tree(dir.path()), ["s.toml"], "no output for {args:?}");
}

#[test]
fn sweep_bad_flags_captures_errors() {
    bad_sweep(&["--pairs", "0"], "`--pairs`");
    bad_sweep(&["--pairs", "-1"], "--pairs");
    bad_sweep(&["--pairs", "11"], "`--pairs`");
    bad_sweep(&["--pairs", "1", "--step", "-1"], "`--step`");
    bad_sweep(&["--pairs", "1", "--step", "0"], "`--step`");
    bad_sweep(&["--pairs", "1", "--step", "fine"], "--step");
    bad_sweep(&["--pairs", "1", "--shard", "3/2"], "--shard");
    bad_sweep(&["--pairs", "1", "--shard", "0/2"], "--shard");
    bad_sweep(
        &["--pairs", "1", "--criteria", "fastest"],
        "unknown criterion",
    );
    bad_sweep(
        &["--pairs", "1", "--criteria", "max-freq,controllability"],
        "`damping.ratio`",
    );
    bad_sweep(&["--pairs", "1", "--controller", "pid"], "--controller");
    bad_sweep(&["--pairs", "1", "--modes", "0"], "`--modes`");
    bad_sweep(&["--pairs", "1", "--elements", "0"], "`--elements`");
    bad_sweep(&["--pairs", "1", "--chunk", "0"], "`--chunk`");
    bad_sweep(&["--step", "1mm"], "--pairs");
    // Nothing to resume from is fine, a foreign file is not: covered by the engine tests.
}

#[test]
fn sweep_help_works() {
    let dir = scratch();
    sfm(dir.path())
        .args(["sweep", "--help"])
        .assert()
        .success()
        .stdout(predicate::str::contains("--criteria"))
        .stdout(predicate::str::contains("--shard"))
        .stdout(predicate::str::contains("merge"));
}
