//! Invariants of the FE model: assembly against an independent dense assembly, K and M
//! symmetric, M positive definite, banded solver against the dense faer solve, residual
//! and M-orthonormality, hub coupling against hand values and quadrature, shape evaluation.

use proptest::prelude::*;
use sfm_place::dynamics::hub_coupling;
use sfm_place::fe::{elements, modal_checks, Assembled, Mesh, ModalSolver};
use sfm_place::linalg::dense_generalized_eigen;
use sfm_place::model::{Arm, Boundary, Layout};

/// Layout of `p` pairs from gap weights in [0, 1] (fits, no overlap).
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

fn layouts() -> impl Strategy<Value = Vec<f64>> {
    (0usize..=4).prop_flat_map(|p| proptest::collection::vec(0.0f64..1.0, p + 1))
}

fn boundaries() -> impl Strategy<Value = Boundary> {
    prop_oneof![Just(Boundary::Clamped), Just(Boundary::Hub)]
}

/// Independent dense assembly (full DOFs of all nodes, θ last), then the free DOFs.
fn dense_reference(arm: &Arm, mesh: &Mesh, boundary: Boundary) -> (Vec<f64>, Vec<f64>, usize) {
    let nn = mesh.nodes.len();
    let nf = 2 * nn;
    let mut k = vec![0.0; nf * nf];
    let mut m = vec![0.0; nf * nf];
    for e in 0..mesh.elements() {
        let l = mesh.nodes[e + 1] - mesh.nodes[e];
        let ke = elements::stiffness(mesh.sections[e], l);
        let me = elements::mass(mesh.sections[e], l);
        for a in 0..4 {
            for b in 0..4 {
                k[(2 * e + a) * nf + 2 * e + b] += ke[a][b];
                m[(2 * e + a) * nf + 2 * e + b] += me[a][b];
            }
        }
    }
    m[(nf - 2) * nf + nf - 2] += arm.tip.mass;
    m[(nf - 1) * nf + nf - 1] += arm.tip.rotary_inertia;
    let free: Vec<usize> = (2..nf).collect();
    let hub = boundary == Boundary::Hub;
    let n = free.len() + usize::from(hub);
    let o = usize::from(hub);
    let mut kr = vec![0.0; n * n];
    let mut mr = vec![0.0; n * n];
    for (i, &fi) in free.iter().enumerate() {
        for (j, &fj) in free.iter().enumerate() {
            kr[(i + o) * n + j + o] = k[fi * nf + fj];
            mr[(i + o) * n + j + o] = m[fi * nf + fj];
        }
    }
    if hub {
        // M_θθ and M_θw by 5-point Gauss per element (exact for degree 9).
        let r = arm.hub.radius;
        let g5 = [
            (0.046_910_077_030_668, 0.118_463_442_528_095),
            (0.230_765_344_947_158, 0.239_314_335_249_683),
            (0.5, 0.284_444_444_444_444),
            (0.769_234_655_052_842, 0.239_314_335_249_683),
            (0.953_089_922_969_332, 0.118_463_442_528_095),
        ];
        let mut mtt = arm.hub.inertia;
        let mut mtw = vec![0.0; nf];
        for e in 0..mesh.elements() {
            let (xa, l) = (mesh.nodes[e], mesh.nodes[e + 1] - mesh.nodes[e]);
            for (xi, w) in g5 {
                let x = xa + xi * l;
                let (nshape, _, _) = elements::shape(l, xi);
                let f = mesh.sections[e].m * l * w;
                mtt += f * (r + x) * (r + x);
                for a in 0..4 {
                    mtw[2 * e + a] += f * (r + x) * nshape[a];
                }
            }
        }
        let ll = arm.beam.length;
        mtt += arm.tip.mass * (r + ll).powi(2) + arm.tip.rotary_inertia;
        mtw[nf - 2] += arm.tip.mass * (r + ll);
        mtw[nf - 1] += arm.tip.rotary_inertia;
        mr[0] = mtt;
        for (i, &fi) in free.iter().enumerate() {
            mr[i + 1] = mtw[fi];
            mr[(i + 1) * n] = mtw[fi];
        }
    }
    (kr, mr, n)
}

