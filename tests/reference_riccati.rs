//! Riccati, LQR, matrix exponential, Lyapunov and Hac–Liu index against closed forms and
//! independent computations.
//!
//! Cases:
//! - scalar CARE / DARE: `P` from the quadratics `b²P²/r − 2aP − q = 0` and
//!   `b²P² − (a²r − r + qb²)P − qr = 0` (positive root);
//! - continuous double integrator `A = [[0, 1], [0, 0]]`, `B = [0; 1]`, `Q = I`, `R = 1`:
//!   `P = [[√3, 1], [1, √3]]`, `K = [1, √3]`;
//! - discrete double integrator (ZOH, h = 0.1): against value iteration
//!   `P ← Q + AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA` from `P = 0` run to a fixed point;
//! - seeded random stabilisable systems, n = 2…8, m = 1…3;
//! - two undamped oscillators with one unreachable (NotStabilisable naming it);
//! - expm: rotation generator, nilpotent, diagonal, `e^A e^{−A} = I`; ZOH of the double
//!   integrator `A_d = [[1, h], [0, 1]]`, `B_d = [h²/2; h]`;
//! - one damped mode: `W_c = g²/(4ζω³) diag(1, ω²)` (hand solution of the 2×2 Lyapunov
//!   equation: (1,1) gives w12 = 0, (1,2) w22 = ω² w11, (2,2) w22 = g²/(4ζω)).
//!
//! Run with `--nocapture` to see the measured residuals and iteration counts.

use nalgebra::{Complex, DMatrix};
use sfm_place::control::{
    care_residual, controllability_gramian, dare_residual, dlqr, eigenvalues, expm, hac_liu_index,
    lqr, solve_care, solve_dare, solve_lyapunov, spectral_abscissa, spectral_radius, zoh,
    ModalGramian,
};
use sfm_place::Error;

/// Minimal seeded generator (PCG-style LCG), uniform in [−1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.next())
    }
}

fn m1(v: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, v)
}

fn double_integrator() -> (DMatrix<f64>, DMatrix<f64>) {
    (
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
    )
}

/// Two undamped oscillators ω = 1, 3 in states [q1, q2, q1', q2'].
fn oscillator_pair() -> DMatrix<f64> {
    let mut a = DMatrix::zeros(4, 4);
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    a[(2, 0)] = -1.0;
    a[(3, 1)] = -9.0;
    a
}

fn assert_spd(p: &DMatrix<f64>, what: &str) {
    let asym = (p - p.transpose()).norm() / p.norm();
    assert!(asym < 1e-14, "{what}: asymmetry {asym:e}");
    let min = p.symmetric_eigenvalues().min();
    assert!(min > 0.0, "{what}: smallest eigenvalue {min:e}");
}

#[test]
fn scalar_care_closed_form_works() {
    // Tolerance 1e-12 relative: the closed form is exact to a few ε; the SDA + Newton result
    // has residual ~1e-16.
    let cases: [(f64, f64, f64, f64); 4] = [
        (1.0, 1.0, 1.0, 1.0),
        (-2.0, 0.5, 3.0, 0.1),
        (5.0, 2.0, 0.0, 1.0), // Q = 0, unstable: P mirrors the pole
        (-0.01, 1.0, 1e4, 1e-2),
    ];
    for &(a, b, q, r) in &cases {
        let exact = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        let sol = solve_care(&m1(a), &m1(b), &m1(q), &m1(r)).unwrap();
        let err = (sol.p[(0, 0)] - exact).abs() / exact.abs().max(1e-300);
        println!("scalar CARE a={a} b={b} q={q} r={r}: P={:.15e} rel err {err:.1e} residual {:.1e} iters {}", sol.p[(0, 0)], sol.residual, sol.iterations);
        assert!(err < 1e-12, "a={a}: P = {} vs {exact}", sol.p[(0, 0)]);
        assert!(sol.residual < 1e-9);
    }
}

