//! Search over pair layouts: argmin optimisers (Nelder–Mead, particle swarm, simulated
//! annealing) and a grid search with Nelder–Mead refinement (SPEC §7 "Search").
//!
//! # Feasible reparametrisation
//! The decision variables are the starts `0 ≤ a_1`, `a_{i+1} ≥ a_i + L_p + g`,
//! `a_p ≤ L − L_p` (p pairs of length `L_p`, minimum gap `g`). With the slack
//! `S = L − p L_p − (p − 1) g ≥ 0`, every feasible layout is
//! `a_i = (i − 1)(L_p + g) + s_i` with `0 ≤ s_1 ≤ … ≤ s_p ≤ S`. The solvers work on an
//! unconstrained vector `z ∈ ℝ^p` mapped by
//!
//! `z ↦ fold(z) ∈ [0, 1]^p ↦ sort ↦ s = S · sorted(fold(z))`, `fold(x)` = the triangle wave
//! of period 2 (`x` reflected into `[0, 1]`),
//!
//! so every evaluated layout is feasible, the map is continuous, and the constraint
//! boundaries (`a_1 = 0`, touching pairs `s_i = s_{i+1}`, `a_p = L − L_p`) are ordinary
//! points that a solver can cross in both directions: no bound piles up candidates. The
//! particle swarm searches the box `[−½, 3/2]^p` (it clamps particles to its bounds; a
//! clamped coordinate folds to the neutral ½, and the fold of a uniform start on that box
//! is uniform on `[0, 1]`).
//!
//! # Engine
//! - Multi-start: `starts` independent runs, start `k` seeded by `splitmix64(seed + k)`;
//!   the evaluation budget is split evenly among them; runs execute in parallel with rayon
//!   (`parallel`), results are collected by start index, so the result and the history's
//!   order are the same for any thread count.
//! - One level of parallelism (no nested rayon loops): with several starts the starts run
//!   in parallel and each run evaluates sequentially; with one start the particle swarm's
//!   population is evaluated in parallel instead; the grid's points are evaluated in
//!   parallel and its refinement is sequential.
//! - A [`SearchObserver`] sees every evaluation (progress, journals) and may answer an
//!   evaluation from a cache ([`SearchObserver::cached`]); since every search is a
//!   deterministic function of the values it receives, a cache holding the exact values of
//!   an earlier run of the same search replays that run (resume after an interruption).
//! - Nelder–Mead and annealing runs begin with a short random screen
//!   ([`OptimiseParams::with_screen`]; the first start's screen also holds the P + 1
//!   vertices of the feasible set: k pairs packed at the root, the rest at the tip) and
//!   start from its best point; each run normalises
//!   the objective by `|f(z₀)|` of its starting point (so tolerances and the annealing
//!   temperature are relative); the history keeps the raw values.
//! - Objective failures (`Err`, NaN) are recorded and seen by the solver as `+∞`.
//! - The budget is enforced per evaluation: a run stops when it is spent, whatever the
//!   solver's own iteration state; the best layout comes from the history.
//! - Particle swarm evaluates each population in parallel (rayon, collected by index) when
//!   it is the only level of parallelism (one start).
//! - Particle swarm and annealing end with a Nelder–Mead polish from the run's best point,
//!   on a fraction of the run's budget (`polish`, default 0.2; 0 for the pure method).
//! - Grid: the caller's candidate start values, all ordered feasible combinations (others
//!   are skipped, never evaluated), evaluated in parallel; then Nelder–Mead from the best.
//!
//! # References
//! - J. A. Nelder, R. Mead, "A simplex method for function minimization", Comput. J. 7(4),
//!   1965, 308–313.
//! - J. Kennedy, R. Eberhart, "Particle swarm optimization", Proc. ICNN'95, 1995.
//! - S. Kirkpatrick, C. D. Gelatt, M. P. Vecchi, "Optimization by simulated annealing",
//!   Science 220, 1983, 671–680.

use std::sync::Mutex;
use std::time::Instant;

use argmin::core::{CostFunction, Executor, SyncAlias};
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::ParticleSwarm;
use argmin::solver::simulatedannealing::{Anneal, SATempFunc, SimulatedAnnealing};
use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

use super::enumerate::Feasibility;
use crate::model::{Arm, Layout};
use crate::{Error, Result};

