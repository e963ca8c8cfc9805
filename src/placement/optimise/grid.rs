//! The grid method: every ordered feasible combination of the caller's start values
//! (from the one enumeration, [`Feasibility::combinations`]), evaluated in parallel, then
//! one Nelder–Mead refinement from the best.
//!
//! [`Feasibility::combinations`]: crate::placement::Feasibility::combinations

use rayon::prelude::*;

use super::engine::{splitmix64, Eval, Evaluation};
use super::params::OptimiseParams;
use super::space::PlacementSpace;
use super::start::run_start;
use crate::model::Layout;
use crate::{Error, Result};

/// Grid points (in parallel), then one Nelder–Mead refinement from the best.
pub(super) fn grid_search<F>(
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