fn arm_with(tip_j: f64) -> Arm {
    let mut arm = Arm::reference();
    arm.tip.rotary_inertia = tip_j;
    arm
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(11), ..ProptestConfig::default() })]

    #[test]
    fn assembly_matches_dense_reference_works(w in layouts(), boundary in boundaries(), n in 3usize..40, tip_j in 0.0f64..1e-5) {
        let arm = arm_with(tip_j);
        let mesh = Mesh::build(&arm, &layout_from(&arm, &w), n).unwrap();
        let a = Assembled::new(&arm, &mesh, boundary);
        let (k, m) = (a.stiffness_dense(), a.mass_dense());
        let (kr, mr, dim) = dense_reference(&arm, &mesh, boundary);
        prop_assert_eq!(a.dim(), dim);
        let kmax = kr.iter().fold(0.0f64, |s, x| s.max(x.abs()));
        let mmax = mr.iter().fold(0.0f64, |s, x| s.max(x.abs()));
        for i in 0..dim {
            for j in 0..dim {
                // Same sums in a different order: rounding level relative to the largest entry.
                prop_assert!((k[i * dim + j] - kr[i * dim + j]).abs() <= 1e-13 * kmax);
                prop_assert!((m[i * dim + j] - mr[i * dim + j]).abs() <= 1e-13 * mmax);
                prop_assert!((kr[i * dim + j] - kr[j * dim + i]).abs() <= 1e-14 * kmax);
                prop_assert!((mr[i * dim + j] - mr[j * dim + i]).abs() <= 1e-14 * mmax);
            }
        }
        // M positive definite (Cholesky of the independent assembly succeeds).
        let mm = nalgebra::DMatrix::from_row_slice(dim, dim, &mr);
        prop_assert!(mm.cholesky().is_some());
        // Hub: K annihilates the rigid rotation θ = 1 (no stiffness on θ).
        if boundary == Boundary::Hub {
            prop_assert!((0..dim).all(|i| k[i * dim].abs() < 1e-300));
        }
    }

    #[test]
    fn banded_matches_dense_works(w in layouts(), boundary in boundaries(), tip_j in 0.0f64..1e-5) {
        let arm = arm_with(tip_j);
        let layout = layout_from(&arm, &w);
        let elements = 60;
        let modes = ModalSolver::new().solve(&arm, &layout, boundary, elements, 4).unwrap();
        let a = Assembled::new(&arm, &modes.mesh, boundary);
        let dense = dense_generalized_eigen(&a.stiffness_dense(), &a.mass_dense(), a.dim()).unwrap();
        let skip = usize::from(boundary == Boundary::Hub);
        for k in 0..4 {
            let lam = modes.omega[k].powi(2);
            let rel = (dense.values[k + skip] - lam).abs() / lam;
            // Dense Cholesky-reduced solve: accurate to ~1e-8 at 60 elements; bound 1e-6.
            prop_assert!(rel < 1e-6, "mode {} rel {:e}", k + 1, rel);
        }
        let c = modal_checks(&arm, &modes);
        // Backward error and M-orthonormality at rounding level (~1e-16 √N).
        prop_assert!(c.residual < 1e-13 && c.orthonormality < 1e-12, "{:?}", c);
        for k in 0..4 {
            // Sign convention: tip deflection positive.
            prop_assert!(modes.shape_at(k, arm.beam.length).w > 0.0);
        }
        if boundary == Boundary::Hub {
            // Vibration modes are M-orthogonal to the rigid rotation e_θ: M_θθ θ_k + M_θw w_k = 0.
            let mvec = a.mass_dense();
            for k in 0..4 {
                let mut s = mvec[0] * modes.hub_angle(k);
                for (i, v) in modes.nodal(k)[2..].iter().enumerate() {
                    s += mvec[i + 1] * v;
                }
                prop_assert!(s.abs() < 1e-12 * mvec[0].abs() * modes.hub_angle(k).abs().max(1.0));
            }
        }
    }
}

