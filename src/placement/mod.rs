//! Placement: layout grids, criteria, sweeps and optimisers (SPEC §7).
//!
//! The exhaustive sweep: a [`Grid`] of ordered, non-overlapping layouts is evaluated by
//! an [`Evaluator`] in parallel by [`run_sweep`], written to `sweep.csv`/`sweep.json`
//! ([`SweepReport`]); shards are joined by [`merge_shards`]. Trade-offs between criteria:
//! [`pareto_front`].

mod criteria;
mod evaluator;
mod frequency;
mod grid;
mod merge;
mod optimise;
mod pareto;
mod report;
mod sweep;

pub use criteria::{
    check_loop, CriteriaEvaluator, CriteriaWorkspace, Criterion, MARGINAL_RADIUS_TOL,
};
pub use evaluator::{column_sense, is_frequency_column, mac, Evaluator, Sense};
pub use frequency::{FrequencyEvaluator, FrequencySolver};
pub use grid::Grid;
pub use merge::merge_shards;
pub use optimise::{
    optimise, optimise_observed, Evaluation, Journal, Method, NoObserver, OptimiseParams,
    OptimiseResult, PlacementSpace, SearchObserver,
};
pub use pareto::{dominates, pareto_front};
pub use report::{
    local_maxima_of, temp_path, write_atomic, BestEntry, GridInfo, LocalMaximum, MacFlag,
    MaximumKind, ModeIdentity, PlacementRule, ReportContext, ShardInfo, SweepReport, SweepTable,
    Timing, MAC_THRESHOLD,
};
pub use sweep::{
    format_f64, run_sweep, shard_range, sweep_stem, SweepOptions, SweepSpec, SweepSummary,
};
