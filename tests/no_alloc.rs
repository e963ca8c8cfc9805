//! The per-candidate modal path allocates nothing once warm (issue 2): a counting global
//! allocator (per thread, so the test harness's own threads do not count) around
//! [`ModalSolver::frequencies`] and [`ModalSolver::frequencies_and_shapes`] over a row of
//! sweep-like layouts, after a warm-up pass over the same layouts; and the per-sample
//! controller side of the closed loop (observe, command, actuator stage) allocates nothing.

use sfm_place::fe::ModalSolver;
use sfm_place::model::{Arm, Boundary, Layout};
use std::alloc::{GlobalAlloc, Layout as AllocLayout, System};
use std::cell::Cell;

thread_local! {
    /// Allocations (alloc, alloc_zeroed, realloc) made by this thread.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

struct Counting;

fn count() {
    // `try_with`: the thread-local may be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards every call unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: AllocLayout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: AllocLayout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: AllocLayout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: AllocLayout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn warm_modal_solves_do_not_allocate() {
    let arm = Arm::reference();
    let xs = [0.1, 0.2, 0.3, 0.4];
    let mut hz = [0.0; 4];
    let mut shapes = [0.0; 16];
    // Sanity of the counter itself: a fresh Vec is counted.
    let before = allocations();
    let v: Vec<f64> = Vec::with_capacity(3);
    assert_eq!(allocations(), before + 1);
    drop(v);
    for boundary in [Boundary::Clamped, Boundary::Hub] {
        let mut solver = ModalSolver::new();
        let mut layout = Layout::new(vec![0.0, 0.255]);
        // Two passes over the same row of layouts: the first warms the buffers up (their
        // capacities grow to the largest mesh and Lanczos basis of the row), the second
        // must not allocate at all.
        let mut counted = 0;
        let mut solves = 0;
        for pass in 0..2 {
            let before = allocations();
            for i in 0..40 {
                let a2 = 0.05 + 0.005 * i as f64;
                layout.set_starts(&[0.0, a2]);
                solver
                    .frequencies(&arm, &layout, boundary, 100, &mut hz)
                    .unwrap();
                assert!(hz.iter().all(|f| f.is_finite() && *f > 0.0));
                solver
                    .frequencies_and_shapes(&arm, &layout, boundary, 100, &xs, &mut hz, &mut shapes)
                    .unwrap();
                solves += usize::from(pass == 1) * 2;
            }
            if pass == 1 {
                counted = allocations() - before;
            }
        }
        // Negative control: the allocating path (`solve` returns an owned `Modes`) is seen.
        let b = allocations();
        solver.solve(&arm, &layout, boundary, 100, 4).unwrap();
        assert!(
            allocations() > b,
            "the counter misses the solver's allocations"
        );
        assert_eq!(
            counted, 0,
            "{boundary}: {counted} allocations in {solves} warm solves"
        );
    }
}

#[test]
fn warm_transfer_solves_do_not_allocate() {
    use sfm_place::fe::TransferSolver;
    let arm = Arm::reference();
    let xs: Vec<f64> = (0..20).map(|j| (j as f64 + 0.5) * 0.02).collect();
    let mut hz = [0.0; 3];
    let mut shapes = [0.0; 60];
    for boundary in [Boundary::Clamped, Boundary::Hub] {
        let mut solver = TransferSolver::new();
        let mut layout = Layout::new(vec![0.0, 0.255]);
        let mut counted = 0;
        for pass in 0..2 {
            let before = allocations();
            for i in 0..40 {
                layout.set_starts(&[0.0, 0.05 + 0.005 * i as f64]);
                solver
                    .frequencies_and_shapes(&arm, &layout, boundary, &xs, &mut hz, &mut shapes)
                    .unwrap();
                assert!(hz.iter().all(|f| f.is_finite() && *f > 0.0));
                solver
                    .frequencies(&arm, &layout, boundary, &mut hz)
                    .unwrap();
            }
            if pass == 1 {
                counted = allocations() - before;
            }
        }
        assert_eq!(
            counted, 0,
            "{boundary:?}: {counted} allocations in 160 warm solves"
        );
    }
}

#[test]
fn controller_samples_do_not_allocate() {
    use sfm_place::control::{Command, Reference};
    use sfm_place::model::{ActuatorDynamics, ControllerKind, Study};
    use sfm_place::sim::{build_controller, observe, plant_model, Actuator, Applied, Drives};
    let study = Study::default();
    let plant = plant_model(&study, &study.layout, &mut ModalSolver::new()).unwrap();
    let p = plant.pairs();
    let ns = plant.state_len();
    let limits = sfm_place::sim::Saturation {
        max_torque: 5.0,
        max_voltage: 200.0,
    };
    let lagged = ActuatorDynamics {
        motor_bandwidth_hz: 200.0,
        pzt_bandwidth_hz: 500.0,
        pzt_slew_rate: 1e4,
    };
    for kind in [
        ControllerKind::Smc,
        ControllerKind::SmcPzt,
        ControllerKind::Composite,
    ] {
        let mut c = build_controller(kind, &study, &plant).unwrap();
        let mut ideal = Drives::new(limits, &ActuatorDynamics::default(), p);
        let mut lag = Drives::new(limits, &lagged, p);
        let mut cmd = Command::zeros(p);
        let mut out = Applied {
            tau: 0.0,
            u: vec![0.0; p],
        };
        let mut x = vec![0.0; ns];
        c.reset();
        let before = allocations();
        for k in 0..200 {
            let t = k as f64 * 5e-4;
            // A state that moves (so every branch of the laws is taken) without a plant.
            for (i, xi) in x.iter_mut().enumerate() {
                *xi = 1e-3 * ((k * (i + 1)) as f64 * 0.37).sin();
            }
            let r = Reference {
                angle: 0.1 * t,
                rate: 0.1,
                accel: 0.0,
            };
            let braked = k >= 150;
            c.command(&observe(t, r, &x, braked), &mut cmd);
            ideal.sample(&cmd, braked, &mut out);
            lag.sample(&cmd, braked, &mut out);
            lag.advance(t, 1e-4, &mut out);
            assert!(out.tau.is_finite() && out.u.iter().all(|u| u.is_finite()));
        }
        let counted = allocations() - before;
        assert_eq!(counted, 0, "{kind}: {counted} allocations in 200 samples");
    }
}
