//! The multi-start engine: independent seeded runs (in parallel or in turn), their
//! histories joined in start order, the best layout taken from the history.

use std::time::Instant;

use rand_xoshiro::rand_core::RngCore;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

use super::grid::grid_search;
use super::observer::{NoObserver, SearchObserver};
use super::params::{Method, OptimiseParams};
use super::space::PlacementSpace;
use super::start::run_start;
use crate::model::Layout;
use crate::{Error, Result};

/// One objective evaluation.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// Position in the history (0-based).
    pub index: usize,
    /// Start (run) that made it; for the grid method: 0 for grid points, 1 for refinement.
    pub start: usize,
    /// The evaluated layout (always feasible).
    pub layout: Layout,
    /// Objective value, `+∞` if the objective failed.
    pub value: f64,
    /// The objective's error message, if it failed.
    pub error: Option<String>,
    /// Wall time of the evaluation itself (s).
    pub seconds: f64,
    /// Wall time since the search began, at the end of this evaluation (s).
    pub elapsed: f64,
    /// Best value in the history up to and including this entry.
    pub best_so_far: f64,
    /// True if the value came from the observer's cache instead of the objective.
    pub replayed: bool,
}

/// Outcome of a search.
#[derive(Clone, Debug)]
pub struct OptimiseResult {
    /// Best layout found.
    pub best: Layout,
    /// Its objective value.
    pub best_value: f64,
    /// Best value of each start (grid: [grid best, refined best]).
    pub start_best: Vec<f64>,
    /// Every evaluation, in a thread-count independent order (by start, then by solver order).
    pub history: Vec<Evaluation>,
}

impl OptimiseResult {
    /// Number of objective evaluations made.
    pub fn evaluations(&self) -> usize {
        self.history.len()
    }

    /// True when some evaluation succeeded (a finite `best_value`). The result of
    /// [`search_observed`] may have none; that of [`optimise`] always has one.
    pub fn found(&self) -> bool {
        self.best_value.is_finite()
    }
}

/// Minimises `objective` over the feasible layouts of `space` (see the module docs).
///
/// `objective` returns the value to minimise (e.g. `−index` for a criterion to maximise);
/// its errors are recorded in the history and treated as `+∞`.
///
/// Errors: [`Error::InvalidParameter`] for a grid with no feasible combination or more
/// combinations than the budget (key `optimise.grid`); [`Error::Numerical`] if every
/// evaluation failed, or a solver fails internally.
///
/// # Examples
/// ```
/// # use sfm_place::placement::{optimise, Method, OptimiseParams, PlacementSpace};
/// // Two 0.05 m pairs on 0.5 m; bowl centred on (0.1, 0.3).
/// let space = PlacementSpace::new(0.5, 0.05, 2, 0.0)?;
/// let params = OptimiseParams::new(Method::NelderMead).with_seed(1).with_budget(800)?;
/// let res = optimise(&space, &|l: &sfm_place::model::Layout| {
///     let a = l.starts();
///     Ok((a[0] - 0.1).powi(2) + (a[1] - 0.3).powi(2))
/// }, &params)?;
/// assert!((res.best.starts()[0] - 0.1).abs() < 1e-5 && (res.best.starts()[1] - 0.3).abs() < 1e-5);
/// # Ok::<(), sfm_place::Error>(())
/// ```
pub fn optimise<F>(
    space: &PlacementSpace,
    objective: &F,
    params: &OptimiseParams,
) -> Result<OptimiseResult>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    optimise_observed(space, objective, params, &NoObserver)
}

/// [`optimise`] with an observer that sees every evaluation and may answer from a cache
/// (see [`SearchObserver`]). The result does not depend on the observer as long as its
/// cached values are the objective's.
pub fn optimise_observed<F>(
    space: &PlacementSpace,
    objective: &F,
    params: &OptimiseParams,
    observer: &dyn SearchObserver,
) -> Result<OptimiseResult>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    let result = search_observed(space, objective, params, observer)?;
    if !result.found() {
        let first = result.history.iter().find_map(|e| e.error.as_deref());
        return Err(all_failed(result.history.len(), first));
    }
    Ok(result)
}

/// The error of a search in which all `evaluations` failed, quoting the `first` error.
pub fn all_failed(evaluations: usize, first: Option<&str>) -> Error {
    Error::Numerical(format!(
        "optimisation: all {evaluations} evaluations failed (first error: {})",
        first.unwrap_or_default()
    ))
}

