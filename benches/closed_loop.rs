//! Cost of one closed-loop evaluation (FE modes, reduced model, controller design, 2 s
//! sampled-data run at 2 kHz, loop spectral radius) on the reference arm, per
//! controller: `reference` with the default integrator (ETDRK4, one step per control
//! period), `reference-rk4` with RK4 at 1e-4 s (the fine cross-check) and
//! `reference-rk4-one-step` with RK4 at one step per period (`simulation.step = 5e-4`).
//! The `parts` group splits the default: the FE modes and reduced model (`plant_model`)
//! and the run on a ready model (`simulate_model`: design, 4000 samples, 4000 ETDRK4
//! steps, spectral radius). The `fuzzy` group times the Mamdani switching gain Ψ(S, DS)
//! alone, over a fixed grid of inputs that covers every pair of firing terms: the
//! precomputed polynomial form the controller uses (`fuzzy_gain`) and the exact closed
//! form from the rules (`fuzzy_gain_exact`, its reference).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sfm_place::control::{fuzzy_gain, fuzzy_gain_exact};
use sfm_place::model::{ControllerKind, IntegratorKind, Study};
use sfm_place::workflow::{evaluate, plant_model, simulate_model, EvalWorkspace};
use std::hint::black_box;

fn closed_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("evaluate");
    let kinds = [
        ControllerKind::Smc,
        ControllerKind::SmcPzt,
        ControllerKind::Composite,
    ];
    let study = Study::default();
    let mut rk4 = Study::default();
    rk4.simulation.integrator = IntegratorKind::Rk4;
    let mut one = rk4.clone();
    one.simulation.step = 1.0 / one.simulation.control_rate;
    for (name, st) in [
        ("reference", &study),
        ("reference-rk4", &rk4),
        ("reference-rk4-one-step", &one),
    ] {
        for kind in kinds {
            let mut ws = EvalWorkspace::new();
            group.bench_with_input(BenchmarkId::new(name, kind), &kind, |b, &kind| {
                b.iter(|| evaluate(black_box(st), &st.layout, kind, &mut ws).unwrap())
            });
        }
    }
    group.finish();
}

fn parts(c: &mut Criterion) {
    let mut group = c.benchmark_group("parts");
    let study = Study::default();
    let mut ws = EvalWorkspace::new();
    group.bench_function("plant_model", |b| {
        b.iter(|| plant_model(black_box(&study), &study.layout, &mut ws.solver).unwrap())
    });
    let plant = plant_model(&study, &study.layout, &mut ws.solver).unwrap();
    for kind in [ControllerKind::Smc, ControllerKind::Composite] {
        group.bench_with_input(
            BenchmarkId::new("simulate_model", kind),
            &kind,
            |b, &kind| {
                b.iter(|| {
                    simulate_model(black_box(&study), &plant, kind, &mut ws.sim, None).unwrap()
                })
            },
        );
    }
    group.finish();
}

fn fuzzy(c: &mut Criterion) {
    let mut group = c.benchmark_group("fuzzy");
    // 1024 inputs on [−1.1, 1.1]²: every pair of neighbouring terms, and the clamped shoulders.
    let inputs: Vec<(f64, f64)> = (0..1024)
        .map(|k| {
            let (i, j) = (k % 32, k / 32);
            (
                -1.1 + 2.2 * i as f64 / 31.0 + 1e-3,
                -1.1 + 2.2 * j as f64 / 31.0 + 3e-4,
            )
        })
        .collect();
    group.throughput(criterion::Throughput::Elements(inputs.len() as u64));
    // Direct calls (not through a function pointer), so each form is inlined as in the
    // controller.
    group.bench_function("fuzzy_gain", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &(s, ds) in &inputs {
                acc += fuzzy_gain(black_box(s), black_box(ds));
            }
            acc
        })
    });
    group.bench_function("fuzzy_gain_exact", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &(s, ds) in &inputs {
                acc += fuzzy_gain_exact(black_box(s), black_box(ds));
            }
            acc
        })
    });
    group.finish();
}

criterion_group!(benches, closed_loop, parts, fuzzy);
criterion_main!(benches);
