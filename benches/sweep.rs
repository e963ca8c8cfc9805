//! Sweep engine benchmarks: one candidate through the driver's evaluator interface, and a
//! small sweep end to end (grid walk, parallel evaluation, CSV formatting, summary).
//!
//! One candidate: the FE frequency evaluator (100 elements, 2 modes; with and without
//! shape sampling) and a closed-form stand-in. The sweeps use the stand-in, so they
//! measure the engine's own cost per candidate, the overhead on top of the FE solve.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sfm_place::model::{Layout, Study};
use sfm_place::output::{run_sweep, SweepOptions};
use sfm_place::placement::{Evaluator, FrequencyEvaluator, SweepSpec};

struct ClosedForm;

impl Evaluator for ClosedForm {
    type Workspace = ();
    fn workspace(&self) {}
    fn columns(&self) -> Vec<String> {
        vec!["f1_hz".into(), "f2_hz".into(), "max_freq".into()]
    }
    fn shape_modes(&self) -> usize {
        2
    }
    fn shape_points(&self) -> usize {
        20
    }
    fn evaluate(
        &self,
        _: &mut (),
        layout: &Layout,
        out: &mut [f64],
        shapes: &mut [f64],
    ) -> sfm_place::Result<()> {
        for (k, o) in out[..2].iter_mut().enumerate() {
            let s: f64 = layout
                .starts()
                .iter()
                .map(|a| ((k + 1) as f64 * 7.85 * a).sin())
                .sum();
            *o = 10.0 * (k + 1) as f64 * (1.0 + 0.1 * s);
        }
        out[2] = 0.5 * (out[0] / 10.0 + out[1] / 20.0);
        for (j, v) in shapes.iter_mut().enumerate() {
            *v = (j as f64 * 0.3 + out[0]).sin();
        }
        Ok(())
    }
}

fn bench(c: &mut Criterion) {
    let e = ClosedForm;
    let layout = Layout::new(vec![0.0, 0.255]);
    let mut out = vec![0.0; 3];
    let mut shapes = vec![0.0; 40];
    c.bench_function("evaluate_one_candidate_closed_form", |b| {
        b.iter(|| {
            e.evaluate(&mut (), black_box(&layout), &mut out, &mut shapes)
                .unwrap();
            black_box(&out);
        })
    });
    let study = Study::default();
    let fe = FrequencyEvaluator::new(&study, 2).unwrap();
    let mut ws = fe.workspace();
    for (name, n_shapes) in [("frequencies", 0), ("with_shapes", 40)] {
        let mut shapes = vec![0.0; n_shapes];
        c.bench_function(&format!("evaluate_one_candidate_fe100_{name}"), |b| {
            b.iter(|| {
                fe.evaluate(&mut ws, black_box(&layout), &mut out, &mut shapes)
                    .unwrap();
                black_box(&out);
            })
        });
    }
    let dir = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("sweep_two_pairs");
    group.sample_size(10);
    for step in [0.005, 0.002] {
        for mac in [false, true] {
            let spec = SweepSpec::new(2, step).with_mac(mac);
            let id = format!("step_{}mm_mac_{mac}", step * 1e3);
            group.bench_with_input(BenchmarkId::from_parameter(id), &spec, |b, spec| {
                let opts = SweepOptions {
                    out_dir: dir.path().to_path_buf(),
                    ..Default::default()
                };
                b.iter(|| run_sweep(&study, spec, &e, &opts).unwrap())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
