//! Progress of long computations (sweeps, searches, studies), seen through one small
//! observer trait. The library only counts work units; drawing (a terminal bar, a log
//! line) is the caller's business. A computation in named stages (the study pipeline)
//! announces each stage with [`Observer::stage`] and counts its units with
//! [`Observer::advance`].

/// Sees the progress of a computation of `total` work units.
///
/// Calls come from the driving thread (sweeps) or from evaluating threads (searches),
/// hence `Sync`; every method defaults to doing nothing.
pub trait Observer: Sync {
    /// The computation begins: `total` units, of which `done` are already finished (a
    /// resumed sweep). Defaults to doing nothing.
    fn start(&self, total: u64, done: u64) {
        let _ = (total, done);
    }

    /// Stage `index` (1-based) of `count` begins: `name`, with `work` units to do (0 if
    /// unknown). Only computations made of stages call it. Defaults to doing nothing.
    fn stage(&self, index: usize, count: usize, name: &str, work: u64) {
        let _ = (index, count, name, work);
    }

    /// `n` more units are finished. Defaults to doing nothing.
    fn advance(&self, n: u64) {
        let _ = n;
    }

    /// The computation ended (completed, or stopped with an error). Defaults to doing
    /// nothing.
    fn finish(&self) {}
}

/// The observer that ignores everything.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Observer for Silent {}