#[test]
fn scalar_dare_closed_form_works() {
    let cases: [(f64, f64, f64, f64); 5] = [
        (2.0, 1.0, 1.0, 1.0),
        (2.0, 1.0, 0.0, 1.0), // Q = 0, unstable: P = 3 (regularised start + Hewer steps)
        (0.5, 0.3, 2.0, 0.7),
        (1.0, 1.0, 1.0, 1.0), // marginal open loop
        (-1.5, 0.01, 1.0, 1.0),
    ];
    for &(a, b, q, r) in &cases {
        let c = a * a * r - r + q * b * b;
        let exact = (c + (c * c + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        let sol = solve_dare(&m1(a), &m1(b), &m1(q), &m1(r)).unwrap();
        let err = (sol.p[(0, 0)] - exact).abs() / exact;
        println!("scalar DARE a={a} b={b} q={q} r={r}: P={:.15e} rel err {err:.1e} residual {:.1e} iters {}", sol.p[(0, 0)], sol.residual, sol.iterations);
        // 1e-12 relative (see scalar_care_closed_form_works).
        assert!(err < 1e-12, "a={a}: P = {} vs {exact}", sol.p[(0, 0)]);
    }
}

#[test]
fn double_integrator_care_works() {
    let (a, b) = double_integrator();
    let lq = lqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1)).unwrap();
    let s3 = 3f64.sqrt();
    let exact = DMatrix::from_row_slice(2, 2, &[s3, 1.0, 1.0, s3]);
    let err = (&lq.p - &exact).norm();
    let sol = solve_care(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1)).unwrap();
    println!(
        "double integrator CARE: |P − exact| = {err:.1e}, residual {:.1e}, iterations {}",
        lq.residual, sol.iterations
    );
    // 1e-13 absolute on entries of size ~1.7: a few ε.
    assert!(err < 1e-13);
    assert!((lq.k[(0, 0)] - 1.0).abs() < 1e-13 && (lq.k[(0, 1)] - s3).abs() < 1e-13);
    // Pin the iteration count (SDA doublings + Newton steps) against silent regressions.
    assert!(sol.iterations <= 12, "iterations {}", sol.iterations);
}

#[test]
fn double_integrator_dare_matches_value_iteration_works() {
    let (ac, bc) = double_integrator();
    let h = 0.1;
    let (a, b) = zoh(&ac, &bc, h);
    let q = DMatrix::identity(2, 2);
    let r = m1(1.0);
    let lq = dlqr(&a, &b, &q, &r).unwrap();
    // Value iteration (independent: plain fixed-point recursion of the Bellman equation).
    let mut p = DMatrix::<f64>::zeros(2, 2);
    let mut sweeps = 0;
    loop {
        let s = &r + b.transpose() * &p * &b;
        let k = s.lu().solve(&(b.transpose() * &p * &a)).unwrap();
        let next = &q + a.transpose() * &p * &a - a.transpose() * &p * &b * k;
        let change = (&next - &p).norm();
        p = next;
        sweeps += 1;
        if change < 1e-14 * p.norm() || sweeps > 200_000 {
            break;
        }
    }
    let err = (&lq.p - &p).norm() / p.norm();
    println!("double integrator DARE (h = 0.1): |P_sda − P_vi|/|P| = {err:.1e} after {sweeps} value-iteration sweeps; residual {:.1e}; ρ(A − BK) = {:.6}", lq.residual, spectral_radius(&(&a - &b * &lq.k)));
    // 1e-10: value iteration converges linearly and stops at a step of 1e-14 ‖P‖ relative,
    // leaving an error ≈ step/(1 − ρ²) with ρ(A − BK) ≈ 0.9.
    assert!(err < 1e-10);
    assert!(lq.residual < 1e-9);
    assert!(dare_residual(&a, &b, &q, &r, &lq.p) < 1e-9);
    assert_spd(&lq.p, "double integrator DARE");
}

