//! One placement candidate's 4 lowest frequencies (`ModalSolver::frequencies`, the sweep's
//! path: mesh, banded M, Lanczos on `K⁻¹ M` with the flexibility solve) against the dense
//! faer solve, over the element count (reference arm, pairs at 0 and 0.255 m; clamped and
//! hub). The `banded_*` ids are the O(N) solver (M banded, K never formed); 2000 elements
//! (issue 6) only for it, the dense solve being O(N³).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sfm_place::fe::{Assembled, Mesh, ModalSolver};
use sfm_place::linalg::dense_generalized_eigen;
use sfm_place::model::{Arm, Boundary, Layout};
use std::hint::black_box;

fn modal(c: &mut Criterion) {
    let arm = Arm::reference();
    let layout = Layout::new(vec![0.0, 0.255]);
    let mut group = c.benchmark_group("modal_4_modes");
    for n in [100usize, 400, 2000] {
        for boundary in [Boundary::Clamped, Boundary::Hub] {
            let mut solver = ModalSolver::new();
            let mut out = [0.0; 4];
            group.bench_with_input(
                BenchmarkId::new(format!("banded_{boundary}"), n),
                &n,
                |b, &n| {
                    b.iter(|| {
                        solver
                            .frequencies(&arm, black_box(&layout), boundary, n, &mut out)
                            .unwrap();
                        black_box(out[0])
                    })
                },
            );
        }
        if n > 400 {
            continue;
        }
        group.bench_with_input(BenchmarkId::new("dense_clamped", n), &n, |b, &n| {
            b.iter(|| {
                let mesh = Mesh::build(&arm, black_box(&layout), n).unwrap();
                let a = Assembled::new(&arm, &mesh, Boundary::Clamped);
                let e = dense_generalized_eigen(&a.stiffness_dense(), &a.mass_dense(), a.dim())
                    .unwrap();
                black_box(e.values[3])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, modal);
criterion_main!(benches);