/// The feasible set of p-pair layouts on a beam, with its reparametrisation (module docs).
#[derive(Clone, Debug)]
pub struct PlacementSpace {
    beam_length: f64,
    patch_length: f64,
    min_gap: f64,
    pairs: usize,
    slack: f64,
    resolution: f64,
}

impl PlacementSpace {
    /// `pairs` pairs of length `patch_length` (m) on a beam of `beam_length` (m), neighbours
    /// at least `min_gap` (m) apart.
    ///
    /// Errors: [`Error::InvalidParameter`] (key `placement.pairs`) if `pairs = 0` or the
    /// pairs do not fit (`S < 0`); key `placement.min_gap` if the gap is negative; key
    /// `beam.length` / `actuator.length` for non-positive lengths.
    pub fn new(beam_length: f64, patch_length: f64, pairs: usize, min_gap: f64) -> Result<Self> {
        if !(beam_length.is_finite() && beam_length > 0.0) {
            return Err(Error::invalid(
                "beam.length",
                format!("{beam_length} m must be > 0"),
            ));
        }
        if !(patch_length.is_finite() && patch_length > 0.0) {
            return Err(Error::invalid(
                "actuator.length",
                format!("{patch_length} m must be > 0"),
            ));
        }
        if !(min_gap.is_finite() && min_gap >= 0.0) {
            return Err(Error::invalid(
                "placement.min_gap",
                format!("{min_gap} m must be ≥ 0"),
            ));
        }
        if pairs == 0 {
            return Err(Error::invalid(
                "placement.pairs",
                "at least one pair is needed",
            ));
        }
        let p = pairs as f64;
        let slack = beam_length - p * patch_length - (p - 1.0) * min_gap;
        if slack < -1e-12 * beam_length {
            return Err(Error::invalid(
                "placement.pairs",
                format!(
                    "{pairs} pairs of {patch_length} m with gaps of {min_gap} m do not fit on \
                     {beam_length} m"
                ),
            ));
        }
        Ok(PlacementSpace {
            beam_length,
            patch_length,
            min_gap,
            pairs,
            slack: slack.max(0.0),
            resolution: 0.0,
        })
    }

    /// Placement resolution r (m, ≥ 0): the free offsets `s_i` of [`Self::layout`] are
    /// rounded to multiples of r (and kept ≤ S), so every layout lies on a lattice of
    /// spacing r shifted by the pitch `L_p + g`, and neighbouring pairs either touch or
    /// leave at least r between them. This keeps the FE mesh free of the needle elements
    /// that a pair end a few nanometres from the root or from a neighbour would create
    /// (their stiffness ~ 1/l³ ruins the conditioning: spurious frequency changes and
    /// failed eigen-solves). 0: no rounding. Defaults to 0.
    pub fn with_resolution(mut self, resolution: f64) -> Result<Self> {
        if !(resolution.is_finite() && resolution >= 0.0) {
            return Err(Error::invalid(
                "optimise.resolution",
                format!("{resolution} m must be ≥ 0"),
            ));
        }
        self.resolution = resolution;
        Ok(self)
    }

    /// The placement resolution (m), 0 for none.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The space of `pairs` pairs of the arm's actuator on its beam.
    pub fn from_arm(arm: &Arm, pairs: usize, min_gap: f64) -> Result<Self> {
        Self::new(arm.beam.length, arm.actuator.length, pairs, min_gap)
    }

    /// Number of pairs p (= number of search coordinates).
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// The slack `S = L − p L_p − (p − 1) g` (m): free length to distribute.
    pub fn slack(&self) -> f64 {
        self.slack
    }

    /// The layout of search coordinates `z` (any reals; see the module docs).
    #[track_caller]
    pub fn layout(&self, z: &[f64]) -> Layout {
        assert_eq!(
            z.len(),
            self.pairs,
            "{} coordinates for {} pairs",
            z.len(),
            self.pairs
        );
        let mut u: Vec<f64> = z.iter().map(|&x| fold(x)).collect();
        u.sort_by(f64::total_cmp);
        let pitch = self.patch_length + self.min_gap;
        let last = self.beam_length - self.patch_length;
        let r = self.resolution;
        let starts = u
            .iter()
            .enumerate()
            .map(|(i, &ui)| {
                let mut s = self.slack * ui;
                if r > 0.0 {
                    s = ((s / r).round() * r).min(self.slack);
                }
                (i as f64 * pitch + s).clamp(0.0, last.max(0.0))
            })
            .collect();
        Layout::new(starts)
    }

