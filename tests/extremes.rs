//! Extreme but valid inputs: the coarsest mesh that still resolves the pairs (one element
//! per patch), the finest accepted mesh, a pair over the whole beam, a tip mass 100× the
//! beam's mass, and a hub so heavy that the hub boundary is practically clamped.
//!
//! Each must give finite, positive, ascending frequencies that agree with the exact
//! stepped-beam solution (`sfm_place::fe::exact::frequencies`, transfer matrices, an
//! independent method) to a tolerance stated per case.
//!
//! Tolerances. Hermite cubic elements with a consistent mass converge like h⁴ in the
//! eigenvalue: the relative frequency error of mode k is about `c (β_k h)⁴` with
//! `c ≈ 1/1440` for a uniform cantilever (the leading term of the Rayleigh–Ritz error, e.g.
//! Strang & Fix, *An Analysis of the Finite Element Method*, §6.3; checked here on the
//! uniform beam, where 10 elements give 2.5e-8 on f₁ and 2.2e-6 on f₂). The bound used
//! is `(β_k h)⁴ / 100`, an order above that estimate for the steps in EI and m, plus a
//! rounding floor of 1e-9. On fine meshes the discretisation error vanishes (below 1e-13
//! at 1000 elements) and rounding rules. The solver applies `K⁻¹` by flexibility sweeps
//! (no assembled K, whose condition number grows like N⁴), so rounding stays small up to
//! the finest accepted mesh (`MAX_ELEMENTS` = 10000; measured on the first four modes
//! with the reference pairs: ≤ 3e-12 at 2000 elements, ≤ 1.2e-11 at 5000, ≤ 2.6e-11 at
//! 10000, clamped and hub); the bound there is 1e-9, and 2e-10 at 2000 elements (the
//! issue-6 mesh, where the former banded LDLᵀ of K − σM was off by 3e-8 on the hub and
//! failed its own consistency check for the bare hub beam).
//! The exact solver itself is good to ~1e-10 on the first four modes of these arms (its
//! determinant cancels like cosh βL), so four modes are compared.

mod common;

use common::{read_csv, scratch, sfm, study_file};
use sfm_place::fe::{exact, modal_checks, ModalSolver, MAX_ELEMENTS};
use sfm_place::model::{Arm, Boundary, Layout};

/// Modes compared per case.
const MODES: usize = 4;

/// Finite, positive, strictly ascending.
#[track_caller]
fn assert_sane(f: &[f64], what: &str) {
    assert!(
        f.iter().all(|v| v.is_finite() && *v > 0.0),
        "{what}: not finite and positive: {f:?}"
    );
    assert!(
        f.windows(2).all(|w| w[1] > w[0]),
        "{what}: not ascending: {f:?}"
    );
}

/// `β_k L` of the uniform bare beam for the first modes (docs/model.md, *Verification
/// data*), an upper scale for the stepped beams here (used only to size the h⁴ error
/// bound).
fn beta_l(k: usize) -> f64 {
    [1.875104, 4.694091, 7.854757, 10.995541, 14.137168][k]
}

/// Relative error bound of mode k on a mesh with largest element `h` (see module docs);
/// `scale ≥ 1` widens it for stepped or heavily loaded beams, whose βh is larger than the
/// bare beam's for the same mode.
fn bound(k: usize, h_over_l: f64, scale: f64) -> f64 {
    let bh = scale * beta_l(k) * h_over_l;
    bh.powi(4) / 100.0 + 1e-9
}

