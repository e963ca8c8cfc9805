//! The placement search engine on analytic objectives with known constrained optima.
//!
//! Space: a 0.5 m beam, 0.05 m pairs, no minimum gap unless stated.
//! - interior bowl `f = (a1 − 0.1)² + (a2 − 0.3)²`: optimum (0.1, 0.3);
//! - touching bowl `f = (a1 − 0.2)² + (a2 − 0.21)²`: the target overlaps, the constrained
//!   optimum lies on `a2 − a1 = L_p`: minimise `(a1 − 0.2)² + (a1 − 0.16)²` → (0.18, 0.23);
//! - root/tip bowl with 3 pairs, `f = (a1 + 0.1)² + (a2 − 0.2)² + (a3 − 0.6)²`: optimum
//!   (0, 0.2, 0.45) on `a1 = 0` and `a3 = L − L_p`.
//!
//! Every objective here panics on an infeasible layout: the engine must never evaluate one.

use sfm_place::model::Layout;
use sfm_place::placement::{optimise, Method, OptimiseParams, OptimiseResult, PlacementSpace};
use sfm_place::{Error, Result};

const L: f64 = 0.5;
const LP: f64 = 0.05;

fn checked<'a>(
    space: &'a PlacementSpace,
    f: impl Fn(&[f64]) -> f64 + Sync + 'a,
) -> impl Fn(&Layout) -> Result<f64> + Sync + 'a {
    move |layout: &Layout| {
        assert!(
            space.is_feasible(layout.starts()),
            "infeasible layout evaluated: {:?}",
            layout.starts()
        );
        Ok(f(layout.starts()))
    }
}

fn methods() -> Vec<(&'static str, Method)> {
    let grid: Vec<f64> = (0..=45).map(|i| i as f64 * 0.01).collect();
    vec![
        ("nelder-mead", Method::NelderMead),
        ("particle-swarm", Method::ParticleSwarm),
        ("annealing", Method::SimulatedAnnealing),
        ("grid", Method::Grid(grid)),
    ]
}

/// Position tolerance (m) of each method at the budget used here, with the reason:
/// - Nelder–Mead and grid + Nelder–Mead: stop at a relative value spread of 1e-12, i.e. a
///   position error ~ 1e-6·√(f₀) ≈ 2e-7 m; 1e-5 m leaves margin for the kinked (sorted,
///   folded) parametrisation at boundaries.
/// - Particle swarm and annealing (4 starts × 500 evaluations, the last 20 % a Nelder–Mead
///   polish from the run's best): the polish converges like Nelder–Mead once the global
///   phase has found the right basin (these bowls have one), so 1e-5 m as well — except
///   with two active bounds (root-tip case), where the folded map has kinks in two
///   coordinates and a 100-evaluation polish stalls earlier: 1e-3 m (2 % of a patch).
fn tolerance(name: &str, two_bounds: bool) -> f64 {
    match name {
        "particle-swarm" | "annealing" if two_bounds => 1e-3,
        _ => 1e-5,
    }
}

fn params(method: Method, seed: u64) -> OptimiseParams {
    OptimiseParams::new(method)
        .with_seed(seed)
        .with_budget(2000)
        .unwrap()
}

fn report(case: &str, name: &str, res: &OptimiseResult, exact: &[f64]) -> f64 {
    let err = res
        .best
        .starts()
        .iter()
        .zip(exact)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "{case:>9} {name:>14}: best {:?} f = {:.3e}, max |Δa| = {err:.2e} m, {} evaluations",
        res.best.starts(),
        res.best_value,
        res.evaluations()
    );
    err
}

fn check_history(res: &OptimiseResult, budget: usize) {
    assert!(
        res.evaluations() <= budget,
        "{} evaluations > budget {budget}",
        res.evaluations()
    );
    let mut prev = f64::INFINITY;
    for (i, e) in res.history.iter().enumerate() {
        assert_eq!(e.index, i);
        assert!(e.best_so_far <= prev && e.best_so_far <= e.value);
        assert!(e.seconds >= 0.0 && e.elapsed >= 0.0);
        prev = e.best_so_far;
    }
    assert!((prev - res.best_value).abs() <= 0.0_f64.max(1e-300));
}

#[test]
fn interior_bowl_all_methods_work() {
    let space = PlacementSpace::new(L, LP, 2, 0.0).unwrap();
    let f = checked(&space, |a| (a[0] - 0.1).powi(2) + (a[1] - 0.3).powi(2));
    for (name, method) in methods() {
        let res = optimise(&space, &f, &params(method, 7)).unwrap();
        let err = report("interior", name, &res, &[0.1, 0.3]);
        check_history(&res, 2000);
        assert!(err < tolerance(name, false), "{name}: error {err:e}");
    }
}

