//! The closed-loop model and the frequency model agree on what the "hub" boundary means.
//!
//! The reduced rigid–flexible model takes the first n clamped-root modes φ_k of the patched
//! beam as assumed modes and the hub angle θ as its own coordinate. Linearised at rest with
//! no control (`τ = 0`, `U = 0`) it is the undamped pencil
//! `M(0) [θ; q]'' + diag(0, ω_k²) [θ; q] = 0`, `M(0) = [[J_0, m_θqᵀ], [m_θq, I]]`, whose
//! nonzero frequencies are those of the beam on a freely turning hub. Eliminating q from
//! the pencil gives the secular equation of those frequencies,
//!
//! ```text
//! F_n(ω²) = J_0 + Σ_{k≤n} m_k² ω² / (ω_k² − ω²) = 0,   m_k = (m_θq)_k,
//! ```
//!
//! and with every clamped mode of the FE mesh (k ≤ N) it is exactly the FE "hub" boundary
//! problem (θ and the clamped DOFs span the same space). Truncating to n modes is a
//! Rayleigh–Ritz reduction on nested subspaces, so the model's free-hub frequencies are
//! upper bounds of the FE "hub" ones and fall monotonically as n grows. Dropping the tail
//! `T_n(ω²) = Σ_{k>n} m_k² ω²/(ω_k² − ω²)` moves the root of F by, to first order,
//!
//! ```text
//! δ(ω²) ≈ T_n(ω²) / F_n'(ω²),   F_n'(ω²) = Σ_{k≤n} m_k² ω_k² / (ω_k² − ω²)²,
//! ```
//!
//! i.e. a relative frequency error `e ≈ δ(ω²) / (2 ω²)`, which shrinks like
//! `Σ_{k>n} m_k²/ω_k²` as plant modes are added. The test evaluates this bound with the
//! model's own data (tail up to the solver's 30 modes; the modes beyond carry a negligible
//! share of `m_k²/ω_k²`) and checks: the measured error is non-negative (upper bound, to
//! the FE round-off 1e-9), at most 1.5× the first-order bound plus 1e-9 (first order in a
//! small quantity: measured, error/bound ≤ 1.05 on both arms, the largest at n = 2), falls
//! with n (reference arm, mode 1: 7.9e-4 at n = 2, 1.5e-5 at 4, 1.8e-8 at 12), and is
//! below 1e-6 with 12 modes. Beyond ≈ 12 modes the eigenvalues of the linearisation lose
//! digits (‖A‖ grows like ω_n², and the nonsymmetric eigensolver's absolute error with it:
//! 2.4e-6 relative at n = 30), so the trend is tested up to 12.

mod common;

use nalgebra::DMatrix;
use sfm_place::fe::ModalSolver;
use sfm_place::model::{Boundary, Study};
use sfm_place::workflow::plant_model;

/// Free-hub frequencies (rad/s) of the closed-loop model's linearisation with `n` plant
/// modes, ascending, without the rigid-body zero.
fn linearised_free_hub(study: &Study, n: usize) -> Vec<f64> {
    let mut s = study.clone();
    s.modes.count = n.min(2);
    s.modes.plant = n;
    s.damping_ratio = 0.0;
    let plant = plant_model(&s, &s.layout, &mut ModalSolver::new()).expect("plant");
    assert_eq!(plant.modes(), n);
    let (a, _) = plant.linearised_at_rest();
    let mut w: Vec<f64> = a
        .complex_eigenvalues()
        .iter()
        .filter(|z| z.im > 1e-6)
        .map(|z| z.im)
        .collect();
    w.sort_by(f64::total_cmp);
    w
}

/// FE frequencies (rad/s) on `boundary`, the same mesh as the plant.
fn fe(study: &Study, boundary: Boundary, n: usize) -> Vec<f64> {
    ModalSolver::new()
        .solve(&study.arm, &study.layout, boundary, study.mesh.elements, n)
        .expect("FE modes")
        .omega
}

/// First-order relative truncation error of a free-hub mode with `n` clamped modes
/// (module docs), at its reference frequency `w`, the tail taken up to 30 modes.
fn first_order_bound(study: &Study, n: usize, w: f64) -> f64 {
    let mut s = study.clone();
    s.modes.count = 2;
    s.modes.plant = 30;
    let p = plant_model(&s, &s.layout, &mut ModalSolver::new()).expect("plant");
    let w2 = w * w;
    let (mut tail, mut slope) = (0.0, 0.0);
    for k in 0..p.modes() {
        let (m2, wk2) = (p.m_theta_q[k].powi(2), p.omega[k].powi(2));
        if k < n {
            slope += m2 * wk2 / (wk2 - w2).powi(2);
        } else {
            tail += m2 * w2 / (wk2 - w2);
        }
    }
    tail / slope / (2.0 * w2)
}

/// The reference arm and a light-hub aluminium arm (`studies/alu-hub.toml`).
fn arms() -> Vec<(&'static str, Study)> {
    let reference = Study::default();
    let mut alu = Study::default();
    alu.arm.beam.length = 0.5;
    alu.arm.beam.width = 0.03;
    alu.arm.beam.thickness = 0.002;
    alu.arm.beam.density = 2700.0;
    alu.arm.beam.youngs_modulus = 70e9;
    alu.arm.hub.inertia = 2e-3;
    alu.arm.tip.mass = 0.02;
    alu.layout = sfm_place::model::Layout::new(vec![0.0, 0.3]);
    vec![("reference", reference), ("alu-hub", alu)]
}

