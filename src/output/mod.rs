//! Output files: the sweep file (CSV with resume, shards and their merge) and the search
//! journal.

mod journal;
mod sweep_file;
mod sweep_merge;

pub use journal::Journal;
pub use sweep_file::{format_f64, run_sweep, sweep_stem, SweepOptions, SweepSummary};
pub use sweep_merge::merge_shards;
