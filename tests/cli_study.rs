//! Black-box tests of `sfm-place study` (issue 7): a regenerated `--quick` study agrees with
//! the committed reference run in `results/paper/study/` within stated tolerances, the
//! report is complete (every figure it names exists and is inlined in the HTML), progress
//! is not drawn when stderr is not a terminal, and bad input exits with status 2 leaving
//! nothing behind.
//!
//! Tolerances. The quick plan uses coarser grids (one pair 5 mm instead of 1 mm, two pairs
//! 20 mm instead of 5 mm, optimisers from a 40 mm grid instead of 20 mm) on the same model:
//! - modes of fixed layouts are the same computation: relative 1e-9;
//! - closed-loop runs at the study's and the rule's layouts are the same computation too,
//!   but the sliding-mode switching amplifies round-off in the model (mode shapes agree to
//!   ~1e-10 between eigensolver versions, J_vib then to ~2e-5 and smc's J_res to 4e-3):
//!   relative 1e-2, far below the differences between layouts (tens of %) that the
//!   report draws conclusions from;
//! - a layout chosen on a grid lies within one quick grid step of the committed choice;
//! - best values of a grid search: the 20 mm grid is a subset of the 5 mm grid, so the
//!   committed best is at least as good, and within 2 % (`max_freq`) / 5 % (J_vib);
//! - values refined by Nelder–Mead (optimisers, sensitivity): relative 1 %.

mod common;

use std::path::{Path, PathBuf};

use common::{scratch, sfm, study_file};
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("read json")).expect("json")
}

fn committed() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("results/paper/study")
}

fn f(v: &Value) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("expected a number, got {v}"))
}

fn layout(v: &Value) -> Vec<f64> {
    v.as_array().expect("layout").iter().map(f).collect()
}

#[track_caller]
fn close(what: &str, a: f64, b: f64, rel: f64) {
    assert!(
        (a - b).abs() <= rel * b.abs().max(1e-300),
        "{what}: quick {a} against committed {b} (relative tolerance {rel})"
    );
}

#[track_caller]
fn near(what: &str, a: &[f64], b: &[f64], tol_m: f64) {
    assert_eq!(a.len(), b.len(), "{what}: pair counts");
    for (x, y) in a.iter().zip(b) {
        assert!(
            (x - y).abs() <= tol_m + 1e-9,
            "{what}: quick {a:?} against committed {b:?} (tolerance {tol_m} m)"
        );
    }
}

/// The closed-loop run of `controller` at the layout named `name` (prefix match).
fn run<'a>(s: &'a Value, name: &str, controller: &str) -> &'a Value {
    s["closed_loop"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["layout"].as_str().unwrap().starts_with(name) && r["controller"] == controller)
        .unwrap_or_else(|| panic!("no {controller} run at `{name}`"))
}

