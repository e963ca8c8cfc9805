//! Black-box regression tests of the `sfm-place` binary on arms unlike the reference,
//! written as studies with only the keys that differ.

mod common;

use common::{scratch, sfm, study_file};
use predicates::prelude::*;

const STEEL_3: &str = "\
[beam]\nlength = 0.8\nwidth = 0.04\nthickness = 0.003\ndensity = 7850.0\nyoungs_modulus = 200e9\n\
[hub]\ninertia = 2e-3\nradius = 0.03\n[tip]\nmass = 0.1\n[modes]\ncount = 3\n";

const ALU_SHORT: &str = "[beam]\nlength = 0.2\ndensity = 2700.0\nyoungs_modulus = 70e9\n";

#[test]
fn modes_count_3_runs_modes_and_sweep_works() {
    let dir = scratch();
    study_file(dir.path(), "steel.toml", STEEL_3);
    sfm(dir.path())
        .args(["--study", "steel.toml", "--out", "m", "-q", "modes"])
        .assert()
        .success();
    sfm(dir.path())
        .args([
            "--study",
            "steel.toml",
            "--out",
            "s",
            "-q",
            "sweep",
            "--pairs",
            "1",
        ])
        .args(["--step", "50mm", "--criteria", "max-freq"])
        .assert()
        .success();
}

#[test]
fn short_beam_sweeps_and_names_placement_captures_errors() {
    let dir = scratch();
    study_file(dir.path(), "short.toml", ALU_SHORT);
    sfm(dir.path())
        .args([
            "--study",
            "short.toml",
            "--out",
            "s",
            "-q",
            "sweep",
            "--pairs",
            "1",
        ])
        .args(["--step", "20mm", "--criteria", "max-freq"])
        .assert()
        .success();
    sfm(dir.path())
        .args(["--study", "short.toml", "--out", "o", "-q", "optimize"])
        .args(["--criterion", "max-freq", "--pairs", "2", "--starts", "1"])
        .args(["--budget", "12", "--map-step", "0"])
        .assert()
        .success();
    sfm(dir.path())
        .args(["--study", "short.toml", "--out", "m", "modes"])
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("`placement.pairs`")
                .and(predicate::str::contains("--placement")),
        );
    sfm(dir.path())
        .args([
            "--study",
            "short.toml",
            "--out",
            "m",
            "-q",
            "modes",
            "--placement",
            "0,0.16",
        ])
        .assert()
        .success();
}

#[test]
fn control_rate_3000_suggests_step_captures_errors() {
    let dir = scratch();
    study_file(
        dir.path(),
        "fast.toml",
        "[simulation]\ncontrol_rate = 3000.0\nstep = 1e-4\n",
    );
    sfm(dir.path())
        .args([
            "--study",
            "fast.toml",
            "--out",
            "o",
            "simulate",
            "--duration",
            "0.05",
        ])
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "use simulation.step = 0.0001111111111111111 (= ",
        ));
}

#[test]
fn all_errors_one_line_each_captures_errors() {
    let dir = scratch();
    study_file(
        dir.path(),
        "bad.toml",
        "[beam]\nwidth = -1.0\n[hub]\ninertia = 0.0\n",
    );
    let out = sfm(dir.path())
        .args(["--study", "bad.toml", "--out", "o", "modes"])
        .assert()
        .code(2)
        .get_output()
        .stderr
        .clone();
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(
        lines[0].starts_with("error: bad.toml: `beam.width`"),
        "{text}"
    );
    assert!(
        lines[1].starts_with("error: bad.toml: `hub.inertia`"),
        "{text}"
    );
}

#[test]
fn modes_flag_resolved_study_reloads_works() {
    let dir = scratch();
    sfm(dir.path())
        .args(["--out", "a", "-q", "modes", "--modes", "3"])
        .assert()
        .success();
    sfm(dir.path())
        .args([
            "--study",
            "a/study.resolved.toml",
            "--out",
            "b",
            "-q",
            "modes",
        ])
        .assert()
        .success();
    let a = std::fs::read_to_string(dir.path().join("a/study.resolved.toml")).unwrap();
    let b = std::fs::read_to_string(dir.path().join("b/study.resolved.toml")).unwrap();
    assert_eq!(a, b);
}

#[test]
fn unnamed_study_folder_is_its_stem_works() {
    let dir = scratch();
    study_file(dir.path(), "my-arm.toml", "[modes]\ncount = 1\n");
    sfm(dir.path())
        .args(["--study", "my-arm.toml", "-q", "modes"])
        .assert()
        .success();
    assert!(dir.path().join("results/my-arm/modes.csv").exists());
    assert!(!dir.path().join("results/paper").exists());
}

#[test]
fn mesh_elements_1_warns_works() {
    let dir = scratch();
    study_file(
        dir.path(),
        "coarse.toml",
        "[mesh]\nelements = 1\n[modes]\ncount = 1\n",
    );
    sfm(dir.path())
        .args(["--study", "coarse.toml", "--out", "o", "-q", "modes"])
        .assert()
        .success()
        .stderr(
            predicate::str::contains("warning: mesh.elements = 1 asked")
                .and(predicate::str::contains("has 4 elements")),
        );
}

#[test]
fn closed_pipe_exits_quietly_works() {
    let dir = scratch();
    let bin = assert_cmd::cargo::cargo_bin!("sfm-place");
    // `true` closes the pipe before the table is printed; `head -1` after the first line.
    for reader in ["true", "head -1"] {
        let out = std::process::Command::new("bash")
            .current_dir(dir.path())
            .arg("-c")
            .arg(format!(
                "set -o pipefail; {} --out o modes | {reader} >/dev/null",
                bin.display()
            ))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{reader}: {:?} {err}", out.status);
        assert!(!err.contains("panicked"), "{err}");
    }
}
