//! Riccati / LQR timing on modal fast subsystems like the reference one (SPEC §5):
//! `Â = [[0, I], [−Ω², 0]]`, three inputs (torque + two pairs), ZOH at 2 kHz,
//! `Q = diag(350000, 10000, …)`, `R = diag(2, 3, 3)`. Sizes: 2 modes (4 states, the
//! reference fast subsystem), 5 and 10 modes.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{DMatrix, DVector};
use sfm_place::control::{dlqr, lqr, zoh};

fn fast_subsystem(modes: usize) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = modes;
    let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
    let mut b = DMatrix::<f64>::zeros(2 * n, 3);
    for k in 0..n {
        // Clamped-beam-like spacing f_k ∝ (2k + 1)², f_1 = 12 Hz.
        let omega = 2.0 * std::f64::consts::PI * 12.0 * ((2 * k + 1) as f64).powi(2);
        a[(k, n + k)] = 1.0;
        a[(n + k, k)] = -omega * omega;
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        b[(n + k, 0)] = sign * 30.0;
        b[(n + k, 1)] = 2e-3 / (k + 1) as f64;
        b[(n + k, 2)] = -1.5e-3 * sign;
    }
    let (ad, bd) = zoh(&a, &b, 5e-4);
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
    (ad, bd, q, r)
}

fn bench_lqr(c: &mut Criterion) {
    let mut group = c.benchmark_group("dlqr");
    for modes in [2usize, 5, 10] {
        let (a, b, q, r) = fast_subsystem(modes);
        group.bench_with_input(
            BenchmarkId::from_parameter(2 * modes),
            &modes,
            |bench, _| {
                bench.iter(|| {
                    dlqr(black_box(&a), black_box(&b), black_box(&q), black_box(&r)).unwrap()
                })
            },
        );
    }
    group.finish();
    let mut group = c.benchmark_group("lqr_continuous");
    for modes in [2usize, 5] {
        let n = modes;
        let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
        let mut b = DMatrix::<f64>::zeros(2 * n, 3);
        for k in 0..n {
            let omega = 2.0 * std::f64::consts::PI * 12.0 * ((2 * k + 1) as f64).powi(2);
            a[(k, n + k)] = 1.0;
            a[(n + k, k)] = -omega * omega;
            b[(n + k, 0)] = 30.0;
            b[(n + k, 1)] = 2e-3;
            b[(n + k, 2)] = -1.5e-3;
        }
        let (_, _, q, r) = fast_subsystem(modes);
        group.bench_with_input(
            BenchmarkId::from_parameter(2 * modes),
            &modes,
            |bench, _| {
                bench.iter(|| {
                    lqr(black_box(&a), black_box(&b), black_box(&q), black_box(&r)).unwrap()
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench_lqr);
criterion_main!(benches);
