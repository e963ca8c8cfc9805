//! One update of the steady-state Kalman estimator (current form) on the reference arm's
//! controller model: 2 and 4 modes, encoder + one gauge under each pair; and one
//! closed-loop evaluation of the rig study's settings (smc-pzt, block-force κ, pairs at
//! 0 and 0.255 m, brake, ideal drives) with full-state feedback against output feedback
//! (encoder + gauges, the free and the locked filter, and the loop radii with them).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

use sfm_place::control::{Estimator, OutputModel};
use sfm_place::fe::ModalSolver;
use sfm_place::model::{ControllerKind, FeedbackKind, KappaModel, SensorSettings, Study};
use sfm_place::sim::{evaluate, EvalWorkspace};
use sfm_place::workflow::plant_and_modes;

fn bench_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("estimator_update");
    for n in [2usize, 4] {
        let mut study = Study::default();
        study.arm.actuator.kappa_model = KappaModel::Paper;
        study.modes.plant = n;
        study.modes.count = n;
        let (plant, modes) =
            plant_and_modes(&study, &study.layout, &mut ModalSolver::new()).unwrap();
        let sensors = SensorSettings::default();
        let out = OutputModel::new(&sensors, &study.arm, &study.layout, &plant, &modes).unwrap();
        let mut est =
            Estimator::new(&plant, &out, &sensors, 1.0 / study.simulation.control_rate).unwrap();
        est.reset(&vec![0.0; 2 * n + 2]);
        let y = vec![1e-3; out.outputs()];
        let u = vec![0.1; 1 + plant.pairs()];
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| black_box(est.update(black_box(&y), black_box(&u))[0]))
        });
    }
    group.finish();
}

fn bench_closed_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("closed_loop_feedback");
    for feedback in [FeedbackKind::State, FeedbackKind::Output] {
        let mut study = Study::default();
        study.simulation.brake = true;
        study.control.feedback = feedback;
        let mut ws = EvalWorkspace::new();
        group.bench_with_input(BenchmarkId::from_parameter(feedback), &feedback, |b, _| {
            b.iter(|| {
                black_box(
                    evaluate(&study, &study.layout, ControllerKind::SmcPzt, &mut ws)
                        .unwrap()
                        .j_res,
                )
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_update, bench_closed_loop);
criterion_main!(benches);