#[test]
fn touching_pairs_boundary_all_methods_work() {
    let space = PlacementSpace::new(L, LP, 2, 0.0).unwrap();
    let f = checked(&space, |a| (a[0] - 0.2).powi(2) + (a[1] - 0.21).powi(2));
    for (name, method) in methods() {
        let res = optimise(&space, &f, &params(method, 11)).unwrap();
        let err = report("touching", name, &res, &[0.18, 0.23]);
        assert!(err < tolerance(name, false), "{name}: error {err:e}");
    }
}

#[test]
fn root_and_tip_boundary_all_methods_work() {
    let space = PlacementSpace::new(L, LP, 3, 0.01).unwrap();
    let f = checked(&space, |a| {
        (a[0] + 0.1).powi(2) + (a[1] - 0.2).powi(2) + (a[2] - 0.6).powi(2)
    });
    // Three pairs: a coarser grid (every 0.03 m; 0.2 is off-grid) keeps it within the budget.
    let coarse: Vec<f64> = (0..=15).map(|i| i as f64 * 0.03).collect();
    let mut all = methods();
    all[3].1 = Method::Grid(coarse);
    for (name, method) in all {
        let res = optimise(&space, &f, &params(method, 3)).unwrap();
        let err = report("root-tip", name, &res, &[0.0, 0.2, 0.45]);
        assert!(err < tolerance(name, true), "{name}: error {err:e}");
    }
}

#[test]
fn seeds_reproduce_regardless_of_threads_works() {
    let space = PlacementSpace::new(L, LP, 2, 0.0).unwrap();
    // A multimodal objective, so different seeds really take different paths.
    let f = checked(&space, |a| {
        (20.0 * a[0]).sin() * (13.0 * a[1]).cos() + (a[0] - 0.2).powi(2) + (a[1] - 0.35).powi(2)
    });
    for (name, method) in methods() {
        let run = |threads: usize, parallel: bool, seed: u64| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let p = params(method.clone(), seed)
                .with_parallel(parallel)
                .with_budget(1500)
                .unwrap();
            pool.install(|| optimise(&space, &f, &p).unwrap())
        };
        let a = run(1, true, 5);
        let b = run(2, true, 5);
        let c = run(2, false, 5);
        for other in [&b, &c] {
            assert_eq!(a.history.len(), other.history.len(), "{name}");
            for (x, y) in a.history.iter().zip(&other.history) {
                assert_eq!(
                    x.layout.starts(),
                    y.layout.starts(),
                    "{name}: evaluation {}",
                    x.index
                );
                assert_eq!(x.start, y.start);
            }
            assert_eq!(a.best.starts(), other.best.starts(), "{name}");
        }
        if !matches!(method, Method::Grid(_)) {
            let d = run(2, true, 6);
            let same = a.history.len() == d.history.len()
                && a.history
                    .iter()
                    .zip(&d.history)
                    .all(|(x, y)| x.layout.starts() == y.layout.starts());
            assert!(!same, "{name}: seeds 5 and 6 gave identical histories");
        }
    }
}

#[test]
fn objective_failures_are_recorded_works() {
    // The objective fails for a1 < 0.05 (e.g. a model that cannot mesh there); the search
    // goes on and finds the optimum (0.1, 0.3) among the valid layouts.
    let space = PlacementSpace::new(L, LP, 2, 0.0).unwrap();
    let f = |layout: &Layout| -> Result<f64> {
        let a = layout.starts();
        assert!(space.is_feasible(a));
        if a[0] < 0.05 {
            return Err(Error::Numerical(format!("no model at a1 = {}", a[0])));
        }
        Ok((a[0] - 0.1).powi(2) + (a[1] - 0.3).powi(2))
    };
    for (name, method) in methods() {
        let res = optimise(&space, &f, &params(method, 1)).unwrap();
        let failed = res.history.iter().filter(|e| e.error.is_some()).count();
        assert!(failed > 0, "{name}: expected some failed evaluations");
        assert!(res
            .history
            .iter()
            .filter(|e| e.error.is_some())
            .all(|e| e.value.is_infinite()));
        let err = report("failures", name, &res, &[0.1, 0.3]);
        println!("{:>24} {failed} failed evaluations recorded", "");
        assert!(err < tolerance(name, false), "{name}: error {err:e}");
    }
    // All evaluations failing is an error, not a result.
    let fail = |_: &Layout| -> Result<f64> { Err(Error::Numerical("always".into())) };
    let e = optimise(
        &space,
        &fail,
        &params(Method::NelderMead, 1).with_budget(50).unwrap(),
    )
    .unwrap_err();
    assert!(matches!(e, Error::Numerical(_)), "{e}");
}

