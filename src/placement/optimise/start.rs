//! One run of the chosen argmin solver (Nelder–Mead, particle swarm, simulated
//! annealing): the random screen, the solver, the Nelder–Mead polish.

use std::sync::Mutex;

use argmin::core::Executor;
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::ParticleSwarm;
use argmin::solver::simulatedannealing::{SATempFunc, SimulatedAnnealing};
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use super::adapters::{BudgetSpent, RunProblem};
use super::engine::{splitmix64, unit, Eval, Evaluation};
use super::params::{Method, OptimiseParams};
use super::space::PlacementSpace;
use crate::model::Layout;
use crate::{Error, Result};

/// One run of the chosen argmin solver; returns its evaluations in solver order.
pub(super) fn run_start<F>(
    space: &PlacementSpace,
    ev: &Eval<'_, F>,
    params: &OptimiseParams,
    seed: u64,
    budget: usize,
    z0: Option<Vec<f64>>,
    vertices: bool,
) -> Result<Vec<Evaluation>>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    let p = space.pairs;
    let global = matches!(
        params.method,
        Method::ParticleSwarm | Method::SimulatedAnnealing
    );
    let polish_budget = if global {
        (params.polish * budget as f64).floor() as usize
    } else {
        0
    };
    let budget = budget - polish_budget;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let record = Mutex::new(Vec::with_capacity(budget));
    // Starting point: the given one, or the best of a random screen (one point for the
    // particle swarm, which draws its own population). Its value sets the objective scale.
    let screen = match (&z0, &params.method) {
        (Some(_), _) | (None, Method::ParticleSwarm) => 1,
        (None, _) => params
            .screen
            .unwrap_or((10 * p).min(budget / 4))
            .clamp(1, budget.max(1)),
    };
    let candidates: Vec<Vec<f64>> = match z0 {
        Some(z) => vec![z],
        None => {
            // The first start's screen also holds the P + 1 vertices of the feasible set
            // (k pairs packed at the root, P − k at the tip): placement optima often sit on
            // the boundary (pairs touching at the root), where random points rarely land.
            let corners = if vertices && screen > 1 {
                (0..=p)
                    .map(|k| (0..p).map(|i| if i < k { 0.0 } else { 1.0 }).collect())
                    .collect()
            } else {
                Vec::new()
            };
            let random = screen.saturating_sub(corners.len()).max(1);
            corners
                .into_iter()
                .chain((0..random).map(|_| (0..p).map(|_| unit(&mut rng)).collect()))
                .collect()
        }
    };
    let mut best: Option<(usize, f64)> = None;
    for (i, z) in candidates.iter().enumerate() {
        let e = ev.evaluate(&space.layout(z));
        if best.is_none_or(|(_, v)| e.value < v) {
            best = Some((i, e.value));
        }
        record.lock().expect("history lock").push(e);
    }
    let (best_index, best_value) = best.expect("at least one starting candidate");
    let z0 = candidates[best_index].clone();
    let scale = if best_value.is_finite() && best_value.abs() > 0.0 {
        best_value.abs()
    } else {
        1.0
    };
    if budget <= candidates.len() {
        return Ok(record.into_inner().expect("history lock"));
    }
    let problem = RunProblem {
        space,
        ev,
        budget,
        parallel: params.parallel,
        scale,
        record: &record,
        t0: params.temperature,
        rng: Mutex::new(Xoshiro256PlusPlus::seed_from_u64(splitmix64(
            seed ^ 0xA5A5_A5A5,
        ))),
    };
    let outcome = match params.method {
        Method::NelderMead | Method::Grid(_) => {
            // Simplex: z₀ and z₀ + h e_i, h = 0.1 (grid refinement: 0.05).
            let h = if matches!(params.method, Method::Grid(_)) {
                0.05
            } else {
                0.1
            };
            let mut simplex = vec![z0.clone()];
            for i in 0..p {
                let mut v = z0.clone();
                v[i] += if v[i] + h <= 1.0 { h } else { -h };
                simplex.push(v);
            }
            let solver = NelderMead::new(simplex)
                .with_sd_tolerance(params.tolerance)
                .map_err(|e| Error::Numerical(e.to_string()))?;
            Executor::new(problem, solver)
                .configure(|s| s.max_iters(budget as u64))
                .run()
                .map(|_| ())
        }
        Method::ParticleSwarm => {
            let particles = params.particles.unwrap_or((6 * p).max(12));
            let iters = (budget.saturating_sub(1) / particles).max(1);
            let solver = ParticleSwarm::new((vec![-0.5; p], vec![1.5; p]), particles)
                .with_rng_generator(Xoshiro256PlusPlus::seed_from_u64(splitmix64(seed ^ 0x5A5A)));
            Executor::new(problem, solver)
                .configure(|s| s.max_iters(iters as u64))
                .run()
                .map(|_| ())
        }
        Method::SimulatedAnnealing => {
            let t0 = params.temperature;
            let steps = budget.max(2) as f64;
            let cooling = (1e-4f64).powf(1.0 / steps);
            let solver = SimulatedAnnealing::new_with_rng(
                t0,
                Xoshiro256PlusPlus::seed_from_u64(splitmix64(seed ^ 0x3C3C)),
            )
            .map_err(|e| Error::Numerical(e.to_string()))?
            .with_temp_func(SATempFunc::Exponential(cooling));
            Executor::new(problem, solver)
                .configure(|s| {
                    s.param(z0.clone())
                        .cost(if best_value.is_finite() {
                            best_value / scale
                        } else {
                            f64::INFINITY
                        })
                        .max_iters(budget as u64)
                })
                .run()
                .map(|_| ())
        }
    };
    match outcome {
        Ok(()) => {}
        Err(e) if e.downcast_ref::<BudgetSpent>().is_some() => {}
        Err(e) => return Err(Error::Numerical(format!("optimiser failed: {e}"))),
    }
    let mut evals = record.into_inner().expect("history lock");
    if polish_budget > 1 {
        let best = evals
            .iter()
            .filter(|e| e.value.is_finite())
            .min_by(|a, b| a.value.total_cmp(&b.value))
            .map(|e| e.layout.clone());
        if let Some(best) = best {
            let mut nm = params.clone();
            nm.method = Method::NelderMead;
            let z = space.coordinates(&best)?;
            let polish = run_start(
                space,
                ev,
                &nm,
                splitmix64(seed ^ 0x0F0F),
                polish_budget,
                Some(z),
                false,
            )?;
            evals.extend(polish);
        }
    }
    Ok(evals)
}