#[test]
fn modal_residuals_at_machine_level_works() {
    let arm = Arm::reference();
    let layout = Layout::new(vec![0.0, 0.255]);
    let mut solver = ModalSolver::new();
    for boundary in [Boundary::Clamped, Boundary::Hub] {
        for n in [100, 400] {
            let modes = solver.solve(&arm, &layout, boundary, n, 4).unwrap();
            let c = modal_checks(&arm, &modes);
            println!(
                "{boundary} {n} elements: residual {:.2e}, orthonormality {:.2e}, Lanczos steps {}, f = {:?} Hz",
                c.residual,
                c.orthonormality,
                solver.last_steps(),
                modes.frequencies_hz()
            );
            assert!(c.residual < 1e-13 && c.orthonormality < 1e-12);
            // The fast path gives the same numbers.
            let mut f = [0.0; 4];
            solver
                .frequencies(&arm, &layout, boundary, n, &mut f)
                .unwrap();
            for (a, b) in f.iter().zip(modes.frequencies_hz()) {
                assert!((a - b).abs() < 1e-14 * b);
            }
        }
    }
}

#[test]
fn hub_coupling_works() {
    let mut arm = Arm::reference();
    arm.tip.rotary_inertia = 2e-6;
    let modes = ModalSolver::new()
        .solve(&arm, &Layout::bare(), Boundary::Clamped, 50, 3)
        .unwrap();
    let hc = hub_coupling(&arm, &modes);
    let (r, l) = (arm.hub.radius, arm.beam.length);
    let m = arm.bare_section().m;
    let j0 = arm.hub.inertia
        + m * ((r + l).powi(3) - r.powi(3)) / 3.0
        + arm.tip.mass * (r + l).powi(2)
        + arm.tip.rotary_inertia;
    println!("J_0 = {:.12e} (hand {:.12e})", hc.j0, j0);
    assert!((hc.j0 - j0).abs() < 1e-13 * j0);
    // m_θq against composite Simpson quadrature of shape_at over each element (the
    // integrand is a quartic per element: Simpson with 8 panels per element has error
    // ~(h/8)⁴ relative, far below the 1e-9 bound).
    for k in 0..3 {
        let mut q = 0.0;
        for e in 0..modes.mesh.elements() {
            let (a, b) = (modes.mesh.nodes[e], modes.mesh.nodes[e + 1]);
            let panels = 8;
            let h = (b - a) / panels as f64;
            for p in 0..panels {
                let x0 = a + p as f64 * h;
                let f = |x: f64| m * (r + x) * modes.shape_at(k, x.min(b)).w;
                q += h / 6.0 * (f(x0) + 4.0 * f(x0 + 0.5 * h) + f(x0 + h));
            }
        }
        let tip = modes.shape_at(k, l);
        q += arm.tip.mass * (r + l) * tip.w + arm.tip.rotary_inertia * tip.slope;
        println!(
            "m_θq[{k}] = {:.12e} (quadrature {:.12e})",
            hc.m_theta_q[k], q
        );
        assert!((hc.m_theta_q[k] - q).abs() < 1e-9 * q.abs());
    }
}

#[test]
fn shape_at_works() {
    let arm = Arm::reference();
    let modes = ModalSolver::new()
        .solve(&arm, &Layout::new(vec![0.1]), Boundary::Hub, 40, 2)
        .unwrap();
    let nodes = &modes.mesh.nodes;
    for k in 0..2 {
        let v = modes.nodal(k);
        for (j, &x) in nodes.iter().enumerate() {
            let s = modes.shape_at(k, x);
            // Nodal interpolation is exact.
            assert!((s.w - v[2 * j]).abs() < 1e-14 * v.iter().fold(0.0f64, |a, b| a.max(b.abs())));
            assert!(
                (s.slope - v[2 * j + 1]).abs()
                    < 1e-9 * v.iter().fold(0.0f64, |a, b| a.max(b.abs()))
            );
        }
        // Inside an element: central differences of w and w' match w' and w''
        // (O(δ²) error on cubic / quadratic pieces).
        let x = 0.5 * (nodes[7] + nodes[8]);
        let d = 1e-5;
        let s = modes.shape_at(k, x);
        let fd1 = (modes.shape_at(k, x + d).w - modes.shape_at(k, x - d).w) / (2.0 * d);
        let fd2 = (modes.shape_at(k, x + d).slope - modes.shape_at(k, x - d).slope) / (2.0 * d);
        assert!((fd1 - s.slope).abs() < 1e-6 * s.slope.abs().max(1.0));
        assert!((fd2 - s.curvature).abs() < 1e-5 * s.curvature.abs().max(1.0));
        // Root clamped in the rotating frame.
        assert!(modes.shape_at(k, 0.0).w.abs() < 1e-300);
    }
}
