//! The transfer solver ([`TransferSolver`]) against closed forms, the scan-and-bisect
//! exact solver and fine FE meshes.
//!
//! References: the Euler–Bernoulli cantilever (`1 + cos βL cosh βL = 0`), the cantilever
//! with a tip mass (`1 + cos z cosh z + μ z (cos z sinh z − sin z cosh z) = 0`,
//! `μ = m_L/(m_b L)`, e.g. Rao 2019 ch. 11), the beam on a free hub (see
//! `reference_hub.rs`), and the reference study's sweeps (two pairs at 5 mm, three at
//! 10 mm, clamped and hub). Geometry and material: `Arm::reference()`.
//!
//! Tolerances:
//! - closed forms: 1e-12 relative (both sides are roots to rounding; the closed-form
//!   equations are evaluated in the form divided by cosh z, so they have no cancellation);
//! - the exact solver of `fe::exact`: 1e-10 relative (its determinant is not
//!   orthonormalised and loses about log₁₀ cosh βL digits);
//! - FE with 400 target elements: the consistent-mass Hermite FE is a Rayleigh–Ritz
//!   method, so `f_FE ≥ f` (to the FE solve's rounding, 1e-11: its Lanczos backward error
//!   is ~1e-12 and the lowest frequencies agree with the exact ones to ~3e-12), and its
//!   error is `O((βh)⁴)`: for the uniform cantilever the measured relative error is
//!   ≈ (βh)⁴/2900 (modes 2–4 at 400 elements); the bound used is
//!   `(β_max h_max)⁴/720 + 1e-11` with `h_max` the longest element and `β_max` the
//!   largest wavenumber over the sections, 4× the measured constant.

use sfm_place::fe::{exact, Mesh, ModalSolver, TransferSolver};
use sfm_place::model::{Arm, Boundary, Layout, Study};
use sfm_place::placement::{mac, Grid};

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

fn omega_ref(arm: &Arm) -> f64 {
    let s = arm.bare_section();
    (s.ei / (s.m * arm.beam.length.powi(4))).sqrt()
}

/// Roots of `g` above `x0` by a scan with step `dx` and bisection to rounding.
fn scan_roots(g: impl Fn(f64) -> f64, x0: f64, dx: f64, n: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let mut a0 = x0;
    while out.len() < n {
        let a1 = a0 + dx;
        if (g(a0) < 0.0) != (g(a1) < 0.0) {
            let (mut a, mut b) = (a0, a1);
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if m <= a || m >= b {
                    break;
                }
                if (g(a) < 0.0) == (g(m) < 0.0) {
                    a = m;
                } else {
                    b = m;
                }
            }
            out.push(0.5 * (a + b));
        }
        a0 = a1;
    }
    out
}

#[test]
fn bare_cantilever_closed_forms_works() {
    let mut arm = Arm::reference();
    arm.tip.mass = 0.0;
    arm.tip.rotary_inertia = 0.0;
    let mut s = TransferSolver::new();
    let mut hz = [0.0; 4];
    s.frequencies(&arm, &Layout::bare(), Boundary::Clamped, &mut hz)
        .unwrap();
    let bl = [1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349];
    for (f, b) in hz.iter().zip(bl) {
        let z = (f * TWO_PI / omega_ref(&arm)).sqrt();
        // The tabulated values have 11 digits: 1e-10.
        assert!((z - b).abs() < 1e-10 * b, "βL {z} vs {b}");
    }
    // The cantilever equation 1 + cos z cosh z = 0 (as sech z + cos z) to rounding.
    let roots = scan_roots(|z: f64| 1.0 / z.cosh() + z.cos(), 0.5, 0.01, 4);
    for (f, z) in hz.iter().zip(&roots) {
        let want = z * z * omega_ref(&arm) / TWO_PI;
        assert!((f - want).abs() < 1e-12 * want, "{f} vs {want}");
    }
}