    /// Search coordinates in `[0, 1]^p` of a feasible layout (the inverse of [`Self::layout`]
    /// on sorted coordinates). Errors (`placement.pairs`) if the layout is not feasible.
    pub fn coordinates(&self, layout: &Layout) -> Result<Vec<f64>> {
        if !self.is_feasible(layout.starts()) {
            return Err(Error::invalid(
                "placement.pairs",
                format!("layout {:?} is not feasible", layout.starts()),
            ));
        }
        let pitch = self.patch_length + self.min_gap;
        Ok(layout
            .starts()
            .iter()
            .enumerate()
            .map(|(i, &a)| {
                if self.slack > 0.0 {
                    ((a - i as f64 * pitch) / self.slack).clamp(0.0, 1.0)
                } else {
                    0.0
                }
            })
            .collect())
    }

    /// The feasibility rule of this space's pairs.
    pub fn rule(&self) -> Feasibility {
        Feasibility::new(self.beam_length, self.patch_length, self.min_gap)
    }

    /// True if `starts` (ascending) is a feasible layout of this space's pairs
    /// ([`Feasibility::contains`], slack 1e-12 L for round-off as [`Layout::validate`]).
    pub fn is_feasible(&self, starts: &[f64]) -> bool {
        starts.len() == self.pairs && self.rule().contains(starts)
    }
}

/// Triangle wave of period 2: `x` reflected into `[0, 1]` (identity on `[0, 1]`).
fn fold(x: f64) -> f64 {
    if !x.is_finite() {
        return 0.5;
    }
    let r = x.rem_euclid(2.0);
    if r > 1.0 {
        2.0 - r
    } else {
        r
    }
}

/// What a caller sees of a search while it runs, and an optional cache of evaluations.
///
/// Both methods are called from the evaluating threads (hence `Sync`); the order of the
/// calls among parallel evaluations is not deterministic, the search result is.
pub trait SearchObserver: Sync {
    /// A stored outcome for `layout` (objective value, error message), or `None` to
    /// evaluate the objective. The stored value must be what the objective returns for
    /// that layout (bit for bit) for a replay to follow the original search. Defaults to
    /// `None`.
    fn cached(&self, layout: &Layout) -> Option<(f64, Option<String>)> {
        let _ = layout;
        None
    }

    /// Called after each evaluation (computed or cached; `index` and `start` are not yet
    /// set, `best_so_far` is `+∞`). Defaults to doing nothing.
    fn evaluated(&self, evaluation: &Evaluation) {
        let _ = evaluation;
    }
}

/// The observer that sees nothing and caches nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl SearchObserver for NoObserver {}

/// The search method.
#[derive(Clone, Debug)]
pub enum Method {
    /// Nelder–Mead simplex from a random point (per start).
    NelderMead,
    /// Particle swarm (argmin's default weights), population evaluated in parallel.
    ParticleSwarm,
    /// Simulated annealing with exponential cooling and uniform moves shrinking with the
    /// temperature.
    SimulatedAnnealing,
    /// Every ordered feasible combination of these start values (m), then Nelder–Mead from
    /// the best one. Infeasible combinations are skipped without evaluation.
    Grid(Vec<f64>),
}

/// Settings of a search. Build with [`OptimiseParams::new`] and the `with_*` setters.
#[derive(Clone, Debug)]
pub struct OptimiseParams {
    method: Method,
    starts: usize,
    seed: u64,
    budget: usize,
    parallel: bool,
    particles: Option<usize>,
    tolerance: f64,
    temperature: f64,
    polish: f64,
    screen: Option<usize>,
}

impl OptimiseParams {
    /// Defaults for `method` (see each setter).
    pub fn new(method: Method) -> Self {
        OptimiseParams {
            method,
            starts: 4,
            seed: 0,
            budget: 2000,
            parallel: true,
            particles: None,
            tolerance: 1e-12,
            temperature: 0.1,
            polish: 0.2,
            screen: None,
        }
    }

