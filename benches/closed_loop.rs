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
//! form from the rules (`fuzzy_gain_exact`, its reference). The `lockstep` group runs
//! four candidates (composite, two pairs at (0, 0.1), (0.04, 0.255), (0.1, 0.3),
//! (0.2, 0.35) m): their runs one after another (`single_x4`, design and loop radius
//! included) and in one lockstep run (`lockstep_x4`), and their whole checked
//! evaluations (FE, design, run, radius, validity) one by one (`evaluate_checked_x4`)
//! and grouped as a sweep groups them (`evaluate_checked_many_x4`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sfm_place::control::{fuzzy_gain, fuzzy_gain_exact};
use sfm_place::fe::ModalSolver;
use sfm_place::model::Layout;
use sfm_place::model::{ControllerKind, IntegratorKind, Study};
use sfm_place::sim::{
    build_controller, evaluate_checked, evaluate_checked_many, Lockstep, LockstepRun, RunSettings,
    Simulator,
};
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

/// Four candidates' runs (composite, reference arm, two pairs; design and loop radius
/// included): one after another with the single-run driver, and together in lockstep.
fn lockstep(c: &mut Criterion) {
    let mut group = c.benchmark_group("lockstep");
    let study = Study::default();
    let mut solver = ModalSolver::new();
    let plants: Vec<_> = [(0.0, 0.1), (0.04, 0.255), (0.1, 0.3), (0.2, 0.35)]
        .into_iter()
        .map(|(a, b)| plant_model(&study, &Layout::new(vec![a, b]), &mut solver).unwrap())
        .collect();
    let s = RunSettings::from_study(&study);
    let kind = ControllerKind::Composite;
    let mut sim = Simulator::new();
    group.bench_function("single_x4", |b| {
        b.iter(|| {
            for p in &plants {
                let mut c = build_controller(kind, &study, p).unwrap();
                black_box(sim.run(p, c.as_mut(), &s, None).unwrap());
            }
        })
    });
    let mut ls = Lockstep::new();
    group.bench_function("lockstep_x4", |b| {
        b.iter(|| {
            let mut cs: Vec<_> = plants
                .iter()
                .map(|p| build_controller(kind, &study, p).unwrap())
                .collect();
            let mut runs: Vec<_> = plants
                .iter()
                .zip(cs.iter_mut())
                .map(|(plant, c)| LockstepRun {
                    plant,
                    controller: c.as_mut(),
                    probes: None,
                })
                .collect();
            black_box(ls.run(&mut runs, &s));
            for (p, c) in plants.iter().zip(cs.iter_mut()) {
                black_box(sim.loop_spectral_radius(p, c.as_mut(), &s, false).unwrap());
            }
        })
    });
    let layouts: Vec<Layout> = [(0.0, 0.1), (0.04, 0.255), (0.1, 0.3), (0.2, 0.35)]
        .into_iter()
        .map(|(a, b)| Layout::new(vec![a, b]))
        .collect();
    let mut ws = EvalWorkspace::new();
    group.bench_function("evaluate_checked_x4", |b| {
        b.iter(|| {
            for l in &layouts {
                black_box(evaluate_checked(&study, l, kind, &mut ws).unwrap());
            }
        })
    });
    group.bench_function("evaluate_checked_many_x4", |b| {
        b.iter(|| black_box(evaluate_checked_many(&study, &layouts, kind, &mut ws)))
    });
    group.finish();
}

criterion_group!(benches, closed_loop, parts, fuzzy, lockstep);
criterion_main!(benches);