/// FE frequencies (with the solver's own residual checks) and the exact ones.
fn fe_and_exact(
    arm: &Arm,
    layout: &Layout,
    boundary: Boundary,
    elements: usize,
) -> (Vec<f64>, Vec<f64>, f64) {
    let mut solver = ModalSolver::new();
    let modes = solver
        .solve(arm, layout, boundary, elements, MODES)
        .unwrap_or_else(|e| panic!("FE solve failed: {e}"));
    let checks = modal_checks(arm, &modes);
    // docs/model.md, *Accuracy and checks*: residual and M-orthonormality at rounding level.
    assert!(
        checks.residual < 1e-10 && checks.orthonormality < 1e-10,
        "{checks:?}"
    );
    for k in 0..MODES {
        for x in [0.0, 0.5 * arm.beam.length, arm.beam.length] {
            let v = modes.shape_at(k, x);
            assert!(v.w.is_finite() && v.slope.is_finite() && v.curvature.is_finite());
        }
        assert!(
            modes.shape_at(k, arm.beam.length).w > 0.0,
            "tip deflection sign"
        );
    }
    let h = modes
        .mesh
        .nodes
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(0.0, f64::max)
        / arm.beam.length;
    let fe = modes.frequencies_hz();
    let ex = exact::frequencies(arm, layout, boundary, MODES).unwrap();
    assert_sane(&fe, "FE");
    assert_sane(&ex, "exact");
    (fe, ex, h)
}

#[track_caller]
fn assert_close(fe: &[f64], ex: &[f64], tol: impl Fn(usize) -> f64, what: &str) {
    for k in 0..fe.len() {
        let rel = (fe[k] - ex[k]).abs() / ex[k];
        eprintln!(
            "{what}: f{} FE {} exact {} rel {rel:.2e}",
            k + 1,
            fe[k],
            ex[k]
        );
        assert!(
            rel <= tol(k),
            "{what}: mode {}: FE {} Hz, exact {} Hz, relative {rel:e} > {:e}",
            k + 1,
            fe[k],
            ex[k],
            tol(k)
        );
    }
}

#[test]
fn one_element_per_patch_works() {
    // h = L/10 = L_p: each pair is a single element; the mesh is the coarsest that keeps
    // the pair ends on nodes with the default placement (0 and 0.255 → segments of 0.04,
    // 0.215, 0.04, 0.105 m).
    let arm = Arm::reference();
    let layout = Layout::new(vec![0.0, 0.255]);
    let elements = (arm.beam.length / arm.actuator.length).round() as usize;
    assert_eq!(elements, 10);
    for boundary in [Boundary::Clamped, Boundary::Hub] {
        let (fe, ex, h) = fe_and_exact(&arm, &layout, boundary, elements);
        // The FE (Rayleigh–Ritz) frequencies bound the exact ones from above.
        assert!(fe.iter().zip(&ex).all(|(a, b)| *a > *b * (1.0 - 1e-12)));
        assert_close(
            &fe,
            &ex,
            |k| bound(k, h, 1.3),
            &format!("10 el, {boundary}"),
        );
    }
}

#[test]
fn uniform_beam_h4_constant_works() {
    // The constant behind the bound: a uniform cantilever without tip mass, 10 elements.
    // The measured relative errors divided by (β_k h)⁴ stay below 1/100 (about 1/1440 for
    // f₁), which is what `bound` assumes.
    let mut arm = Arm::reference();
    arm.tip.mass = 0.0;
    let (fe, ex, h) = fe_and_exact(&arm, &Layout::bare(), Boundary::Clamped, 10);
    for k in 0..MODES {
        let c = ((fe[k] - ex[k]) / ex[k]) / (beta_l(k) * h).powi(4);
        eprintln!("uniform: mode {} error / (βh)⁴ = {c:.3e}", k + 1);
        assert!(c > 0.0 && c < 1e-2, "mode {}: {c}", k + 1);
    }
}

#[test]
fn two_thousand_elements_work() {
    // Issue 6: 2000 elements, clamped and hub, with the reference pairs and bare.
    let arm = Arm::reference();
    for l in [Layout::new(vec![0.0, 0.255]), Layout::bare()] {
        for boundary in [Boundary::Clamped, Boundary::Hub] {
            let (fe, ex, _) = fe_and_exact(&arm, &l, boundary, 2000);
            // Rounding-dominated (see module docs): 2e-10, about 60× the largest error
            // measured (3e-12) and twice the exact solver's own accuracy (~1e-10), the
            // tightest that reference supports.
            assert_close(&fe, &ex, |_| 2e-10, &format!("2000 el, {boundary}"));
        }
    }
}

