//! Result files: written atomically (temporary file, fsync, rename), CSV tables, the sweep
//! file (CSV with resume, shards and their merge) and the search journal.
//!
//! - [`write_atomic`], [`write_atomic_with`], [`create_output_dir`];
//! - [`CsvTable`], [`format_f64`] (report tables: exponent notation for large and small
//!   magnitudes, `NaN` written out);
//! - [`run_sweep`], [`SweepOptions`], [`SweepSummary`], [`merge_shards`],
//!   [`format_sweep_f64`] (sweep and journal cells: shortest round-trip `{}` notation, NaN
//!   as an empty field, so that resumed and merged files compare byte for byte);
//! - [`Journal`].

mod files;
mod journal;
mod sweep_digest;
mod sweep_file;
mod sweep_merge;

pub use files::{create_output_dir, format_f64, write_atomic, write_atomic_with, CsvTable};
pub use journal::Journal;
pub use sweep_digest::{
    merge_digests, run_sweep_digest, ColumnDigest, DigestSummary, Ranked, SweepDigest,
};
pub use sweep_file::{format_sweep_f64, run_sweep, sweep_stem, SweepOptions, SweepSummary};
pub use sweep_merge::merge_shards;
