//! One sweep row (the last pair moving at 1 mm steps, the others packed at the root, as
//! the sweep evaluates them) through the frequency evaluator's path: 2 modes plus the 20
//! MAC shape points, per layout. `warm`: the transfer solver carried along the row (Newton
//! from the extrapolated roots, certified by the count: the sweep's path); `cold`: the
//! same with the warm start off (the certified canonical-cell search for every layout);
//! `fe_100`: the FE solver with the study's 100 elements (the cross-check). Over the pair
//! count 1, 2, 3; reference arm, clamped. The warm solver's fallbacks to the cold search
//! are printed once per pair count.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sfm_place::fe::{ModalSolver, TransferSolver};
use sfm_place::model::{Arm, Boundary, Layout};
use std::hint::black_box;

/// Layouts of one row: pairs at 0, 0.04, … and the last one from there to the tip.
fn row(pairs: usize) -> Vec<Layout> {
    let lp = 0.04;
    let first = lp * (pairs - 1) as f64;
    let n = ((0.4 - lp - first) / 0.001).floor() as usize + 1;
    (0..n)
        .map(|i| {
            let mut s: Vec<f64> = (0..pairs - 1).map(|p| p as f64 * lp).collect();
            s.push(first + i as f64 * 0.001);
            Layout::new(s)
        })
        .collect()
}

fn transfer(c: &mut Criterion) {
    let arm = Arm::reference();
    let xs: Vec<f64> = (0..20).map(|j| (j as f64 + 0.5) * 0.02).collect();
    let mut group = c.benchmark_group("frequency_row");
    for pairs in [1usize, 2, 3] {
        let layouts = row(pairs);
        group.throughput(Throughput::Elements(layouts.len() as u64));
        let mut hz = [0.0; 2];
        let mut shapes = [0.0; 40];
        for warm in [true, false] {
            let mut solver = TransferSolver::new().with_warm_start(warm);
            let id = if warm { "warm" } else { "cold" };
            group.bench_with_input(BenchmarkId::new(id, pairs), &pairs, |b, _| {
                b.iter(|| {
                    for l in &layouts {
                        solver
                            .frequencies_and_shapes(
                                &arm,
                                black_box(l),
                                Boundary::Clamped,
                                &xs,
                                &mut hz,
                                &mut shapes,
                            )
                            .unwrap();
                    }
                    black_box(hz[1])
                })
            });
            if warm {
                println!(
                    "{pairs} pair(s), warm: {} fallbacks to the cold search so far",
                    solver.fallbacks()
                );
            }
        }
        let mut fe = ModalSolver::new();
        group.bench_with_input(BenchmarkId::new("fe_100", pairs), &pairs, |b, _| {
            b.iter(|| {
                for l in &layouts {
                    fe.frequencies_and_shapes(
                        &arm,
                        black_box(l),
                        Boundary::Clamped,
                        100,
                        &xs,
                        &mut hz,
                        &mut shapes,
                    )
                    .unwrap();
                }
                black_box(hz[1])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, transfer);
criterion_main!(benches);