    /// Random points drawn and evaluated at the beginning of each Nelder–Mead or annealing
    /// start; the run starts from the best of them (0 or 1: from one random point).
    /// Defaults to `min(10 P, budget per start / 4)`: on the multimodal placement
    /// landscapes a local solver from one random point ends in a secondary maximum for a
    /// good share of the starts, a short screen puts it in the main basin.
    pub fn with_screen(mut self, points: usize) -> Self {
        self.screen = Some(points);
        self
    }

    /// Fraction of each particle-swarm / annealing run's budget spent on a final Nelder–Mead
    /// polish from the run's best point (0: none, pure global method; < 1). Both global
    /// methods locate the basin well but converge slowly inside it. Defaults to 0.2.
    pub fn with_polish(mut self, fraction: f64) -> Result<Self> {
        if !(fraction.is_finite() && (0.0..1.0).contains(&fraction)) {
            return Err(Error::invalid("optimise.polish", "must be in [0, 1)"));
        }
        self.polish = fraction;
        Ok(self)
    }

    /// Number of independent starts (≥ 1; the grid method always uses one refinement from
    /// the best grid point). Defaults to 4.
    pub fn with_starts(mut self, starts: usize) -> Result<Self> {
        if starts == 0 {
            return Err(Error::invalid("optimise.starts", "must be ≥ 1"));
        }
        self.starts = starts;
        Ok(self)
    }

    /// Seed of all random choices (starting points, swarm, annealing). Defaults to 0.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Total number of objective evaluations (all starts together; for the grid, grid points
    /// included). Defaults to 2000.
    pub fn with_budget(mut self, budget: usize) -> Result<Self> {
        if budget == 0 {
            return Err(Error::invalid("optimise.budget", "must be ≥ 1"));
        }
        self.budget = budget;
        Ok(self)
    }

    /// Evaluate starts, swarm populations and grid points in parallel (rayon). Results do not
    /// depend on it. Defaults to true.
    pub fn with_parallel(mut self, parallel: bool) -> Self {
        self.parallel = parallel;
        self
    }

    /// Swarm size (≥ 2). Defaults to `max(12, 6 p)`.
    pub fn with_particles(mut self, particles: usize) -> Result<Self> {
        if particles < 2 {
            return Err(Error::invalid("optimise.particles", "must be ≥ 2"));
        }
        self.particles = Some(particles);
        Ok(self)
    }

    /// Nelder–Mead stopping tolerance on the standard deviation of the simplex values,
    /// relative to `|f(z₀)|` (> 0). Defaults to 1e-12.
    pub fn with_tolerance(mut self, tolerance: f64) -> Result<Self> {
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(Error::invalid("optimise.tolerance", "must be > 0"));
        }
        self.tolerance = tolerance;
        Ok(self)
    }

    /// Initial annealing temperature relative to `|f(z₀)|` (> 0); it cools exponentially to
    /// 1e-4 of that over the run's budget. Defaults to 0.1.
    pub fn with_temperature(mut self, temperature: f64) -> Result<Self> {
        if !(temperature.is_finite() && temperature > 0.0) {
            return Err(Error::invalid("optimise.temperature", "must be > 0"));
        }
        self.temperature = temperature;
        Ok(self)
    }

    /// The method.
    pub fn method(&self) -> &Method {
        &self.method
    }
}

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
    let Some((best_value, best)) = best else {
        let first = history
            .iter()
            .find_map(|e| e.error.clone())
            .unwrap_or_default();
        return Err(Error::Numerical(format!(
            "optimisation: all {} evaluations failed (first error: {first})",
            history.len()
        )));
    };
    Ok(OptimiseResult {
        best,
        best_value,
        start_best,
        history,
    })
}