#[test]
fn linearised_free_hub_is_the_hub_boundary_works() {
    for (name, study) in arms() {
        let hub = fe(&study, Boundary::Hub, 2);
        let clamped = fe(&study, Boundary::Clamped, 2);
        // The two boundaries really differ on these arms (else the test proves nothing).
        assert!(hub[0] > 1.05 * clamped[0], "{name}: {hub:?} vs {clamped:?}");
        let mut last = [f64::INFINITY; 2];
        for n in [2usize, 3, 4, 6, 8, 12] {
            let lin = linearised_free_hub(&study, n);
            assert_eq!(lin.len(), n, "{name}: n = {n}: {lin:?}");
            for j in 0..2 {
                let e = lin[j] / hub[j] - 1.0;
                let bound = first_order_bound(&study, n, hub[j]);
                eprintln!(
                    "{name}: n = {n:2}, mode {}: model {:.6} Hz, FE hub {:.6} Hz, error {e:.3e}, first-order bound {bound:.3e}",
                    j + 1,
                    lin[j] / std::f64::consts::TAU,
                    hub[j] / std::f64::consts::TAU
                );
                assert!(
                    e > -1e-9,
                    "{name}: n = {n}, mode {j}: not an upper bound ({e:e})"
                );
                assert!(
                    e <= 1.5 * bound + 1e-9,
                    "{name}: n = {n}, mode {j}: error {e:e} above the bound {bound:e}"
                );
                assert!(
                    e <= last[j] + 1e-12,
                    "{name}: n = {n}, mode {j}: error grew"
                );
                last[j] = e;
            }
        }
        assert!(last.iter().all(|e| *e < 1e-6), "{name}: {last:?}");
    }
}

#[test]
fn clamped_mode_matrix_is_the_model_pencil_works() {
    // Independent check of the pencil used above: with M(0) from `mass_at_rest` and
    // K = diag(0, ω_k²), the generalised eigenvalues from a Cholesky reduction equal the
    // squared imaginary parts of the linearisation's eigenvalues.
    let study = Study::default();
    let mut s = study.clone();
    s.modes.plant = 4;
    let p = plant_model(&s, &s.layout, &mut ModalSolver::new()).expect("plant");
    let m = p.mass_at_rest();
    let mut k = DMatrix::zeros(5, 5);
    for i in 0..4 {
        k[(i + 1, i + 1)] = p.omega[i].powi(2);
    }
    let l = m.cholesky().expect("M(0) is positive definite").l();
    let li = l.try_inverse().expect("L invertible");
    let sym = &li * k * li.transpose();
    let mut ev: Vec<f64> = sym.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    // The rigid-body zero, then ω².
    assert!(ev[0].abs() < 1e-9 * ev[4]);
    let lin = linearised_free_hub(&study, 4);
    for j in 0..4 {
        let w = ev[j + 1].sqrt();
        assert!((w / lin[j] - 1.0).abs() < 1e-9, "{w} vs {}", lin[j]);
    }
}

/// The note a closed-loop command gives for `mesh.boundary = "hub"`, once per run on stderr
/// and in the command's JSON: `simulate` (its `warnings`), `sweep` with a closed-loop
/// criterion (`sweep.json` `notes`) and `optimize` with one (`optimize.json` `notes`); a
/// frequency-only sweep, whose columns do follow the key, gives none; `--quiet` keeps it
/// off stderr but in the JSON.
#[test]
fn hub_boundary_note_in_closed_loop_commands_works() {
    let dir = common::scratch();
    common::study_file(
        dir.path(),
        "hub.toml",
        "name = \"hub\"\n[mesh]\nboundary = \"hub\"\n",
    );
    let note = "mesh.boundary = \"hub\" does not change the closed-loop run";
    let run = |out: &str, args: &[&str]| {
        let o = common::sfm(dir.path())
            .args(["--study", "hub.toml", "--out", out])
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let json = |out: &str, name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(out).join(name)).unwrap())
            .unwrap()
    };
    let in_list = |v: &serde_json::Value| {
        v.as_array().is_some_and(|a| {
            a.iter()
                .filter(|n| n.as_str().unwrap().contains(note))
                .count()
                == 1
        })
    };
    let err = run("sim", &["simulate"]);
    assert_eq!(err.matches(note).count(), 1, "{err}");
    assert!(in_list(&json("sim", "simulation.json")["warnings"]));
    let err = run("simq", &["--quiet", "simulate"]);
    assert_eq!(err.matches(note).count(), 0, "{err}");
    assert!(in_list(&json("simq", "simulation.json")["warnings"]));
    let sweep = ["sweep", "--pairs", "1", "--step", "0.1"];
    let err = run(
        "sw",
        &[&sweep[..], &["--criteria", "residual-vibration"]].concat(),
    );
    assert_eq!(err.matches(note).count(), 1, "{err}");
    assert!(in_list(&json("sw", "sweep.json")["notes"]));
    let err = run("fq", &[&sweep[..], &["--criteria", "max-freq"]].concat());
    assert_eq!(err.matches(note).count(), 0, "{err}");
    assert!(json("fq", "sweep.json").get("notes").is_none());
    let err = run(
        "op",
        &[
            "optimize",
            "--criterion",
            "residual-vibration",
            "--pairs",
            "1",
            "--starts",
            "1",
            "--budget",
            "3",
            "--map-step",
            "0",
        ],
    );
    assert_eq!(err.matches(note).count(), 1, "{err}");
    assert!(in_list(&json("op", "optimize.json")["notes"]));
}
