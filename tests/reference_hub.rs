//! Beam on a free hub (r = 0, no tip mass): the pinned-hub frequency equation.
//!
//! Reference: the clamped-at-a-rotating-hub beam with Y(0) = 0, EI Y''(0) = −J_h ω² Y'(0)
//! (hub inertia about its axis), free end Y''(L) = Y'''(L) = 0 (e.g. R. H. Cannon,
//! E. Schmitz, Int. J. Robotics Res. 3 (1984); Rao 2019 ch. 11 for the method). With
//! `Y = c₁ sin βx + c₂ sinh βx + c₃ (cosh βx − cos βx)` the conditions give
//! `det [[I_h b³, I_h b³, 2], [−sin b, sinh b, cosh b + cos b], [−cos b, cosh b, sinh b − sin b]] = 0`,
//! `b = βL`, `I_h = J_h/(m L³)`, solved here by scan + bisection.
//! Tabulated: I_h = 1 → βL ≈ 2.0100, 4.7038, 7.8568; I_h = 0.1 → 2.6389, 4.7938, 7.8757.

use sfm_place::fe::{exact, ModalSolver};
use sfm_place::model::{Arm, Boundary, Layout};

fn char_eq(ih: f64, b: f64) -> f64 {
    let (s, c, sh, ch) = (b.sin(), b.cos(), b.sinh(), b.cosh());
    let a = [
        [ih * b.powi(3), ih * b.powi(3), 2.0],
        [-s, sh, ch + c],
        [-c, ch, sh - s],
    ];
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

fn roots(ih: f64, n: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let g = |b: f64| char_eq(ih, b);
    let mut x0 = 0.5;
    while out.len() < n {
        let x1 = x0 + 1e-3;
        if g(x0) * g(x1) < 0.0 {
            let (mut a, mut b) = (x0, x1);
            for _ in 0..100 {
                let m = 0.5 * (a + b);
                if g(a) * g(m) <= 0.0 {
                    b = m;
                } else {
                    a = m;
                }
            }
            out.push(0.5 * (a + b));
        }
        x0 = x1;
    }
    out
}

fn hub_arm(ih: f64) -> Arm {
    let mut arm = Arm::reference();
    arm.tip.mass = 0.0;
    arm.tip.rotary_inertia = 0.0;
    arm.hub.radius = 0.0;
    let s = arm.bare_section();
    arm.hub.inertia = ih * s.m * arm.beam.length.powi(3);
    arm
}

#[test]
fn pinned_hub_works() {
    for (ih, table) in [
        (1.0, [2.0100, 4.7038, 7.8568]),
        (0.1, [2.6389, 4.7938, 7.8757]),
    ] {
        let bl = roots(ih, 3);
        let arm = hub_arm(ih);
        let s = arm.bare_section();
        let l = arm.beam.length;
        let modes = ModalSolver::new()
            .solve(&arm, &Layout::bare(), Boundary::Hub, 160, 3)
            .unwrap();
        let ex = exact::frequencies(&arm, &Layout::bare(), Boundary::Hub, 3).unwrap();
        for k in 0..3 {
            // The equation's roots reproduce the 4-digit table.
            assert!(
                (bl[k] - table[k]).abs() < 6e-5,
                "I_h {ih}: βL {} vs {}",
                bl[k],
                table[k]
            );
            // FE βL from ω = (βL)² sqrt(EI/(m L⁴)).
            let fe_bl = (modes.omega[k] / (s.ei / (s.m * l.powi(4))).sqrt()).sqrt();
            let rel = (fe_bl - bl[k]).abs() / bl[k];
            let f =
                bl[k] * bl[k] * (s.ei / (s.m * l.powi(4))).sqrt() / (2.0 * std::f64::consts::PI);
            let rel_ex = (ex[k] - f).abs() / f;
            println!("I_h = {ih}: βL{} equation {:.10}, FE {:.10} (rel {rel:.2e}); exact solver rel {rel_ex:.2e}", k + 1, bl[k], fe_bl);
            // Discretisation error at 160 elements ≲ 1e-9 on βL; bound 1e-7.
            assert!(rel < 1e-7);
            // Transfer-matrix solver: root-finding to rounding.
            assert!(rel_ex < 1e-10);
        }
    }
}

#[test]
fn heavy_hub_is_clamped_works() {
    // J_h = 1e9 m L³: the hub barely turns; the coupling shifts ω by O(1/J_h).
    let mut arm = Arm::reference();
    arm.hub.inertia = 1e9 * arm.beam_mass() * arm.beam.length.powi(2);
    let layout = Layout::new(vec![0.0, 0.255]);
    let mut solver = ModalSolver::new();
    let hub = solver.solve(&arm, &layout, Boundary::Hub, 100, 3).unwrap();
    let clamped = solver
        .solve(&arm, &layout, Boundary::Clamped, 100, 3)
        .unwrap();
    for k in 0..3 {
        let rel = (hub.omega[k] - clamped.omega[k]).abs() / clamped.omega[k];
        println!(
            "heavy hub mode {}: rel difference to clamped {rel:.2e}",
            k + 1
        );
        assert!(rel < 1e-7);
        assert!(hub.hub_angle(k).abs() < 1e-6 * hub.shape_at(k, 0.4).w);
    }
}
