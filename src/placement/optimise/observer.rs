//! What a caller sees of a search: every evaluation, and an optional cache of outcomes.

use super::engine::Evaluation;
use crate::model::Layout;

/// What a caller sees of a search while it runs, and an optional cache of evaluations.
///
/// Both methods are called from the evaluating threads (hence `Sync`); the order of the
/// calls among parallel evaluations is not deterministic, the search result is.
pub trait SearchObserver: Sync {
    /// A stored outcome for `layout` (objective value, error message), or `None` to
    /// evaluate the objective. The stored value must be what the objective returns for
    /// that layout (bit for bit) for a replay to follow the original search. Defaults to
    /// `None`.
    fn cached(&self, layout: &Layout) -> Option<(f64, Option<String>)> {
        let _ = layout;
        None
    }

    /// Called after each evaluation (computed or cached; `index` and `start` are not yet
    /// set, `best_so_far` is `+∞`). Defaults to doing nothing.
    fn evaluated(&self, evaluation: &Evaluation) {
        let _ = evaluation;
    }
}

/// The observer that sees nothing and caches nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl SearchObserver for NoObserver {}
