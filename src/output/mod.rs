//! Result files and the data they hold: written atomically (temporary file, fsync,
//! rename), CSV tables, the sweep file (CSV with resume, shards and their merge) and its
//! summary, the search journal, and the result types of a study and of a `simulate` run.
//!
//! - [`write_atomic`], [`write_atomic_with`], [`create_output_dir`]; [`CommitQueue`]
//!   (atomic writes whose disk waits run on a thread of their own);
//! - [`CsvTable`], [`format_f64`] (report tables: exponent notation for large and small
//!   magnitudes, `NaN` written out);
//! - [`run_sweep`], [`SweepOptions`], [`SweepSummary`], [`merge_shards`],
//!   [`format_sweep_f64`] (sweep and journal cells: shortest round-trip `{}` notation, NaN
//!   as an empty field, so that resumed and merged files compare byte for byte);
//! - `SweepTable::read` (a sweep CSV back in memory), [`SweepReport`] (`sweep.json`: best
//!   rows, local maxima, mode-identity flags, the placement rule);
//! - [`Journal`];
//! - [`StudySummary`] and its parts, [`StudyPlan`], [`SensitivityRow`] (`summary.json`);
//! - [`SimulationReport`], [`SimRun`] (the data of a `simulate` run).

mod background_sync;
mod commit_queue;
mod files;
mod journal;
mod simulation;
mod summary;
mod sweep_digest;
mod sweep_file;
mod sweep_merge;
mod sweep_report;

pub(crate) use commit_queue::with_queue;
pub use commit_queue::CommitQueue;
pub use files::{create_output_dir, format_f64, write_atomic, write_atomic_with, CsvTable};
pub use journal::Journal;
pub use simulation::{SimRun, SimulationReport};
pub use summary::{
    distance, find_row, ClosedLoopRun, FrontPoint, ModesSummary, NotRanked, OnePairSummary,
    OptimiseSummary, Parameters, ParetoFront, Point, Rejected, SensitivityRow, Software, StudyPlan,
    StudySummary, Tradeoff, TwoPairSummary, REJECTED_EXAMPLES,
};
pub use sweep_digest::{
    merge_digests, run_sweep_digest, ColumnDigest, DigestSummary, Ranked, SweepDigest,
};
pub use sweep_file::{format_sweep_f64, run_sweep, sweep_stem, SweepOptions, SweepSummary};
pub use sweep_merge::merge_shards;
pub use sweep_report::{
    is_closed_loop_column, local_maxima_of, BestEntry, ClosedLoopSummary, GridInfo, LocalMaximum,
    MacFlag, MaximumKind, ModeIdentity, PlacementRule, ReportContext, ShardInfo, SweepReport,
    Timing, MAC_THRESHOLD,
};