/// Grid points (in parallel), then one Nelder–Mead refinement from the best.
fn grid_search<F>(
    space: &PlacementSpace,
    ev: &Eval<'_, F>,
    params: &OptimiseParams,
    values: &[f64],
) -> Result<Vec<(usize, Vec<Evaluation>)>>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    sorted.dedup_by(|a, b| (*a - *b).abs() <= 1e-15 * space.beam_length);
    let layouts = space.rule().combinations(&sorted, space.pairs);
    if layouts.is_empty() {
        return Err(Error::invalid(
            "optimise.grid",
            "no feasible combination of the grid values",
        ));
    }
    if layouts.len() >= params.budget {
        return Err(Error::invalid(
            "optimise.grid",
            format!(
                "{} grid layouts do not leave room for refinement in a budget of {}",
                layouts.len(),
                params.budget
            ),
        ));
    }
    let evaluate_one = |layout: &Layout| ev.evaluate(layout);
    let grid: Vec<Evaluation> = if params.parallel {
        layouts.par_iter().map(evaluate_one).collect()
    } else {
        layouts.iter().map(evaluate_one).collect()
    };
    let best = grid
        .iter()
        .filter(|e| e.value.is_finite())
        .min_by(|a, b| a.value.total_cmp(&b.value))
        .map(|e| e.layout.clone());
    let mut runs = vec![(0, grid)];
    if let Some(best) = best {
        let z0 = space.coordinates(&best)?;
        let remaining = params.budget - runs[0].1.len();
        let mut sequential = params.clone();
        sequential.parallel = false;
        let refine = run_start(
            space,
            ev,
            &sequential,
            splitmix64(params.seed),
            remaining,
            Some(z0),
            false,
        )?;
        runs.push((1, refine));
    }
    Ok(runs)
}

/// The objective with its observer and the search's clock.
struct Eval<'a, F> {
    objective: &'a F,
    observer: &'a dyn SearchObserver,
    clock: Instant,
}

impl<F> Eval<'_, F>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    /// Evaluates the objective once (or takes the observer's cached outcome), catching
    /// failures, and tells the observer.
    fn evaluate(&self, layout: &Layout) -> Evaluation {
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

/// The budget of a run is spent (stops the argmin executor).
#[derive(Debug)]
struct BudgetSpent;

impl std::fmt::Display for BudgetSpent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("evaluation budget spent")
    }
}

impl std::error::Error for BudgetSpent {}

/// The argmin problem of one run: maps coordinates to layouts, records every evaluation.
struct RunProblem<'a, F> {
    space: &'a PlacementSpace,
    ev: &'a Eval<'a, F>,
    budget: usize,
    parallel: bool,
    /// Objective divisor `|f(z₀)|` (1 if that is 0 or not finite).
    scale: f64,
    record: &'a Mutex<Vec<Evaluation>>,
    /// Initial annealing temperature (relative).
    t0: f64,
    /// Move generator of the annealing (sequential solver: one lock per move).
    rng: Mutex<Xoshiro256PlusPlus>,
}

impl<F> RunProblem<'_, F>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    fn remaining(&self) -> usize {
        self.budget
            .saturating_sub(self.record.lock().expect("history lock").len())
    }
}

impl<F> CostFunction for RunProblem<'_, F>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, z: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        if self.remaining() == 0 {
            return Err(argmin::core::Error::new(BudgetSpent));
        }
        let e = self.ev.evaluate(&self.space.layout(z));
        let v = e.value / self.scale;
        self.record.lock().expect("history lock").push(e);
        Ok(v)
    }

    fn bulk_cost<P>(&self, params: &[P]) -> std::result::Result<Vec<f64>, argmin::core::Error>
    where
        P: std::borrow::Borrow<Vec<f64>> + SyncAlias,
        f64: argmin::core::SendAlias,
        Self: SyncAlias,
    {
        let k = self.remaining().min(params.len());
        let layouts: Vec<Layout> = params[..k]
            .iter()
            .map(|z| self.space.layout(z.borrow()))
            .collect();
        let ev = self.ev;
        let evals: Vec<Evaluation> = if self.parallel {
            layouts.par_iter().map(|l| ev.evaluate(l)).collect()
        } else {
            layouts.iter().map(|l| ev.evaluate(l)).collect()
        };
        let values = evals.iter().map(|e| e.value / self.scale).collect();
        self.record.lock().expect("history lock").extend(evals);
        if k < params.len() {
            return Err(argmin::core::Error::new(BudgetSpent));
        }
        Ok(values)
    }
}

