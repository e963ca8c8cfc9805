//! Euler–Bernoulli cantilever, closed forms.
//!
//! Reference: e.g. S. S. Rao, *Vibration of Continuous Systems*, 2nd ed., Wiley 2019,
//! §11.5 (clamped–free beam: `1 + cos βL cosh βL = 0`, roots βₙL = 1.875104068711961,
//! 4.694091132974175, 7.854757438237613) and the tip-mass frequency equation
//! `1 + cos βL cosh βL + μ βL (cos βL sinh βL − sin βL cosh βL) = 0`, `μ = m_L/(m L)`.
//! Geometry: the reference beam of docs/model.md, *Reference arm* (L = 0.4 m, bare
//! section), clamped root.

use sfm_place::fe::{modal_checks, ModalSolver};
use sfm_place::model::{Arm, Boundary, Layout};

const BETA_L: [f64; 3] = [1.875104068711961, 4.694091132974175, 7.854757438237613];

fn bare_arm(tip_mass: f64) -> Arm {
    let mut arm = Arm::reference();
    arm.tip.mass = tip_mass;
    arm.tip.rotary_inertia = 0.0;
    arm
}

/// f = (βL)² sqrt(EI/(m L⁴)) / 2π.
fn closed_form_hz(arm: &Arm, beta_l: f64) -> f64 {
    let s = arm.bare_section();
    let l = arm.beam.length;
    beta_l * beta_l * (s.ei / (s.m * l.powi(4))).sqrt() / (2.0 * std::f64::consts::PI)
}

/// Bisection on g over [a, b] (g(a), g(b) of opposite sign) to rounding level.
fn bisect(g: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let mut ga = g(a);
    assert!(ga * g(b) < 0.0, "no sign change in [{a}, {b}]");
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        let gm = g(m);
        if (ga < 0.0) == (gm < 0.0) {
            a = m;
            ga = gm;
        } else {
            b = m;
        }
        if b - a <= 4.0 * f64::EPSILON * b {
            break;
        }
    }
    0.5 * (a + b)
}

/// Sign-change scan of g on (lo, hi], then bisection: the first `n` roots.
fn roots(g: impl Fn(f64) -> f64 + Copy, lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let steps = 4000;
    let mut out = Vec::new();
    let mut x0 = lo;
    for i in 1..=steps {
        let x1 = lo + (hi - lo) * i as f64 / steps as f64;
        if g(x0) * g(x1) < 0.0 {
            out.push(bisect(g, x0, x1));
            if out.len() == n {
                break;
            }
        }
        x0 = x1;
    }
    out
}

#[test]
fn bare_cantilever_works() {
    let arm = bare_arm(0.0);
    let mut solver = ModalSolver::new();
    let modes = solver
        .solve(&arm, &Layout::bare(), Boundary::Clamped, 160, 3)
        .unwrap();
    let f = modes.frequencies_hz();
    for (k, bl) in BETA_L.iter().enumerate() {
        let exact = closed_form_hz(&arm, *bl);
        let rel = (f[k] - exact).abs() / exact;
        println!(
            "bare cantilever f{} = {:.12} Hz, closed form {:.12}, rel {rel:.3e}",
            k + 1,
            f[k],
            exact
        );
        // Hermite cubic discretisation error at 160 elements is ~(βh)⁴/…: < 1e-8 for mode 3.
        assert!(rel < 1e-7, "mode {}: rel error {rel:e}", k + 1);
    }
    // The characteristic equation's own roots agree with the tabulated βL.
    let g = |b: f64| 1.0 + b.cos() * b.cosh();
    for (r, bl) in roots(g, 0.5, 9.0, 3).iter().zip(BETA_L) {
        assert!((r - bl).abs() < 1e-12);
    }
    let c = modal_checks(&arm, &modes);
    println!(
        "residual {:.2e}, orthonormality {:.2e}",
        c.residual, c.orthonormality
    );
    // Machine level: rounding of O(N) sums, ~1e-16·√N.
    assert!(c.residual < 1e-13 && c.orthonormality < 1e-12);
}

#[test]
fn cantilever_tip_mass_works() {
    let arm = bare_arm(0.03);
    let mu = arm.tip.mass / arm.beam_mass();
    let g =
        move |b: f64| 1.0 + b.cos() * b.cosh() + mu * b * (b.cos() * b.sinh() - b.sin() * b.cosh());
    let bl = roots(g, 0.3, 9.0, 2);
    assert_eq!(bl.len(), 2);
    let f = ModalSolver::new()
        .solve(&arm, &Layout::bare(), Boundary::Clamped, 160, 2)
        .unwrap()
        .frequencies_hz();
    for k in 0..2 {
        let exact = closed_form_hz(&arm, bl[k]);
        let rel = (f[k] - exact).abs() / exact;
        println!(
            "tip mass μ = {mu:.4}: βL = {:.12}, f{} = {:.12} Hz, exact {:.12}, rel {rel:.3e}",
            bl[k],
            k + 1,
            f[k],
            exact
        );
        // Discretisation error at 160 elements (≈1e-9 for mode 2), well below 1e-7.
        assert!(rel < 1e-7);
    }
}