#[test]
fn finest_mesh_works() {
    let arm = Arm::reference();
    let layout = Layout::new(vec![0.0, 0.255]);
    assert_eq!(MAX_ELEMENTS, 10_000);
    for l in [layout, Layout::bare()] {
        for boundary in [Boundary::Clamped, Boundary::Hub] {
            let (fe, ex, _) = fe_and_exact(&arm, &l, boundary, MAX_ELEMENTS);
            // Rounding-dominated (see module docs): 1e-9.
            assert_close(&fe, &ex, |_| 1e-9, &format!("10000 el, {boundary}"));
        }
    }
    // One more is refused with a message naming the key, not solved.
    let e = ModalSolver::new()
        .solve(&arm, &Layout::bare(), Boundary::Hub, MAX_ELEMENTS + 1, 2)
        .unwrap_err();
    assert!(e.to_string().contains("mesh.elements"), "{e}");
    assert!(e.to_string().contains("10000"), "{e}");
}

#[test]
fn pair_over_the_whole_beam_works() {
    // L_p = L and a₁ = 0: a uniform composite beam (EI and m of the patched section).
    let mut arm = Arm::reference();
    arm.actuator.length = arm.beam.length;
    let layout = Layout::new(vec![0.0]);
    for boundary in [Boundary::Clamped, Boundary::Hub] {
        let (fe, ex, h) = fe_and_exact(&arm, &layout, boundary, 100);
        assert_close(
            &fe,
            &ex,
            |k| bound(k, h, 1.3),
            &format!("full pair, {boundary}"),
        );
    }
    // Independent closed form for the clamped case: the tip-mass frequency equation
    // 1 + cos βL cosh βL + μ βL (cos βL sinh βL − sin βL cosh βL) = 0 of docs/model.md,
    // *Verification data*, with the composite section, solved here by bisection.
    let s = arm.patched_section();
    let l = arm.beam.length;
    let mu = arm.tip.mass / (s.m * l);
    let g = |b: f64| 1.0 + b.cos() * b.cosh() + mu * b * (b.cos() * b.sinh() - b.sin() * b.cosh());
    let (mut a, mut b) = (0.5, 3.0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if (g(m) < 0.0) == (g(a) < 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    let f1 =
        (0.5 * (a + b)).powi(2) * (s.ei / (s.m * l.powi(4))).sqrt() / (2.0 * std::f64::consts::PI);
    let (fe, _, h) = fe_and_exact(&arm, &layout, Boundary::Clamped, 100);
    let rel = (fe[0] - f1).abs() / f1;
    assert!(
        rel < bound(0, h, 1.3),
        "closed form {f1}, FE {}, rel {rel:e}",
        fe[0]
    );
}

#[test]
fn heavy_tip_mass_works() {
    // m_L = 100 × the beam's mass: mode 1 is almost a spring–mass, f₁ drops by ~10×.
    let mut arm = Arm::reference();
    arm.tip.mass = 100.0 * arm.beam_mass();
    let layout = Layout::new(vec![0.0, 0.255]);
    for boundary in [Boundary::Clamped, Boundary::Hub] {
        let (fe, ex, h) = fe_and_exact(&arm, &layout, boundary, 100);
        // The heavy tip raises βh of the higher modes (they become those of a beam
        // pinned at the tip, β_k L up to ≈ 1.3× the free-tip values).
        assert_close(
            &fe,
            &ex,
            |k| bound(k, h, 1.5),
            &format!("heavy tip, {boundary}"),
        );
    }
}

#[test]
fn heavy_hub_is_clamped_works() {
    // J_h = 1e6 × the beam's rotational inertia about the hub axis, ∫ m (r+x)² dx +
    // m_L (r+L)² (the largest of the two pieces bounds the hub's effect). The hub boundary
    // then differs from the clamped one by O(J_beam/J_h) = O(1e-6) relative.
    let mut arm = Arm::reference();
    let layout = Layout::new(vec![0.0, 0.255]);
    let (r, l) = (arm.hub.radius, arm.beam.length);
    let m = arm.bare_section().m;
    let j_beam = m * ((r + l).powi(3) - r.powi(3)) / 3.0 + arm.tip.mass * (r + l).powi(2);
    arm.hub.inertia = 1e6 * j_beam;
    let (hub, hub_exact, h) = fe_and_exact(&arm, &layout, Boundary::Hub, 100);
    let (clamped, clamped_exact, _) = fe_and_exact(&arm, &layout, Boundary::Clamped, 100);
    assert_close(&hub, &hub_exact, |k| bound(k, h, 1.3), "heavy hub");
    // Hub vs clamped, exact and FE: above, but within 1e-5 (10× the J ratio).
    for k in 0..MODES {
        for (a, b) in [(hub_exact[k], clamped_exact[k]), (hub[k], clamped[k])] {
            let rel = (a - b) / b;
            assert!(
                rel > -1e-12 && rel < 1e-5,
                "mode {}: hub {a}, clamped {b}, rel {rel:e}",
                k + 1
            );
        }
    }
}

/// Runs `modes` on a study file and returns the frequencies of modes.csv.
fn cli_frequencies(study: &str, flags: &[&str]) -> Vec<f64> {
    let dir = scratch();
    let p = study_file(dir.path(), "s.toml", study);
    sfm(dir.path())
        .args([
            "--study",
            p.to_str().unwrap(),
            "--out",
            "out",
            "-q",
            "modes",
        ])
        .args(flags)
        .assert()
        .success();
    let (_, rows) = read_csv(&dir.path().join("out/modes.csv"));
    let (_, shapes) = read_csv(&dir.path().join("out/mode_shapes.csv"));
    assert!(shapes.iter().flatten().all(|v| v.is_finite()));
    rows.iter().map(|r| r[1]).collect()
}

#[test]
fn cli_one_element_per_patch_works() {
    let f = cli_frequencies(
        "[mesh]\nelements = 10\n",
        &["--modes", "4", "--boundary", "hub"],
    );
    let ex = exact::frequencies(
        &Arm::reference(),
        &Layout::new(vec![0.0, 0.255]),
        Boundary::Hub,
        MODES,
    )
    .unwrap();
    assert_sane(&f, "CLI");
    assert_close(&f, &ex, |k| bound(k, 0.1, 1.3), "CLI 10 el, hub");
}

#[test]
fn cli_full_length_pair_and_heavy_tip_works() {
    let mut arm = Arm::reference();
    arm.actuator.length = arm.beam.length;
    arm.tip.mass = 100.0 * arm.beam_mass();
    let study = format!(
        "[actuator]\nlength = {}\n[tip]\nmass = {}\n[placement]\npairs = [0.0]\n[mesh]\nelements = 200\n",
        arm.actuator.length, arm.tip.mass
    );
    let f = cli_frequencies(&study, &["--modes", "4"]);
    let ex = exact::frequencies(&arm, &Layout::new(vec![0.0]), Boundary::Clamped, MODES).unwrap();
    assert_sane(&f, "CLI");
    assert_close(
        &f,
        &ex,
        |k| bound(k, 1.0 / 200.0, 1.5),
        "CLI full pair, heavy tip",
    );
}

#[test]
fn cli_finest_mesh_works() {
    let f = cli_frequencies(
        "[mesh]\nelements = 2000\nboundary = \"hub\"\n",
        &["--modes", "4"],
    );
    let ex = exact::frequencies(
        &Arm::reference(),
        &Layout::new(vec![0.0, 0.255]),
        Boundary::Hub,
        MODES,
    )
    .unwrap();
    assert_sane(&f, "CLI");
    assert_close(&f, &ex, |_| 2e-10, "CLI 2000 el, hub");
    // Above the cap: bad input naming the key, nothing written.
    let dir = scratch();
    let p = study_file(dir.path(), "s.toml", "[mesh]\nelements = 10001\n");
    sfm(dir.path())
        .args(["--study", p.to_str().unwrap(), "--out", "out", "modes"])
        .assert()
        .code(2)
        .stderr(predicates::str::contains("`mesh.elements`"));
    assert!(!dir.path().join("out").exists());
}
