//! Input and output: study files, result files (written atomically), plots.

#[cfg(feature = "plot")]
pub mod plot;
#[cfg(feature = "plot")]
pub mod sweep_plot;
