//! Placement: layout grids, criteria, sweeps and optimisers (docs/simulation.md#placement).
//!
//! The exhaustive sweep: a [`Grid`] of ordered, non-overlapping layouts (the one
//! enumeration, with the one [`Feasibility`] rule) is evaluated by an [`Evaluator`] in
//! parallel by [`sweep_rows`], which hands rows in rank order to a [`RowSink`] (the
//! in-memory [`TableSink`], or the CSV file of the output layer) and progress to an
//! [`Observer`]. Trade-offs between criteria: [`pareto_front`].

mod criteria;
mod enumerate;
mod evaluator;
mod frequency;
mod optimise;
mod pareto;
mod progress;
mod sweep;
mod table;

pub use criteria::{
    check_loop, CriteriaEvaluator, CriteriaWorkspace, Criterion, Descriptor,
    CLOSED_LOOP_FAILED_PREFIX, INVALID_PREFIX, MARGINAL_RADIUS_TOL, REGISTRY,
};
pub use enumerate::{shard_range, Feasibility, Grid};
#[cfg(test)]
pub(crate) use evaluator::assert_many_is_one_by_one;
pub use evaluator::{column_sense, is_frequency_column, mac, Evaluator, Sense};
pub use frequency::{FrequencyEvaluator, FrequencySolver};
pub use optimise::{
    all_failed, optimise, optimise_observed, search_observed, Evaluation, Method, NoObserver,
    OptimiseParams, OptimiseResult, PlacementSpace, SearchObserver,
};
pub use pareto::{dominates, pareto_front};
pub use progress::{Observer, Silent};
pub use sweep::{sweep_rows, Row, RowSink, SweepColumns, SweepSpec, TableSink, CHAIN};
pub use table::SweepTable;