#[test]
fn issue_7_quick_study_agrees_with_committed_results_works() {
    let dir = scratch();
    let out = dir.path().join("quick");
    let assert = sfm(dir.path())
        .args(["--out", out.to_str().unwrap(), "study", "--quick"])
        .assert()
        .success();
    let o = assert.get_output();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("placement rule"), "{stdout}");
    assert!(stdout.contains("done in"), "{stdout}");
    // stderr is a pipe here, not a terminal: no progress bar is drawn.
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    let q = json(&out.join("summary.json"));
    let c = json(&committed().join("summary.json"));
    assert_eq!(q["plan"]["quick"], true);
    assert_eq!(
        c["plan"]["quick"], false,
        "the committed run is the full plan"
    );
    assert_eq!(q["parameters"], c["parameters"], "same study");

    // Fixed layouts: the same computation.
    for key in ["bare_hz", "patched_hz"] {
        let (a, b) = (layout(&q["modes"][key]), layout(&c["modes"][key]));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            close(key, *x, *y, 1e-9);
        }
    }
    for (name, ctl) in [
        ("study layout", "composite"),
        ("study layout", "smc"),
        ("placement rule", "composite"),
        ("placement rule", "smc"),
    ] {
        let (a, b) = (run(&q, name, ctl), run(&c, name, ctl));
        near(
            name,
            &layout(&a["placement"]),
            &layout(&b["placement"]),
            0.0,
        );
        for m in [
            "j_vib",
            "j_res",
            "rms_error_rad",
            "residual_tip_m",
            "peak_torque_nm",
        ] {
            close(
                &format!("{name} {ctl} {m}"),
                f(&a["metrics"][m]),
                f(&b["metrics"][m]),
                1e-2,
            );
        }
    }

    // Grid choices: within one quick step; the finer committed grid is at least as good.
    let (s1, s2) = (
        f(&q["plan"]["one_pair_step_m"]),
        f(&q["plan"]["two_pair_step_m"]),
    );
    near(
        "placement rule",
        &layout(&q["one_pair"]["rule"]["placement"]),
        &layout(&c["one_pair"]["rule"]["placement"]),
        s1,
    );
    for (col, sense, rel) in [
        ("max_freq", 1.0, 0.02),
        ("f1_hz", 1.0, 0.02),
        ("j_vib", -1.0, 0.05),
    ] {
        let (a, b) = (&q["two_pair"]["best"][col], &c["two_pair"]["best"][col]);
        near(col, &layout(&a["placement"]), &layout(&b["placement"]), s2);
        let (va, vb) = (f(&a["value"]), f(&b["value"]));
        // At the same layout the two are one computation up to rounding, which the
        // default sliding-mode law amplifies (docs/simulation.md): a change of the fuzzy
        // centroid's integration by ≤ 1.1e-15 moved this J_vib by 2.8e-11 relative, so
        // 1e-9 relative (a different layout differs by far more).
        assert!(
            sense * (vb - va) >= -1e-9 * vb.abs(),
            "{col}: committed {vb} worse than quick {va}"
        );
        close(col, va, vb, rel);
    }
    // The Pareto sets start at the same layout (the best max_freq), within a quick step.
    for k in 0..2 {
        let (a, b) = (&q["pareto"][k]["layouts"][0], &c["pareto"][k]["layouts"][0]);
        near(
            "Pareto set",
            &layout(&a["placement"]),
            &layout(&b["placement"]),
            s2,
        );
    }
    // Refined searches: 1 %.
    for (a, b) in q["optimise"]
        .as_array()
        .unwrap()
        .iter()
        .zip(c["optimise"].as_array().unwrap())
    {
        assert_eq!(a["criterion"], b["criterion"]);
        let what = a["criterion"].as_str().unwrap();
        close(what, f(&a["best"]["value"]), f(&b["best"]["value"]), 0.01);
        near(
            what,
            &layout(&a["best"]["placement"]),
            &layout(&b["best"]["placement"]),
            s2,
        );
    }
    let (qs, cs) = (
        q["sensitivity"].as_array().unwrap(),
        c["sensitivity"].as_array().unwrap(),
    );
    assert_eq!(qs.len(), cs.len());
    for (a, b) in qs.iter().zip(cs) {
        assert_eq!(a["variant"], b["variant"]);
        let what = a["variant"].as_str().unwrap();
        near(what, &layout(&a["rule"]), &layout(&b["rule"]), s1);
        close(
            what,
            f(&a["max_freq_best"]["value"]),
            f(&b["max_freq_best"]["value"]),
            0.01,
        );
        close(
            what,
            f(&a["j_vib_best"]["value"]),
            f(&b["j_vib_best"]["value"]),
            0.01,
        );
        near(
            what,
            &layout(&a["j_vib_best"]["placement"]),
            &layout(&b["j_vib_best"]["placement"]),
            f(&q["plan"]["sensitivity_step_m"]),
        );
    }

    // The report: every figure it links exists, and the HTML inlines each one.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let figures: Vec<&str> = md
        .lines()
        .filter_map(|l| l.strip_prefix("![")?.split("](").nth(1)?.strip_suffix(')'))
        .collect();
    assert!(figures.len() >= 8, "{figures:?}");
    for fig in &figures {
        assert!(out.join(fig).is_file(), "{fig} is missing");
    }
    assert_eq!(
        html.matches("src=\"data:image/png;base64,").count(),
        figures.len()
    );
    for heading in [
        "## Findings",
        "## Parameters and assumptions",
        "## Sensitivity",
    ] {
        assert!(md.contains(heading), "{heading}");
    }
    assert!(md.contains(env!("CARGO_PKG_VERSION")));
    for file in [
        "sweep-2pair/sweep.csv",
        "pareto.csv",
        "sensitivity.csv",
        "closed_loop.csv",
    ] {
        assert!(out.join(file).is_file(), "{file}");
    }
}

#[test]
fn study_bad_input_captures_errors() {
    let dir = scratch();
    let bad = study_file(dir.path(), "bad.toml", "[tip]\nmas = 0.1\n");
    let out = dir.path().join("never");
    let assert = sfm(dir.path())
        .args([
            "--study",
            bad.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["study", "--quick"])
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&assert.get_output().stderr).into_owned();
    assert!(err.contains("bad.toml") && err.contains("mas"), "{err}");
    assert!(!out.exists(), "nothing is written on bad input");
}