impl<F> Anneal for RunProblem<'_, F>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    type Param = Vec<f64>;
    type Output = Vec<f64>;
    type Float = f64;

    /// Uniform move of half-width `0.25 · T/T₀` (at least 1e-7) in every coordinate, folded
    /// back into `[0, 1]`; `extent` is the current temperature T.
    fn anneal(
        &self,
        z: &Vec<f64>,
        extent: f64,
    ) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        let mut rng = self.rng.lock().expect("rng lock");
        let width = (0.25 * extent / self.t0).max(1e-7);
        Ok(z.iter()
            .map(|&x| fold(x + width * (2.0 * unit(&mut rng) - 1.0)))
            .collect())
    }
}

/// Uniform in [0, 1) from 53 random bits.
fn unit(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// SplitMix64 finaliser: decorrelates consecutive seeds.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One run of the chosen argmin solver; returns its evaluations in solver order.
fn run_start<F>(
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

/// Outcomes by layout key (bit patterns of the starts): value and error message.
type JournalCache = std::collections::HashMap<Vec<u64>, (f64, Option<String>)>;

/// Journal of a search's evaluations: one CSV row per computed evaluation, appended and
/// handed to the operating system at once (no buffering), so a run killed at any point
/// leaves every finished evaluation on disk. Read back as a cache keyed by the exact
/// layout (bit patterns of the starts), it lets a resumed search replay the interrupted
/// one without evaluating again ([`SearchObserver`]).
///
/// File format (`optimize.journal.csv`):
/// ```text
/// # sfm-place search journal: <fingerprint of the search's settings, one line>
/// a1_m,…,aP_m,value,error
/// 0,0.255,-1.0345,            (numbers: shortest round-trip decimals, `inf` if failed)
/// ```
/// A last line without its newline (the kill struck mid-write) is dropped on resume.
/// Evaluations of one search are also memoised in memory: a layout met twice is
/// evaluated once.
#[derive(Debug)]
pub struct Journal {
    path: std::path::PathBuf,
    pairs: usize,
    file: Mutex<std::fs::File>,
    cache: std::sync::RwLock<JournalCache>,
    loaded: usize,
    failure: Mutex<Option<Error>>,
}

const JOURNAL_MAGIC: &str = "# sfm-place search journal: ";

impl Journal {
    /// A new, empty journal at `path` (an existing file is replaced) for a search of
    /// `pairs` pairs with settings `fingerprint` (one line of text that identifies the
    /// search: a resume with another fingerprint is refused).
    pub fn create(path: &std::path::Path, pairs: usize, fingerprint: &str) -> Result<Self> {
        use std::io::Write;
        assert!(!fingerprint.contains('\n'), "fingerprint must be one line");
        let mut file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut head = format!("{JOURNAL_MAGIC}{fingerprint}\n");
        for i in 1..=pairs {
            head.push_str(&format!("a{i}_m,"));
        }
        head.push_str("value,error\n");
        file.write_all(head.as_bytes())
            .map_err(|e| Error::io(path, e))?;
        Ok(Journal {
            path: path.to_path_buf(),
            pairs,
            file: Mutex::new(file),
            cache: Default::default(),
            loaded: 0,
            failure: Mutex::new(None),
        })
    }

    /// Reopens the journal at `path` to continue the search: loads its rows as the cache
    /// and appends after them. A missing file starts a new journal.
    ///
    /// Errors: [`Error::InvalidParameter`] (key `--resume`) if the file is not a journal,
    /// was written by a search with another fingerprint, or a complete row does not parse;
    /// [`Error::Io`] on file errors.
    pub fn resume(path: &std::path::Path, pairs: usize, fingerprint: &str) -> Result<Self> {
        if !path.exists() {
            return Self::create(path, pairs, fingerprint);
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let bad = |reason: String| {
            Error::invalid("--resume", format!("journal {}: {reason}", path.display()))
        };
        // Complete lines only: a row cut by the kill is dropped (and cut off the file).
        let valid = text.rfind('\n').map_or(0, |i| i + 1);
        let mut lines = text[..valid].lines();
        let head = lines.next().unwrap_or("");
        let Some(found) = head.strip_prefix(JOURNAL_MAGIC) else {
            return Err(bad("not a search journal (first line)".into()));
        };
        if found != fingerprint {
            return Err(bad(format!(
                "written by a search with other settings; run without --resume to start \
                 afresh.\n  journal: {found}\n  now:     {fingerprint}"
            )));
        }
        let _header = lines.next();
        let mut cache = std::collections::HashMap::new();
        let mut loaded = 0;
        for (n, line) in lines.enumerate() {
            let mut rdr = csv::ReaderBuilder::new()
                .has_headers(false)
                .from_reader(line.as_bytes());
            let rec = rdr
                .records()
                .next()
                .and_then(|r| r.ok())
                .ok_or_else(|| bad(format!("row {} is not CSV", n + 1)))?;
            if rec.len() != pairs + 2 {
                return Err(bad(format!(
                    "row {} has {} fields, expected {}",
                    n + 1,
                    rec.len(),
                    pairs + 2
                )));
            }
            let num = |i: usize| {
                rec[i]
                    .parse::<f64>()
                    .map_err(|_| bad(format!("row {}: `{}` is not a number", n + 1, &rec[i])))
            };
            let key = (0..pairs)
                .map(|i| num(i).map(f64::to_bits))
                .collect::<Result<Vec<u64>>>()?;
            let value = num(pairs)?;
            let error = (!rec[pairs + 1].is_empty()).then(|| rec[pairs + 1].to_string());
            cache.entry(key).or_insert((value, error));
            loaded += 1;
        }
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        file.set_len(valid as u64).map_err(|e| Error::io(path, e))?;
        drop(file);
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        Ok(Journal {
            path: path.to_path_buf(),
            pairs,
            file: Mutex::new(file),
            cache: std::sync::RwLock::new(cache),
            loaded,
            failure: Mutex::new(None),
        })
    }

    /// Number of rows read back by [`Journal::resume`].
    pub fn loaded(&self) -> usize {
        self.loaded
    }

    /// The first write error, if any (a journal that could not be written does not stop
    /// the search, but the caller must not claim that it can be resumed).
    pub fn finish(self) -> Result<()> {
        match self.failure.into_inner().expect("journal lock") {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    fn key(layout: &Layout) -> Vec<u64> {
        layout.starts().iter().map(|a| a.to_bits()).collect()
    }

    /// Appends a computed evaluation and memoises it.
    fn append(&self, e: &Evaluation) {
        use std::io::Write;
        assert_eq!(
            e.layout.pairs(),
            self.pairs,
            "journal of {} pairs",
            self.pairs
        );
        let mut fields: Vec<String> = e
            .layout
            .starts()
            .iter()
            .map(|&a| crate::output::format_f64(a))
            .collect();
        fields.push(crate::output::format_f64(e.value));
        fields.push(e.error.clone().unwrap_or_default());
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&fields).expect("in-memory CSV write");
        let row = w.into_inner().expect("in-memory CSV flush");
        self.cache
            .write()
            .expect("journal cache lock")
            .entry(Self::key(&e.layout))
            .or_insert((e.value, e.error.clone()));
        let mut file = self.file.lock().expect("journal lock");
        if let Err(err) = file.write_all(&row) {
            let mut failure = self.failure.lock().expect("journal lock");
            if failure.is_none() {
                *failure = Some(Error::io(&self.path, err));
            }
        }
    }
}

impl SearchObserver for Journal {
    fn cached(&self, layout: &Layout) -> Option<(f64, Option<String>)> {
        self.cache
            .read()
            .expect("journal cache lock")
            .get(&Self::key(layout))
            .cloned()
    }

    fn evaluated(&self, evaluation: &Evaluation) {
        if !evaluation.replayed {
            self.append(evaluation);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reparametrisation_is_feasible_works() {
        // Random z of any size map to feasible layouts; the boundary points are reached.
        let space = PlacementSpace::new(0.5, 0.05, 3, 0.01).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        for _ in 0..10_000 {
            let z: Vec<f64> = (0..3)
                .map(|_| 10.0 * (2.0 * unit(&mut rng) - 1.0))
                .collect();
            let l = space.layout(&z);
            assert!(space.is_feasible(l.starts()), "{z:?} → {:?}", l.starts());
        }
        let l = space.layout(&[0.0, 0.0, 1.0]);
        assert!(l.starts()[0].abs() < 1e-15);
        assert!((l.starts()[1] - 0.06).abs() < 1e-15);
        assert!((l.starts()[2] - 0.45).abs() < 1e-15);
        // Inverse on sorted coordinates.
        let z = space.coordinates(&space.layout(&[0.7, 0.2, 0.4])).unwrap();
        assert!(
            (z[0] - 0.2).abs() < 1e-12 && (z[1] - 0.4).abs() < 1e-12 && (z[2] - 0.7).abs() < 1e-12
        );
        assert!((fold(-0.25) - 0.25).abs() < 1e-15 && (fold(1.25) - 0.75).abs() < 1e-15);
    }

    #[test]
    fn resolution_works() {
        // Offsets on multiples of 1e-4 m; pairs touch or keep ≥ 1e-4 m; always feasible.
        let space = PlacementSpace::new(0.4, 0.04, 2, 0.0)
            .unwrap()
            .with_resolution(1e-4)
            .unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        for _ in 0..10_000 {
            let z: Vec<f64> = (0..2).map(|_| 3.0 * unit(&mut rng) - 1.0).collect();
            let a = space.layout(&z);
            let a = a.starts();
            assert!(space.is_feasible(a));
            for (i, &ai) in a.iter().enumerate() {
                let q = (ai - 0.04 * i as f64) / 1e-4;
                // Round-off of one multiplication and one addition only.
                assert!((q - q.round()).abs() < 1e-9, "{a:?}");
            }
            let gap = a[1] - a[0] - 0.04;
            assert!(gap.abs() < 1e-12 || gap > 1e-4 - 1e-12, "{a:?}");
        }
        assert!((space.layout(&[1e-7, 0.5]).starts()[0]).abs() < 1e-15);
        assert!(space.clone().with_resolution(-1.0).is_err());
    }

    #[test]
    fn placement_space_captures_errors() {
        assert!(PlacementSpace::new(0.5, 0.2, 3, 0.0).is_err());
        assert!(PlacementSpace::new(0.5, 0.05, 0, 0.0).is_err());
        assert!(PlacementSpace::new(0.5, 0.05, 2, -0.1).is_err());
        assert!(PlacementSpace::new(0.5, 0.25, 2, 0.0).is_ok()); // exactly fits: S = 0
    }

    /// A search journalled, cut (last row half-written), resumed: the resumed search
    /// evaluates only what the journal lacks and ends with the same history.
    #[test]
    fn journal_resume_works() {
        let dir = std::env::temp_dir().join(format!("sfm-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("j.csv");
        let space = PlacementSpace::new(0.5, 0.05, 2, 0.0).unwrap();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let f = |l: &Layout| -> Result<f64> {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let a = l.starts();
            if a[0] < 0.02 {
                return Err(Error::Numerical(
                    "too close, \"quoted\", to the root".into(),
                ));
            }
            Ok((a[0] - 0.1).powi(2) + (20.0 * a[1]).sin() * 1e-3 + 1.0 / 3.0)
        };
        let params = OptimiseParams::new(Method::NelderMead)
            .with_seed(4)
            .with_budget(400)
            .unwrap();
        let j = Journal::create(&path, 2, "test v1").unwrap();
        let full = optimise_observed(&space, &f, &params, &j).unwrap();
        j.finish().unwrap();
        let computed = calls.swap(0, std::sync::atomic::Ordering::Relaxed);
        assert!(computed < full.evaluations(), "duplicates are memoised");
        // Keep the header and the first 50 rows, then half a row.
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let cut = lines[..52].join("\n") + "\n" + &lines[52][..5];
        std::fs::write(&path, cut).unwrap();
        assert!(Journal::resume(&path, 2, "test v2").is_err());
        let j = Journal::resume(&path, 2, "test v1").unwrap();
        assert_eq!(j.loaded(), 50);
        let again = optimise_observed(&space, &f, &params, &j).unwrap();
        j.finish().unwrap();
        assert_eq!(
            calls.load(std::sync::atomic::Ordering::Relaxed),
            computed - 50
        );
        assert_eq!(full.history.len(), again.history.len());
        for (x, y) in full.history.iter().zip(&again.history) {
            assert_eq!(x.layout.starts(), y.layout.starts());
            assert_eq!(x.value.to_bits(), y.value.to_bits());
            assert_eq!(x.error, y.error);
        }
        // The repaired journal parses completely again.
        let j = Journal::resume(&path, 2, "test v1").unwrap();
        assert_eq!(j.loaded(), computed);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
