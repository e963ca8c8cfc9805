//! Riccati / LQR timing on modal fast subsystems like the reference one (docs/control.md,
//! *Riccati equation and gain*): `Â = [[0, I], [−Ω², 0]]`, three inputs (torque + two
//! pairs), ZOH at 2 kHz,
//! `Q = diag(350000, 10000, …)`, `R = diag(2, 3, 3)`. Sizes: 2 modes (4 states, the
//! reference fast subsystem), 5 and 10 modes.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{DMatrix, DVector};
use sfm_place::control::{dlqr, lqr, zoh, LqrGain};
use sfm_place::Result;

/// `(A, B, Q, R)` of an LQR problem.
type Problem = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// [`dlqr`] or [`lqr`].
type Solver = fn(&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>) -> Result<LqrGain>;

/// Continuous `Â = [[0, I], [−Ω², 0]]` and `B̂` with rows `input(k)` at the modal rates of
/// `modes` modes (clamped-beam-like spacing f_k ∝ (2k + 1)², f_1 = 12 Hz).
fn modal_system(modes: usize, input: impl Fn(usize) -> [f64; 3]) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = modes;
    let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
    let mut b = DMatrix::<f64>::zeros(2 * n, 3);
    for k in 0..n {
        let omega = 2.0 * std::f64::consts::PI * 12.0 * ((2 * k + 1) as f64).powi(2);
        a[(k, n + k)] = 1.0;
        a[(n + k, k)] = -omega * omega;
        for (j, v) in input(k).into_iter().enumerate() {
            b[(n + k, j)] = v;
        }
    }
    (a, b)
}

/// The weights `Q = diag(350000/35^k …, 1000/10^k …)`, `R = diag(2, 3, 3)`.
fn weights(modes: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = modes;
    let mut qd = Vec::with_capacity(2 * n);
    for k in 0..2 * n {
        qd.push(if k < n {
            350000.0 / 35f64.powi(k as i32)
        } else {
            1000.0 / 10f64.powi((k - n) as i32)
        });
    }
    let q = DMatrix::from_diagonal(&DVector::from_vec(qd));
    let r = DMatrix::from_diagonal(&DVector::from_vec(vec![2.0, 3.0, 3.0]));
    (q, r)
}

/// The sampled fast subsystem (ZOH at 2 kHz) with alternating input signs and its weights.
fn fast_subsystem(modes: usize) -> Problem {
    let (a, b) = modal_system(modes, |k| {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        [sign * 30.0, 2e-3 / (k + 1) as f64, -1.5e-3 * sign]
    });
    let (ad, bd) = zoh(&a, &b, 5e-4);
    let (q, r) = weights(modes);
    (ad, bd, q, r)
}

/// The continuous fast subsystem with equal inputs on every mode and its weights.
fn continuous_subsystem(modes: usize) -> Problem {
    let (a, b) = modal_system(modes, |_| [30.0, 2e-3, -1.5e-3]);
    let (q, r) = weights(modes);
    (a, b, q, r)
}

/// One criterion group `name` timing `solve` on `system(modes)` for each size in `modes`.
fn bench_solver(
    c: &mut Criterion,
    name: &str,
    modes: &[usize],
    system: fn(usize) -> Problem,
    solve: Solver,
) {
    let mut group = c.benchmark_group(name);
    for &m in modes {
        let (a, b, q, r) = system(m);
        group.bench_with_input(BenchmarkId::from_parameter(2 * m), &m, |bench, _| {
            bench
                .iter(|| solve(black_box(&a), black_box(&b), black_box(&q), black_box(&r)).unwrap())
        });
    }
    group.finish();
}

fn bench_lqr(c: &mut Criterion) {
    bench_solver(c, "dlqr", &[2, 5, 10], fast_subsystem, dlqr);
    bench_solver(c, "lqr_continuous", &[2, 5], continuous_subsystem, lqr);
}

criterion_group!(benches, bench_lqr);
criterion_main!(benches);
