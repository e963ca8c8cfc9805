//! Stepped beam: FE against the exact transfer-matrix solution, full-length patch against
//! the uniform closed form, and the O(h⁴) mesh convergence of the Hermite cubic element.
//!
//! Reference: transfer-matrix method (Pestel & Leckie 1963), implemented independently of
//! the FE in `sfm_place::fe::exact`; uniform cantilever βₙL from Rao (2019) §11.5.
//! Geometry: the reference arm of docs/model.md, *Reference arm* (tip mass 0.03 kg, J_h =
//! 2.5e-4, r = 0.0175) with random layouts of 1–4 pairs; clamped and hub boundaries.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use sfm_place::fe::{exact, ModalSolver};
use sfm_place::model::{Arm, Boundary, Layout};

/// Layout of `p` pairs from gap weights in [0, 1]: starts fit on the beam, no overlap.
fn layout_from(arm: &Arm, weights: &[f64]) -> Layout {
    let p = weights.len() - 1;
    let lp = arm.actuator.length;
    let free = arm.beam.length - p as f64 * lp;
    let total: f64 = weights.iter().sum::<f64>() + 1e-3;
    let mut a = 0.0;
    let mut starts = Vec::new();
    for w in &weights[..p] {
        a += free * w / total;
        starts.push(a);
        a += lp;
    }
    Layout::new(starts)
}

#[test]
fn fe_matches_exact_on_random_layouts_works() {
    let arm = Arm::reference();
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: 24,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    );
    let strategy = (1usize..=4)
        .prop_flat_map(|p| proptest::collection::vec(0.0f64..1.0, p + 1))
        .prop_flat_map(|w| {
            (
                Just(w),
                prop_oneof![Just(Boundary::Clamped), Just(Boundary::Hub)],
            )
        });
    let solver = std::cell::RefCell::new(ModalSolver::new());
    let worst = std::cell::RefCell::new([0.0f64; 3]);
    runner
        .run(&strategy, |(weights, boundary)| {
            let layout = layout_from(&arm, &weights);
            let fe = solver
                .borrow_mut()
                .solve(&arm, &layout, boundary, 160, 3)
                .unwrap()
                .frequencies_hz();
            let ex = exact::frequencies(&arm, &layout, boundary, 3).unwrap();
            for k in 0..3 {
                let rel = (fe[k] - ex[k]).abs() / ex[k];
                let w = &mut worst.borrow_mut()[k];
                *w = w.max(rel);
                // Modes 1–2: discretisation error at 160 elements ≲ 1e-9 (docs/model.md,
                // *Accuracy and checks*), bound 1e-8. Mode 3: ≈ 3e-9 on the reference
                // layout, bound 1e-7.
                let tol = if k < 2 { 1e-8 } else { 1e-7 };
                prop_assert!(
                    rel < tol,
                    "{boundary} {:?} mode {}: fe {} exact {} rel {rel:e}",
                    layout.starts(),
                    k + 1,
                    fe[k],
                    ex[k]
                );
            }
            Ok(())
        })
        .unwrap();
    println!(
        "worst FE/exact relative difference (modes 1..3): {:?}",
        worst.borrow()
    );
}

#[test]
fn full_length_patch_works() {
    let mut arm = Arm::reference();
    arm.tip.mass = 0.0;
    arm.actuator.length = arm.beam.length;
    let s = arm.patched_section();
    let l = arm.beam.length;
    let fe = ModalSolver::new()
        .solve(&arm, &Layout::new(vec![0.0]), Boundary::Clamped, 160, 3)
        .unwrap()
        .frequencies_hz();
    for (k, bl) in [1.875104068711961f64, 4.694091132974175, 7.854757438237613]
        .iter()
        .enumerate()
    {
        let f = bl * bl * (s.ei / (s.m * l.powi(4))).sqrt() / (2.0 * std::f64::consts::PI);
        let rel = (fe[k] - f).abs() / f;
        println!(
            "full-length patch f{} = {:.10} Hz, closed form {:.10}, rel {rel:.2e}",
            k + 1,
            fe[k],
            f
        );
        // Discretisation error at 160 elements, < 1e-8 for modes 1–3.
        assert!(rel < 1e-7);
    }
}

#[test]
fn mesh_convergence_is_fourth_order_works() {
    // Pairs at 0 and 0.2 m: all break points are multiples of L/10, so the meshes of
    // 10, 20, 40, 80 elements are uniform and nested.
    let arm = Arm::reference();
    let layout = Layout::new(vec![0.0, 0.2]);
    for boundary in [Boundary::Clamped, Boundary::Hub] {
        let ex = exact::frequencies(&arm, &layout, boundary, 2).unwrap();
        let mut solver = ModalSolver::new();
        let err: Vec<f64> = [10, 20, 40, 80]
            .iter()
            .map(|&n| {
                let f = solver
                    .solve(&arm, &layout, boundary, n, 2)
                    .unwrap()
                    .frequencies_hz();
                (f[1] - ex[1]) / ex[1]
            })
            .collect();
        let ratios: Vec<f64> = err.windows(2).map(|w| w[0] / w[1]).collect();
        println!("{boundary}: f2 errors {err:?}, ratios {ratios:.3?}");
        for r in ratios {
            // Eigenvalue error O(h⁴): ratio 16 per halving, asymptotically.
            assert!((r - 16.0).abs() < 1.0, "ratio {r}");
        }
    }
}
