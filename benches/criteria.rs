//! Cost per candidate of the closed-loop placement criterion (`residual-vibration`, the
//! sweep's [`CriteriaEvaluator`] row: FE frequencies, FE modes of the reduced model,
//! controller design, the 2 s sampled-data run at 2 kHz with RK4 at 1e-4 s, and the loop
//! spectral radius — twice, before and after the stop, with the brake).
//!
//! Groups: `residual_vibration/{brake,no_brake}/<controller>` at the reference two-pair
//! layout (0, 0.255 m), 100 elements; `residual_vibration_elements/<N>` for `smc-pzt`
//! with the brake over the element count (the FE part grows with N, the run does not);
//! `frequencies_only` for the open-loop row of the same sweep as a baseline.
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