/// [`optimise_observed`] that also returns a search in which every evaluation failed:
/// then [`OptimiseResult::found`] is false, `best_value` is `+∞` and `best` is the first
/// evaluated layout, so a caller can still report the whole history.
///
/// Errors: as [`optimise`], except for the case of no successful evaluation.
pub fn search_observed<F>(
    space: &PlacementSpace,
    objective: &F,
    params: &OptimiseParams,
    observer: &dyn SearchObserver,
) -> Result<OptimiseResult>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    let clock = Instant::now();
    let ev = Eval {
        objective,
        observer,
        clock,
    };
    let runs: Vec<(usize, Vec<Evaluation>)> = match &params.method {
        Method::Grid(values) => grid_search(space, &ev, params, values)?,
        _ => {
            let starts = params.starts;
            let per_start = (params.budget / starts).max(1);
            // One level of parallelism: across starts, or inside the single start.
            let outer = params.parallel && starts > 1;
            let mut inner = params.clone();
            inner.parallel = params.parallel && !outer;
            let run = |k: usize| -> Result<(usize, Vec<Evaluation>)> {
                let seed = splitmix64(params.seed.wrapping_add(k as u64));
                let evals = run_start(space, &ev, &inner, seed, per_start, None, k == 0)?;
                Ok((k, evals))
            };
            if outer {
                (0..starts)
                    .into_par_iter()
                    .map(run)
                    .collect::<Result<Vec<_>>>()?
            } else {
                (0..starts).map(run).collect::<Result<Vec<_>>>()?
            }
        }
    };
    finish(runs)
}

/// Concatenates the runs' histories in order, numbers them and tracks the best.
fn finish(runs: Vec<(usize, Vec<Evaluation>)>) -> Result<OptimiseResult> {
    let mut history = Vec::new();
    let mut start_best = Vec::with_capacity(runs.len());
    let mut best: Option<(f64, Layout)> = None;
    for (k, evals) in runs {
        let mut run_best = f64::INFINITY;
        for mut e in evals {
            e.start = k;
            e.index = history.len();
            run_best = run_best.min(e.value);
            if e.value.is_finite() && best.as_ref().is_none_or(|(v, _)| e.value < *v) {
                best = Some((e.value, e.layout.clone()));
            }
            e.best_so_far = best.as_ref().map_or(f64::INFINITY, |(v, _)| *v);
            history.push(e);
        }
        start_best.push(run_best);
    }
    let (best_value, best) = match best {
        Some(b) => b,
        None => {
            let first = history.first().map(|e| e.layout.clone()).ok_or_else(|| {
                Error::Numerical("optimisation: the search evaluated no layout".into())
            })?;
            (f64::INFINITY, first)
        }
    };
    Ok(OptimiseResult {
        best,
        best_value,
        start_best,
        history,
    })
}

/// The objective with its observer and the search's clock.
pub(super) struct Eval<'a, F> {
    pub(super) objective: &'a F,
    pub(super) observer: &'a dyn SearchObserver,
    pub(super) clock: Instant,
}

impl<F> Eval<'_, F>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    /// Evaluates the objective once (or takes the observer's cached outcome), catching
    /// failures, and tells the observer.
    pub(super) fn evaluate(&self, layout: &Layout) -> Evaluation {
        let t = Instant::now();
        let (value, error, replayed) = match self.observer.cached(layout) {
            Some((v, e)) => (v, e, true),
            None => {
                let (v, e) = match (self.objective)(layout) {
                    Ok(v) if v.is_nan() => {
                        (f64::INFINITY, Some("objective returned NaN".to_string()))
                    }
                    Ok(v) => (v, None),
                    Err(e) => (f64::INFINITY, Some(e.to_string())),
                };
                (v, e, false)
            }
        };
        let e = Evaluation {
            index: 0,
            start: 0,
            layout: layout.clone(),
            value,
            error,
            seconds: t.elapsed().as_secs_f64(),
            elapsed: self.clock.elapsed().as_secs_f64(),
            best_so_far: f64::INFINITY,
            replayed,
        };
        self.observer.evaluated(&e);
        e
    }
}

/// Uniform in [0, 1) from 53 random bits.
pub(super) fn unit(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// SplitMix64 finaliser: decorrelates consecutive seeds.
pub(super) fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
