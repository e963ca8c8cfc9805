//! Result files: written atomically (temporary file, fsync, rename), CSV tables and the
//! number format shared by the CSV and JSON outputs.
//!
//! - [`write_atomic`], [`write_atomic_with`], [`create_output_dir`];
//! - [`CsvTable`], [`format_f64`].

mod files;

pub use files::{create_output_dir, format_f64, write_atomic, write_atomic_with, CsvTable};