#[test]
fn settings_capture_errors() {
    assert!(OptimiseParams::new(Method::NelderMead)
        .with_starts(0)
        .is_err());
    assert!(OptimiseParams::new(Method::NelderMead)
        .with_budget(0)
        .is_err());
    assert!(OptimiseParams::new(Method::ParticleSwarm)
        .with_particles(1)
        .is_err());
    assert!(OptimiseParams::new(Method::SimulatedAnnealing)
        .with_temperature(0.0)
        .is_err());
    let space = PlacementSpace::new(L, LP, 2, 0.0).unwrap();
    let f = |_: &Layout| -> Result<f64> { Ok(0.0) };
    // No feasible grid combination (two values closer than a patch).
    let p = OptimiseParams::new(Method::Grid(vec![0.1, 0.12]));
    let e = optimise(&space, &f, &p).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidParameter { key, .. } if key == "optimise.grid"),
        "{e}"
    );
    // Grid larger than the budget.
    let grid: Vec<f64> = (0..=45).map(|i| i as f64 * 0.01).collect();
    let p = OptimiseParams::new(Method::Grid(grid))
        .with_budget(100)
        .unwrap();
    assert!(optimise(&space, &f, &p).is_err());
}

/// Two basins on the two-pair space: a wide, shallow one around (0.2, 0.35) (value −1)
/// and a narrow, deep one at the root corner (0, 0.05) (value −2, radius ~0.1 m), the
/// shape of the placement landscapes (a sharp optimum where both pairs sit at the root, a
/// broad secondary one mid-beam). Nelder–Mead from one random point lands in the wide
/// basin (0 of 8 seeds here); with the default screen (10 P random points per start, the
/// run starts from the best) the 4-start search finds the deep basin for every seed tried.
#[test]
fn screened_starts_find_the_narrow_basin_works() {
    let space = PlacementSpace::new(L, LP, 2, 0.0).unwrap();
    let f = checked(&space, |a| {
        let wide = ((a[0] - 0.2).powi(2) + (a[1] - 0.35).powi(2)) / 0.2f64.powi(2);
        let deep = (a[0].powi(2) + (a[1] - 0.05).powi(2)) / 0.1f64.powi(2);
        -(-wide).exp() - 2.0 * (-deep).exp()
    });
    let mut single_found = 0;
    for seed in 0..8 {
        let res = optimise(
            &space,
            &f,
            &params(Method::NelderMead, seed)
                .with_starts(4)
                .unwrap()
                .with_budget(480)
                .unwrap(),
        )
        .unwrap();
        check_history(&res, 480);
        assert!(
            res.best_value < -1.99,
            "seed {seed}: best {:?} f = {}",
            res.best.starts(),
            res.best_value
        );
        // Each start spends 20 evaluations on its screen, then runs the simplex.
        for start in 0..4 {
            let n = res.history.iter().filter(|e| e.start == start).count();
            assert!(n > 20, "start {start}: {n} evaluations");
        }
        let unscreened = optimise(
            &space,
            &f,
            &params(Method::NelderMead, seed)
                .with_starts(1)
                .unwrap()
                .with_budget(120)
                .unwrap()
                .with_screen(1),
        )
        .unwrap();
        if unscreened.best_value < -1.99 {
            single_found += 1;
        }
    }
    println!("unscreened single starts in the deep basin: {single_found} of 8");
    // The test objective is hard for an unscreened local start (else it shows nothing).
    assert!(
        single_found <= 4,
        "{single_found} of 8 unscreened starts found it"
    );
}

/// A sharp optimum on a vertex of the feasible set: three pairs packed at the root,
/// (0, 0.05, 0.10), in a basin of radius ~0.02 m (1e-4 of the feasible volume), beside a
/// broad secondary one. The first start's screen holds the P + 1 vertices (k pairs at the
/// root, the rest at the tip), so the search lands on it exactly; they are the first
/// evaluations of the history.
#[test]
fn vertex_optimum_is_found_works() {
    let space = PlacementSpace::new(L, LP, 3, 0.0).unwrap();
    let f = checked(&space, |a| {
        let packed = [0.0, 0.05, 0.10];
        let d2: f64 = a.iter().zip(packed).map(|(x, y)| (x - y).powi(2)).sum();
        let wide: f64 = a
            .iter()
            .zip([0.1, 0.25, 0.4])
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>();
        -2.0 * (-d2 / 0.02f64.powi(2)).exp() - (-wide / 0.1f64.powi(2)).exp()
    });
    let res = optimise(&space, &f, &params(Method::NelderMead, 3)).unwrap();
    check_history(&res, 2000);
    let vertices = [
        [0.35, 0.40, 0.45],
        [0.0, 0.40, 0.45],
        [0.0, 0.05, 0.45],
        [0.0, 0.05, 0.10],
    ];
    for (e, v) in res.history.iter().zip(vertices) {
        assert_eq!(e.start, 0);
        for (x, y) in e.layout.starts().iter().zip(v) {
            assert!(
                (x - y).abs() < 1e-12,
                "{:?} is not the vertex {v:?}",
                e.layout.starts()
            );
        }
    }
    let err = report("vertex", "nelder-mead", &res, &[0.0, 0.05, 0.10]);
    assert!(err < 1e-12, "error {err:e}");
}
