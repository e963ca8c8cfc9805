//! One update of the steady-state Kalman estimator (current form) on the reference arm's
//! controller model: 2 and 4 modes, encoder + one gauge under each pair.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

use sfm_place::control::{Estimator, OutputModel};
use sfm_place::fe::ModalSolver;
use sfm_place::model::{KappaModel, SensorSettings, Study};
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

criterion_group!(benches, bench_update);
criterion_main!(benches);
