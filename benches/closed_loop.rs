//! Cost of one closed-loop evaluation (FE modes, reduced model, controller design, 2 s
//! sampled-data run at 2 kHz with RK4 at 1e-4 s, loop spectral radius) on the reference
//! arm, per controller. Target: < 5 ms per evaluation on one core.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sfm_place::model::{ControllerKind, Study};
use sfm_place::sim::{evaluate, EvalWorkspace};
use std::hint::black_box;

fn closed_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("evaluate");
    let study = Study::default();
    for kind in [
        ControllerKind::Smc,
        ControllerKind::SmcPzt,
        ControllerKind::Composite,
    ] {
        let mut ws = EvalWorkspace::new();
        group.bench_with_input(BenchmarkId::new("reference", kind), &kind, |b, &kind| {
            b.iter(|| evaluate(black_box(&study), &study.layout, kind, &mut ws).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
