//! A grid search of one criterion over two pairs, refined by Nelder–Mead.

use super::{Point, StudyProgress};
use crate::error::Result;
use crate::model::{ControllerKind, Layout, Study};
use crate::placement::{
    optimise, CriteriaEvaluator, Criterion, Grid, Method, OptimiseParams, OptimiseResult,
    PlacementSpace, Sense,
};

/// The objective of criterion `c` for the minimising search (maximised criteria negated).
pub(crate) fn signed(c: Criterion) -> f64 {
    match c.sense() {
        Sense::Max => -1.0,
        Sense::Min => 1.0,
    }
}

/// A grid search of one criterion over two pairs, refined by Nelder–Mead ([`grid_search`]).
pub(crate) struct GridSearch {
    /// The search result; its objective is the criterion times [`signed`].
    pub result: OptimiseResult,
    /// Layouts on the grid.
    pub grid_layouts: usize,
    /// The evaluation budget: the grid's layouts plus the refinement's.
    pub budget: usize,
    /// The best layout and the criterion's value there.
    pub best: Point,
}

/// Searches `criterion` over two pairs of `study`: every layout with starts on a grid of
/// `step`, then Nelder–Mead from the best with `refine` more evaluations (placement
/// resolution 0.1 mm). `parallel` evaluates the grid in parallel; each evaluation advances
/// `progress` by one.
pub(crate) fn grid_search(
    study: &Study,
    criterion: Criterion,
    step: f64,
    refine: usize,
    parallel: bool,
    progress: &dyn StudyProgress,
) -> Result<GridSearch> {
    let pairs = 2;
    let evaluator = CriteriaEvaluator::new(
        study,
        study.modes.count,
        &[criterion],
        ControllerKind::Composite,
    )?;
    let space =
        PlacementSpace::from_arm(&study.arm, pairs, study.min_gap)?.with_resolution(1e-4)?;
    let line = Grid::new(&study.arm, step, 1, study.min_gap)?;
    let values = line.positions();
    let grid_layouts = Grid::new(&study.arm, step, pairs, study.min_gap)?.count() as usize;
    let budget = grid_layouts + refine;
    let params = OptimiseParams::new(Method::Grid(values))
        .with_budget(budget)?
        .with_parallel(parallel)
        .with_tolerance(1e-10)?;
    let sign = signed(criterion);
    let objective = |l: &Layout| -> Result<f64> {
        let v = evaluator.value(criterion, l).map(|v| sign * v);
        progress.advance(1);
        v
    };
    let result = optimise(&space, &objective, &params)?;
    let best = Point {
        placement: result.best.starts().to_vec(),
        value: sign * result.best_value,
    };
    Ok(GridSearch {
        result,
        grid_layouts,
        budget,
        best,
    })
}