#[test]
fn random_stabilisable_systems_work() {
    let mut rng = Lcg(20240611);
    let mut worst_care = 0.0f64;
    let mut worst_dare = 0.0f64;
    let mut max_it = (0usize, 0usize);
    for case in 0..60 {
        let n = 2 + case % 7;
        let m = 1 + case % 3;
        // Random A (some open-loop unstable), random B: generically controllable.
        let a = rng.matrix(n, n) * 1.5;
        let b = rng.matrix(n, m);
        let cq = rng.matrix(n, n);
        let q = &cq * cq.transpose() + DMatrix::identity(n, n) * 1e-3;
        let cr = rng.matrix(m, m);
        let r = &cr * cr.transpose() + DMatrix::identity(m, m) * 0.5;

        let c = solve_care(&a, &b, &q, &r).unwrap_or_else(|e| panic!("case {case}: {e}"));
        assert!(
            c.residual < 1e-9,
            "case {case}: CARE residual {:e}",
            c.residual
        );
        assert!(care_residual(&a, &b, &q, &r, &c.p) < 1e-9);
        assert_spd(&c.p, "CARE");
        let k = lqr(&a, &b, &q, &r).unwrap().k;
        let abscissa = spectral_abscissa(&(&a - &b * &k));
        assert!(
            abscissa < 0.0,
            "case {case}: closed-loop abscissa {abscissa}"
        );
        worst_care = worst_care.max(c.residual);
        max_it.0 = max_it.0.max(c.iterations);

        // Discrete: scale A so that some cases are unstable (ρ up to 1.6).
        let ad = &a * (0.4 + 1.2 * (case as f64 / 59.0) / spectral_radius(&a).max(1e-3));
        let d = solve_dare(&ad, &b, &q, &r).unwrap_or_else(|e| panic!("case {case}: {e}"));
        assert!(
            d.residual < 1e-9,
            "case {case}: DARE residual {:e}",
            d.residual
        );
        assert_spd(&d.p, "DARE");
        let kd = dlqr(&ad, &b, &q, &r).unwrap().k;
        let rho = spectral_radius(&(&ad - &b * &kd));
        assert!(rho < 1.0, "case {case}: closed-loop ρ {rho}");
        worst_dare = worst_dare.max(d.residual);
        max_it.1 = max_it.1.max(d.iterations);
    }
    println!("60 random systems (n = 2…8, m = 1…3): worst CARE residual {worst_care:.1e} (max {} iterations), worst DARE residual {worst_dare:.1e} (max {} iterations)", max_it.0, max_it.1);
}

#[test]
fn unreachable_oscillator_captures_errors() {
    let a = oscillator_pair();
    let mut b = DMatrix::zeros(4, 2);
    b[(2, 0)] = 1.0; // force on mode 1
    b[(2, 1)] = -0.5; // second input also only on mode 1
    let q = DMatrix::identity(4, 4);
    let r = DMatrix::identity(2, 2);
    let err = solve_care(&a, &b, &q, &r).unwrap_err();
    let Error::NotStabilisable { reason } = &err else {
        panic!("wrong error {err}")
    };
    println!("CARE: {reason}");
    // Names λ = 3i and a state of mode 2 (index 1 or 3).
    let ev = eigenvalues(&a).unwrap();
    let idx = ev
        .iter()
        .position(|l| (l - Complex::new(0.0, 3.0)).norm() < 1e-12)
        .unwrap();
    assert!(reason.contains(&format!("eigenvalue #{idx} ")), "{reason}");
    assert!(reason.contains("3.000000e0i"), "{reason}");
    assert!(
        reason.contains("state 1") || reason.contains("state 3"),
        "{reason}"
    );
    assert!(
        !reason.contains("1.000000e0i"),
        "mode 1 is reachable: {reason}"
    );

    // The same in discrete time after ZOH.
    let (ad, bd) = zoh(&a, &b, 0.01);
    let err = dlqr(&ad, &bd, &q, &r).unwrap_err();
    let Error::NotStabilisable { reason } = &err else {
        panic!("wrong error {err}")
    };
    println!("DARE: {reason}");
    assert!(
        reason.contains("state 1") || reason.contains("state 3"),
        "{reason}"
    );

    // Detectability: reachable but an undamped mode unweighted (Q = 0) → no stabilising P.
    let mut b2 = b.clone();
    b2[(3, 1)] = 1.0;
    let err = solve_care(&a, &b2, &DMatrix::zeros(4, 4), &r).unwrap_err();
    assert!(matches!(err, Error::NotStabilisable { .. }), "{err}");
    // With both modes reached and weighted it works.
    let ok = solve_care(&a, &b2, &q, &r).unwrap();
    assert!(ok.residual < 1e-9);
}

