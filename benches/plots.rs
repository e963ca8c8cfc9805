//! Plot benchmarks: the three maps of the two-pair 1 mm frequency sweep (51,681 cells
//! each, 900 × 780 px PNG), drawn and written as `sfm-place sweep` does after the sweep.
//!
//! Each iteration includes putting the files in place (their syncs, on the commit queue's
//! thread). The table comes from one real sweep of the reference arm (exact solver) made in the
//! set-up, so the maps carry the same values, markers and notes as the command's.

use criterion::{criterion_group, criterion_main, Criterion};
use sfm_place::model::{ControllerKind, Study};
use sfm_place::output::{run_sweep, CommitQueue, SweepOptions};
use sfm_place::placement::{CriteriaEvaluator, Criterion as Column, SweepSpec};

fn bench(c: &mut Criterion) {
    let study = Study::default();
    let evaluator =
        CriteriaEvaluator::new(&study, 2, &[Column::MaxFreq], ControllerKind::Composite).unwrap();
    let spec = SweepSpec::new(2, 0.001).with_mac(true);
    let data = tempfile::tempdir().unwrap();
    let opts = SweepOptions {
        out_dir: data.path().to_path_buf(),
        ..Default::default()
    };
    let summary = run_sweep(&study, &spec, &evaluator, &opts).unwrap();
    let out = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("plot_sweep");
    group.sample_size(20);
    // All three maps as the command draws them (in parallel on the pool), and the pool
    // of one thread.
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        group.bench_function(format!("two_pair_1mm_three_maps_{threads}t"), |b| {
            b.iter(|| {
                pool.install(|| {
                    let commits = CommitQueue::new(out.path()).unwrap();
                    let files = sfm_place::plot::sweep::plot_sweep(
                        &summary.table,
                        &summary.report,
                        out.path(),
                        false,
                        &commits,
                    )
                    .unwrap();
                    commits.finish().unwrap();
                    files
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
