//! Search over pair layouts: argmin optimisers (Nelder–Mead, particle swarm, simulated
//! annealing) and a grid search with Nelder–Mead refinement (docs/simulation.md#optimisers).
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

mod adapters;
mod engine;
mod grid;
mod observer;
mod params;
mod space;
mod start;

pub use engine::{
    all_failed, optimise, optimise_observed, search_observed, Evaluation, OptimiseResult,
};
pub use observer::{NoObserver, SearchObserver};
pub use params::{Method, OptimiseParams};
pub use space::PlacementSpace;