#[test]
fn bad_weights_capture_errors() {
    let (a, b) = double_integrator();
    let q = DMatrix::identity(2, 2);
    for r in [m1(0.0), m1(-1.0), m1(f64::NAN)] {
        let e = solve_care(&a, &b, &q, &r).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidParameter { key, .. } if key == "control.lqr.r"),
            "{e}"
        );
        let e = solve_dare(&a, &b, &q, &r).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidParameter { key, .. } if key == "control.lqr.r"),
            "{e}"
        );
    }
    let q_bad = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    let e = solve_care(&a, &b, &q_bad, &m1(1.0)).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidParameter { key, .. } if key == "control.lqr.q"),
        "{e}"
    );
}

#[test]
fn expm_closed_forms_work() {
    // Rotation generator: e^{[[0, −t], [t, 0]]} = [[cos, −sin], [sin, cos]]. Tolerance
    // 1e-14 absolute (entries ≤ 1; scaling and squaring adds ~s ε).
    for t in [0.1, 1.0, 3.0, 10.0, 100.0] {
        let e = expm(&DMatrix::from_row_slice(2, 2, &[0.0, -t, t, 0.0]));
        let exact = DMatrix::from_row_slice(2, 2, &[t.cos(), -t.sin(), t.sin(), t.cos()]);
        let err = (&e - &exact).amax();
        // The error of e^{tJ} grows like t ε (condition number of the rotation angle).
        assert!(err < 1e-15 * (4.0 + 4.0 * t), "t = {t}: {err:e}");
    }
    // Nilpotent N (N³ = 0): e^N = I + N + N²/2 exactly.
    let n = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, -3.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0]);
    let exact = DMatrix::identity(3, 3) + &n + &n * &n * 0.5;
    assert!((expm(&n) - exact).amax() < 1e-14 * 10.0);
    // Diagonal in a rotated basis: V diag(d) V⁻¹ → V diag(e^d) V⁻¹.
    let v = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]);
    let vi = v.clone().try_inverse().unwrap();
    let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-1.0, 2.0]));
    let ed = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
        (-1f64).exp(),
        2f64.exp(),
    ]));
    let err = (expm(&(&v * d * &vi)) - &v * ed * &vi).amax();
    assert!(err < 1e-14 * 10.0, "{err:e}");
    // e^A e^{−A} = I for random A of growing norm (tolerance grows with ‖A‖: the products
    // amplify the relative errors of the factors by κ(e^A) ≤ e^{2‖A‖}).
    let mut rng = Lcg(99);
    for (n, scale) in [(3, 0.01), (5, 1.0), (8, 3.0), (6, 8.0)] {
        let a = rng.matrix(n, n) * scale;
        let prod = expm(&a) * expm(&(-&a));
        let err = (prod - DMatrix::<f64>::identity(n, n)).amax();
        let tol = 1e-14 * (1.0 + a.norm()).powi(2) * (2.0 * a.norm()).exp().sqrt();
        println!(
            "e^A e^-A − I: n={n} ‖A‖_F={:.2}: {err:.1e} (tol {tol:.1e})",
            a.norm()
        );
        assert!(err < tol, "n = {n}, scale {scale}: {err:e}");
    }
}

