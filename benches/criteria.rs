//! Cost per candidate of the closed-loop placement criterion (`residual-vibration`, the
//! sweep's [`CriteriaEvaluator`] row: FE frequencies, FE modes of the reduced model,
//! controller design, the 2 s sampled-data run at 2 kHz with ETDRK4 at one step per
//! control period, and the loop
//! spectral radius — twice, before and after the stop, with the brake).
//!
//! Groups: `residual_vibration/{brake,no_brake}/<controller>` at the reference two-pair
//! layout (0, 0.255 m), 100 elements; `residual_vibration_elements/<N>` for `smc-pzt`
//! with the brake over the element count (the FE part grows with N, the run does not);
//! `frequencies_only` for the open-loop row of the same sweep as a baseline;
//! `residual_vibration_grouped_x4/{brake,no_brake}/<controller>`: four neighbouring
//! layouts (second pair at 0.255 … 0.270 m) evaluated as a sweep evaluates them, in one
//! group (`Evaluator::evaluate_many`: the closed loops in lockstep), time per group.
//!
//! `cargo bench --bench criteria -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sfm_place::model::{ControllerKind, Layout, LqrPreset, Study};
use sfm_place::placement::{CriteriaEvaluator, Criterion as Crit, Evaluator};

/// `studies/paper-brake.toml` (brake, Bryson preset) or the same without the brake.
fn study(brake: bool) -> Study {
    let mut s = Study::default();
    s.simulation.brake = brake;
    s.control.lqr.preset = LqrPreset::Bryson;
    s
}

fn row(c: &mut Criterion) {
    let layout = Layout::new(vec![0.0, 0.255]);
    let mut group = c.benchmark_group("residual_vibration");
    for brake in [true, false] {
        let s = study(brake);
        for kind in [
            ControllerKind::Smc,
            ControllerKind::Composite,
            ControllerKind::SmcPzt,
        ] {
            let e = CriteriaEvaluator::new(&s, 2, &[Crit::ResidualVibration], kind).unwrap();
            let mut ws = e.workspace();
            let mut out = vec![0.0; e.columns().len()];
            let id = format!("{}/{kind}", if brake { "brake" } else { "no_brake" });
            group.bench_function(BenchmarkId::from_parameter(id), |b| {
                b.iter(|| {
                    e.evaluate(&mut ws, black_box(&layout), &mut out, &mut [])
                        .unwrap();
                    black_box(&out);
                })
            });
        }
    }
    group.finish();

    // A sweep's rows: four neighbouring layouts of the 5 mm grid in one group
    // (`Evaluator::evaluate_many`, lockstep closed loops), per group of four.
    let layouts: Vec<Layout> = [0.255, 0.26, 0.265, 0.27]
        .into_iter()
        .map(|a| Layout::new(vec![0.0, a]))
        .collect();
    let mut group = c.benchmark_group("residual_vibration_grouped_x4");
    for brake in [true, false] {
        let s = study(brake);
        for kind in [
            ControllerKind::Smc,
            ControllerKind::Composite,
            ControllerKind::SmcPzt,
        ] {
            let e = CriteriaEvaluator::new(&s, 2, &[Crit::ResidualVibration], kind).unwrap();
            let mut ws = e.workspace();
            let mut values = vec![0.0; layouts.len() * e.columns().len()];
            let mut status: Vec<sfm_place::Result<Option<String>>> =
                (0..layouts.len()).map(|_| Ok(None)).collect();
            let id = format!("{}/{kind}", if brake { "brake" } else { "no_brake" });
            group.bench_function(BenchmarkId::from_parameter(id), |b| {
                b.iter(|| {
                    e.evaluate_many(
                        &mut ws,
                        black_box(&layouts),
                        &mut values,
                        &mut [],
                        &mut status,
                    );
                    black_box(&values);
                })
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("residual_vibration_elements");
    for elements in [50, 100, 200, 400] {
        let mut s = study(true);
        s.mesh.elements = elements;
        let e = CriteriaEvaluator::new(&s, 2, &[Crit::ResidualVibration], ControllerKind::SmcPzt)
            .unwrap();
        let mut ws = e.workspace();
        let mut out = vec![0.0; e.columns().len()];
        group.bench_with_input(BenchmarkId::from_parameter(elements), &elements, |b, _| {
            b.iter(|| {
                e.evaluate(&mut ws, black_box(&layout), &mut out, &mut [])
                    .unwrap();
                black_box(&out);
            })
        });
    }
    group.finish();

    let s = study(true);
    let e = CriteriaEvaluator::new(&s, 2, &[], ControllerKind::SmcPzt).unwrap();
    let mut ws = e.workspace();
    let mut out = vec![0.0; e.columns().len()];
    c.bench_function("frequencies_only", |b| {
        b.iter(|| {
            e.evaluate(&mut ws, black_box(&layout), &mut out, &mut [])
                .unwrap();
            black_box(&out);
        })
    });
}

criterion_group!(benches, row);
criterion_main!(benches);