#[test]
fn tip_mass_frequency_equation_works() {
    for mu in [0.2, 1.0, 5.0, 100.0] {
        let mut arm = Arm::reference();
        let s = arm.bare_section();
        arm.tip.mass = mu * s.m * arm.beam.length;
        arm.tip.rotary_inertia = 0.0;
        let g = |z: f64| 1.0 / z.cosh() + z.cos() + mu * z * (z.cos() * z.tanh() - z.sin());
        let roots = scan_roots(g, 0.05, 0.002, 4);
        let mut hz = [0.0; 4];
        TransferSolver::new()
            .frequencies(&arm, &Layout::bare(), Boundary::Clamped, &mut hz)
            .unwrap();
        for (f, z) in hz.iter().zip(&roots) {
            let want = z * z * omega_ref(&arm) / TWO_PI;
            assert!((f - want).abs() < 1e-12 * want, "μ = {mu}: {f} vs {want}");
        }
    }
}

/// The pinned-hub determinant of `reference_hub.rs` (r = 0, no tip), `I_h = J_h/(m L³)`.
fn hub_equation(ih: f64, b: f64) -> f64 {
    // Divided by cosh² b so the terms stay O(1).
    let c2 = b.cosh() * b.cosh();
    let (s, c, sh, ch) = (b.sin(), b.cos(), b.sinh(), b.cosh());
    let a = [
        [ih * b.powi(3), ih * b.powi(3), 2.0],
        [-s, sh, ch + c],
        [-c, ch, sh - s],
    ];
    (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
        / c2
}

#[test]
fn pinned_hub_works() {
    for ih in [1.0, 0.1] {
        let mut arm = Arm::reference();
        arm.tip.mass = 0.0;
        arm.tip.rotary_inertia = 0.0;
        arm.hub.radius = 0.0;
        let s = arm.bare_section();
        arm.hub.inertia = ih * s.m * arm.beam.length.powi(3);
        let roots = scan_roots(|b| hub_equation(ih, b), 0.5, 1e-3, 3);
        let mut hz = [0.0; 3];
        TransferSolver::new()
            .frequencies(&arm, &Layout::bare(), Boundary::Hub, &mut hz)
            .unwrap();
        for (f, z) in hz.iter().zip(&roots) {
            let want = z * z * omega_ref(&arm) / TWO_PI;
            // The cosh²-scaled equation still cancels (terms ~1, value ~e^{−b}): 1e-11.
            assert!((f - want).abs() < 1e-11 * want, "I_h = {ih}: {f} vs {want}");
        }
        // Tabulated βL (4 decimals).
        let tab = if ih > 0.5 {
            [2.0100, 4.7038, 7.8568]
        } else {
            [2.6389, 4.7938, 7.8757]
        };
        for (f, t) in hz.iter().zip(tab) {
            let z = (f * TWO_PI / omega_ref(&arm)).sqrt();
            assert!((z - t).abs() < 6e-5, "I_h = {ih}: βL {z} vs {t}");
        }
    }
}

/// `(f_FE − f)/f` bound of the module docs for mode frequency `f` (Hz) on `mesh`.
fn fe_bound(arm: &Arm, mesh: &Mesh, f: f64) -> f64 {
    let w = f * TWO_PI;
    let beta = [arm.bare_section(), arm.patched_section()]
        .iter()
        .map(|s| (w * w * s.m / s.ei).sqrt().sqrt())
        .fold(0.0, f64::max);
    let h = mesh
        .nodes
        .windows(2)
        .map(|p| p[1] - p[0])
        .fold(0.0, f64::max);
    (beta * h).powi(4) / 720.0 + 1e-11
}

/// Every layout of the reference study's grid with `pairs` pairs at `step`.
fn layouts(study: &Study, pairs: usize, step: f64) -> Vec<Vec<f64>> {
    let grid = Grid::new(&study.arm, step, pairs, study.min_gap).unwrap();
    let mut idx = vec![0; pairs];
    let mut starts = vec![0.0; pairs];
    grid.unrank(0, &mut idx);
    let mut out = Vec::new();
    for r in 0..grid.count() {
        if r > 0 {
            grid.advance(&mut idx);
        }
        grid.starts(&idx, &mut starts);
        out.push(starts.clone());
    }
    out
}

#[test]
fn reference_sweeps_agree_with_exact_and_fe_works() {
    let study = Study::default();
    let arm = study.arm;
    let n = study.modes.count;
    let mut fe = ModalSolver::new();
    let mut worst = (0.0f64, 0.0f64);
    for (pairs, step) in [(2, 0.005), (3, 0.010)] {
        let rows = layouts(&study, pairs, step);
        assert!(rows.len() > 1000);
        for boundary in [Boundary::Clamped, Boundary::Hub] {
            let mut warm = TransferSolver::new();
            let mut hz = vec![0.0; n];
            let mut fe_hz = vec![0.0; n];
            for starts in &rows {
                let layout = Layout::new(starts.clone());
                warm.frequencies(&arm, &layout, boundary, &mut hz).unwrap();
                let ex = exact::frequencies(&arm, &layout, boundary, n).unwrap();
                fe.frequencies(&arm, &layout, boundary, 400, &mut fe_hz)
                    .unwrap();
                let mesh = Mesh::build(&arm, &layout, 400).unwrap();
                for k in 0..n {
                    let rel = (hz[k] - ex[k]).abs() / ex[k];
                    worst.0 = worst.0.max(rel);
                    assert!(rel < 1e-10, "{starts:?} {boundary:?} mode {k}: {rel:e}");
                    let d = (fe_hz[k] - hz[k]) / hz[k];
                    let bound = fe_bound(&arm, &mesh, hz[k]);
                    worst.1 = worst.1.max(d / bound);
                    assert!(
                        d > -1e-11 && d < bound,
                        "{starts:?} {boundary:?} mode {k}: FE {d:e}, bound {bound:e}"
                    );
                }
            }
        }
    }
    println!(
        "worst vs exact {:.2e}; worst FE error / bound {:.3}",
        worst.0, worst.1
    );
}

#[test]
fn warm_and_cold_starts_agree_works() {
    // The warm path (Newton from the extrapolated roots, certified by the count) against
    // the cold canonical-cell search, along the two-pair 5 mm sweep order: frequencies
    // to 1e-13 relative (both are roots to a few ε of a determinant whose rounding is
    // ≤ 200 ε, module docs) and shapes to 1e-6 of the largest |φ| (a warm shape is the
    // null vector at the last Newton iterate, which the quadratic stopping rule leaves
    // up to 1e-6 relative from the root, in practice ~1e-8; the shape moves by about
    // that relative amount). A cold solve is the same, bit for
    // bit, from a reset solver and a fresh one; fallbacks to the cold path are rare
    // (line starts at most) and the warm path needs far fewer passes.
    let study = Study::default();
    let xs: Vec<f64> = (0..20).map(|j| (j as f64 + 0.5) * 0.02).collect();
    let rows = layouts(&study, 2, 0.005);
    let lines = rows
        .windows(2)
        .filter(|w| w[1][0].to_bits() != w[0][0].to_bits())
        .count()
        + 1;
    for boundary in [Boundary::Clamped, Boundary::Hub] {
        let mut warm = TransferSolver::new();
        let mut reset = TransferSolver::new();
        let (mut a, mut b, mut c) = ([0.0; 3], [0.0; 3], [0.0; 3]);
        let (mut sa, mut sb, mut sc) = (vec![0.0; 60], vec![0.0; 60], vec![0.0; 60]);
        let (mut pw, mut pc) = (0, 0);
        let (mut worst_f, mut worst_s) = (0.0f64, 0.0f64);
        for starts in &rows {
            let layout = Layout::new(starts.clone());
            warm.frequencies_and_shapes(&study.arm, &layout, boundary, &xs, &mut a, &mut sa)
                .unwrap();
            pw += warm.last_passes();
            let mut cold = TransferSolver::new().with_warm_start(false);
            cold.frequencies_and_shapes(&study.arm, &layout, boundary, &xs, &mut b, &mut sb)
                .unwrap();
            pc += cold.last_passes();
            reset.reset();
            reset
                .frequencies_and_shapes(&study.arm, &layout, boundary, &xs, &mut c, &mut sc)
                .unwrap();
            for (x, y) in b.iter().zip(&c).chain(sb.iter().zip(&sc)) {
                assert_eq!(x.to_bits(), y.to_bits(), "{starts:?} {boundary:?}");
            }
            for k in 0..3 {
                let rel = (a[k] - b[k]).abs() / b[k];
                worst_f = worst_f.max(rel);
                assert!(rel < 1e-13, "{starts:?} {boundary:?} mode {k}: {rel:e}");
                let (p, q) = (&sa[k * 20..(k + 1) * 20], &sb[k * 20..(k + 1) * 20]);
                let scale = q.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                for (u, v) in p.iter().zip(q) {
                    worst_s = worst_s.max((u - v).abs() / scale);
                    assert!((u - v).abs() < 1e-6 * scale, "{starts:?} {boundary:?} {k}");
                }
            }
        }
        let n = rows.len();
        println!(
            "{boundary:?}: {n} layouts, {lines} lines; passes per layout warm {:.2} cold {:.2}; \
             fallbacks {}; worst warm/cold {worst_f:.2e} (frequency), {worst_s:.2e} (shape)",
            pw as f64 / n as f64,
            pc as f64 / n as f64,
            warm.fallbacks()
        );
        assert!(warm.fallbacks() <= lines, "{} fallbacks", warm.fallbacks());
        assert!(3 * pw < pc, "warm {pw} vs cold {pc}");
    }
}

#[test]
fn cold_solve_after_reset_does_not_depend_on_the_solve_before_works() {
    // A patch ending 0.25 mm from the tip (the 0.25 mm grid's last start but one): the
    // count is not monotone over several cells around the first root, so a cell search
    // started from the roots of an earlier layout (as a sweep chain's first solve once
    // did) landed next to the root, up to 4e-6 off, depending on that layout, and a
    // sweep's rows on two threads differed from one thread's. After a reset the solve
    // must be the fresh cold solve, bit for bit, whatever came before.
    let study = Study::default();
    let xs: Vec<f64> = (0..20).map(|j| (j as f64 + 0.5) * 0.02).collect();
    let before: Vec<Vec<f64>> = layouts(&study, 2, 0.005).into_iter().step_by(7).collect();
    for x in [[0.19225, 0.35975], [0.06425, 0.35975]] {
        let layout = Layout::new(x.to_vec());
        let (mut f0, mut s0) = ([0.0; 2], vec![0.0; 40]);
        TransferSolver::new()
            .frequencies_and_shapes(
                &study.arm,
                &layout,
                Boundary::Clamped,
                &xs,
                &mut f0,
                &mut s0,
            )
            .unwrap();
        for p in &before {
            let mut solver = TransferSolver::new();
            let (mut f, mut s) = ([0.0; 2], vec![0.0; 40]);
            let earlier = Layout::new(p.clone());
            solver
                .frequencies_and_shapes(
                    &study.arm,
                    &earlier,
                    Boundary::Clamped,
                    &xs,
                    &mut f,
                    &mut s,
                )
                .unwrap();
            solver.reset();
            solver
                .frequencies_and_shapes(&study.arm, &layout, Boundary::Clamped, &xs, &mut f, &mut s)
                .unwrap();
            for (a, b) in f.iter().zip(&f0).chain(s.iter().zip(&s0)) {
                assert_eq!(a.to_bits(), b.to_bits(), "{x:?} after {p:?}");
            }
        }
    }
}

#[test]
fn close_modes_are_not_skipped_works() {
    // Layouts with close or crowded modes: a heavy tip with a patch at the tip on the
    // hub, a very heavy tip mass and rotary inertia (clamped and hub). Six modes each;
    // every FE frequency (1000 elements) must match the transfer frequency of the same
    // index within the FE bound, and the count must be k − 1 just below root k and k
    // just above.
    let base = Arm::reference();
    let s = base.bare_section();
    let ml = s.m * base.beam.length;
    let ml3 = s.m * base.beam.length.powi(3);
    let mut cases = Vec::new();
    for (tip, rot, hub_j) in [
        (20.0 * ml, 0.5 * ml3, 0.05 * ml3),
        (1e3 * ml, 0.0, 1.0 * ml3),
        (50.0 * ml, 5.0 * ml3, 0.01 * ml3),
        (1e4 * ml, 1e2 * ml3, 1e3 * ml3),
    ] {
        let mut arm = base;
        arm.tip.mass = tip;
        arm.tip.rotary_inertia = rot;
        arm.hub.inertia = hub_j;
        for starts in [vec![0.36], vec![0.0, 0.32], vec![0.1, 0.2, 0.3]] {
            for b in [Boundary::Clamped, Boundary::Hub] {
                cases.push((arm, starts.clone(), b));
            }
        }
    }
    let mut min_ratio = f64::INFINITY;
    let mut fe = ModalSolver::new();
    let mut t = TransferSolver::new();
    for (arm, starts, b) in &cases {
        let layout = Layout::new(starts.clone());
        let mut hz = [0.0; 6];
        t.frequencies(arm, &layout, *b, &mut hz).unwrap();
        let mut fe_hz = [0.0; 6];
        fe.frequencies(arm, &layout, *b, 1000, &mut fe_hz).unwrap();
        let mesh = Mesh::build(arm, &layout, 1000).unwrap();
        for k in 0..6 {
            if k > 0 {
                min_ratio = min_ratio.min(hz[k] / hz[k - 1]);
            }
            let d = (fe_hz[k] - hz[k]) / hz[k];
            // 1000 elements: rounding of the FE solve ~1e-11 on the highest of these.
            let bound = fe_bound(arm, &mesh, hz[k]) + 1e-10;
            assert!(
                d > -1e-10 && d < bound,
                "{starts:?} {b:?} tip {} mode {k}: FE {d:e} bound {bound:e}",
                arm.tip.mass
            );
            let below = t
                .modes_below(arm, &layout, *b, hz[k] * (1.0 - 1e-9))
                .unwrap();
            let above = t
                .modes_below(arm, &layout, *b, hz[k] * (1.0 + 1e-9))
                .unwrap();
            assert_eq!((below, above), (k, k + 1), "{starts:?} {b:?} mode {k}");
        }
    }
    println!("smallest f_(k+1)/f_k among the cases: {min_ratio:.6}");
}

#[test]
fn close_modes_along_a_sweep_are_not_skipped_works() {
    // The warm path along rows of neighbouring layouts (the last pair moving by 2 mm)
    // on arms built to have close and crowded modes (heavy tips with rotary inertia, a
    // heavy hub), six modes: every warm root must be the cold root of the same index,
    // to 1e-11 relative (the heavy-tip determinants are the worst conditioned; a skipped
    // or repeated root would differ by at least the gap between modes, printed below).
    let base = Arm::reference();
    let s = base.bare_section();
    let ml = s.m * base.beam.length;
    let ml3 = s.m * base.beam.length.powi(3);
    let mut worst = 0.0f64;
    let mut min_ratio = f64::INFINITY;
    let (mut solves, mut fallbacks) = (0usize, 0usize);
    for (tip, rot, hub_j) in [
        (20.0 * ml, 0.5 * ml3, 0.05 * ml3),
        (1e3 * ml, 0.0, 1.0 * ml3),
        (50.0 * ml, 5.0 * ml3, 0.01 * ml3),
        (1e4 * ml, 1e2 * ml3, 1e3 * ml3),
    ] {
        let mut arm = base;
        arm.tip.mass = tip;
        arm.tip.rotary_inertia = rot;
        arm.hub.inertia = hub_j;
        for first in [vec![], vec![0.0], vec![0.1, 0.2]] {
            for b in [Boundary::Clamped, Boundary::Hub] {
                let mut warm = TransferSolver::new();
                let from = first.last().map_or(0.0, |a| a + 0.04);
                let mut a = from;
                while a <= 0.36 + 1e-12 {
                    let mut starts = first.clone();
                    starts.push(a);
                    let layout = Layout::new(starts.clone());
                    let (mut hw, mut hc) = ([0.0; 6], [0.0; 6]);
                    warm.frequencies(&arm, &layout, b, &mut hw).unwrap();
                    TransferSolver::new()
                        .frequencies(&arm, &layout, b, &mut hc)
                        .unwrap();
                    for k in 0..6 {
                        let rel = (hw[k] - hc[k]).abs() / hc[k];
                        worst = worst.max(rel);
                        assert!(rel < 1e-11, "{starts:?} {b:?} tip {tip} mode {k}: {rel:e}");
                        if k > 0 {
                            min_ratio = min_ratio.min(hc[k] / hc[k - 1]);
                        }
                    }
                    solves += 1;
                    a += 0.002;
                }
                fallbacks += warm.fallbacks();
            }
        }
    }
    println!(
        "{solves} warm solves, {fallbacks} fallbacks, worst warm/cold {worst:.2e}, \
         smallest f_(k+1)/f_k {min_ratio:.6}"
    );
}

/// A seeded xorshift in [0, 1).
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn shapes_match_fe_works() {
    // Random 1–3 pair layouts, both boundaries, 3 modes at 20 points: MAC against the FE
    // shapes (400 elements) ≥ 0.9999, and the values (same normalisation and sign) within
    // 1e-6 of the largest |φ| (FE shape error ~ (βh)⁴ ≈ 1e-8 for mode 3).
    let arm = Arm::reference();
    let xs: Vec<f64> = (0..20).map(|j| (j as f64 + 0.5) * 0.02).collect();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut fe = ModalSolver::new();
    let mut t = TransferSolver::new();
    let mut worst_mac = 1.0f64;
    for _ in 0..60 {
        let pairs = 1 + (uniform(&mut state) * 3.0) as usize;
        let mut starts = Vec::new();
        let mut a = 0.0;
        for p in 0..pairs {
            let room = 0.36 - a - 0.04 * (pairs - 1 - p) as f64;
            a += uniform(&mut state) * room * 0.5;
            starts.push(a);
            a += 0.04;
        }
        let layout = Layout::new(starts.clone());
        for b in [Boundary::Clamped, Boundary::Hub] {
            let (mut h1, mut h2) = ([0.0; 3], [0.0; 3]);
            let (mut s1, mut s2) = (vec![0.0; 60], vec![0.0; 60]);
            t.frequencies_and_shapes(&arm, &layout, b, &xs, &mut h1, &mut s1)
                .unwrap();
            fe.frequencies_and_shapes(&arm, &layout, b, 400, &xs, &mut h2, &mut s2)
                .unwrap();
            for k in 0..3 {
                let (p, q) = (&s1[k * 20..(k + 1) * 20], &s2[k * 20..(k + 1) * 20]);
                let m = mac(p, q);
                worst_mac = worst_mac.min(m);
                assert!(m >= 0.9999, "{starts:?} {b:?} mode {k}: MAC {m}");
                let scale = q.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                for (u, v) in p.iter().zip(q) {
                    assert!(
                        (u - v).abs() < 1e-6 * scale,
                        "{starts:?} {b:?} mode {k}: {u} vs {v}"
                    );
                }
            }
        }
    }
    println!("worst MAC {worst_mac:.15}");
}

#[test]
fn transfer_solver_captures_errors() {
    let arm = Arm::reference();
    let mut hz = [0.0; 2];
    let mut t = TransferSolver::new();
    // A pair past the tip.
    assert!(t
        .frequencies(&arm, &Layout::new(vec![0.39]), Boundary::Clamped, &mut hz)
        .is_err());
    // Non-finite data.
    let mut bad = arm;
    bad.tip.mass = f64::NAN;
    assert!(t
        .frequencies(&bad, &Layout::bare(), Boundary::Clamped, &mut hz)
        .is_err());
}