#[test]
fn zoh_double_integrator_works() {
    let (a, b) = double_integrator();
    for h in [1e-4, 5e-4, 0.1, 2.0] {
        let (ad, bd) = zoh(&a, &b, h);
        let ad_exact = DMatrix::from_row_slice(2, 2, &[1.0, h, 0.0, 1.0]);
        let bd_exact = DMatrix::from_row_slice(2, 1, &[h * h / 2.0, h]);
        // 4 ε relative to the largest entry.
        assert!(
            (&ad - ad_exact).amax() < 4.0 * f64::EPSILON * (1.0 + h),
            "h = {h}"
        );
        assert!(
            (&bd - &bd_exact).amax() < 4.0 * f64::EPSILON * bd_exact.amax(),
            "h = {h}"
        );
    }
    // Damped oscillator: A_d against expm directly and B_d = A⁻¹(A_d − I)B (A invertible).
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -400.0, -2.0]);
    let (ad, bd) = zoh(&a, &b, 5e-4);
    assert!((&ad - expm(&(&a * 5e-4))).amax() < 1e-15);
    let bd2 = a.clone().try_inverse().unwrap() * (&ad - DMatrix::identity(2, 2)) * &b;
    assert!((&bd - bd2).amax() < 1e-12 * bd.amax(), "{bd}");
}

#[test]
fn lyapunov_and_hac_liu_work() {
    // One damped mode: hand solution W = g²/(4ζω³) diag(1, ω²).
    for &(w, z, g) in &[(10.0, 0.02, 0.5), (1.0, 0.7, 2.0), (300.0, 0.005, 1e-3)] {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * z * w]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, g]);
        let wc = controllability_gramian(&a, &b).unwrap();
        let w11 = g * g / (4.0 * z * w * w * w);
        let exact = DMatrix::from_row_slice(2, 2, &[w11, 0.0, 0.0, w11 * w * w]);
        let err = (&wc - &exact).amax() / exact.amax();
        // 1e-11 relative: Bartels–Stewart error ~ ε κ(A), κ ≈ ω²/(2ζω) here up to 3e4.
        assert!(err < 1e-11, "ω = {w}: {err:e}\n{wc}\n{exact}");
        let r = &a * &wc + &wc * a.transpose() + &b * b.transpose();
        assert!(r.amax() < 1e-14 * (b.amax().powi(2) + 2.0 * a.amax() * wc.amax()));
        let idx = hac_liu_index(&[w], &[z], &DMatrix::from_element(1, 1, g)).unwrap();
        let exact_idx = (w11 + w11 * w * w) * (w11 * w11 * w * w).sqrt();
        assert!(
            (idx / exact_idx - 1.0).abs() < 1e-12,
            "{idx} vs {exact_idx}"
        );
    }
    // Two modes, one input: index from the general Lyapunov solve equals the structured one.
    let (om, ze) = ([20.0, 120.0], [0.01, 0.02]);
    let g = DMatrix::from_row_slice(2, 1, &[0.4, -0.9]);
    let mut a = DMatrix::zeros(4, 4);
    let mut b = DMatrix::zeros(4, 1);
    for k in 0..2 {
        a[(k, 2 + k)] = 1.0;
        a[(2 + k, k)] = -om[k] * om[k];
        a[(2 + k, 2 + k)] = -2.0 * ze[k] * om[k];
        b[(2 + k, 0)] = g[(k, 0)];
    }
    let wc = solve_lyapunov(&a, &(&b * b.transpose())).unwrap();
    let eig = wc.symmetric_eigenvalues();
    let direct = eig.sum() * eig.product().powf(0.25);
    let idx = ModalGramian::new(&om, &ze).unwrap().hac_liu_index(&g);
    assert!((idx / direct - 1.0).abs() < 1e-9, "{idx} vs {direct}");
    // A pair that does not reach mode 2 gives index 0 (a zero Gramian eigenvalue).
    let g0 = DMatrix::from_row_slice(2, 1, &[0.4, 0.0]);
    assert!(hac_liu_index(&om, &ze, &g0).unwrap().abs() < 1e-300);
}

#[test]
fn hac_liu_captures_errors() {
    let g = DMatrix::from_element(2, 1, 1.0);
    for zeta in [[0.01, 0.0], [0.01, -0.1], [f64::NAN, 0.1]] {
        let e = hac_liu_index(&[1.0, 2.0], &zeta, &g).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidParameter { key, .. } if key == "damping.ratio"),
            "{e}"
        );
    }
}
