//! Non-dominated (Pareto) sets of layouts evaluated under several criteria.
//!
//! With objective senses `s_j` (maximise or minimise), point `a` *dominates* `b` when it is
//! at least as good in every objective and strictly better in one:
//!
//! ```text
//! a ≻ b  ⇔  ∀j: a_j ⪰_j b_j  and  ∃j: a_j ≻_j b_j
//! ```
//!
//! The Pareto set is the set of points no other point dominates. Equal points do not
//! dominate each other, so ties are all kept. A point with a NaN objective (a failed
//! evaluation) is never on the set and never dominates another point.
//!
//! The search is the direct O(n² m) comparison, which is exact and fast enough for the
//! grids of a study (a few thousand layouts).

use super::evaluator::Sense;

/// True if `a` dominates `b` under `senses` (see the module docs). NaN in either point
/// gives false.
///
/// Panics if the lengths differ (a bug of the caller).
///
/// # Examples
/// ```
/// use sfm_place::placement::{dominates, Sense};
/// let s = [Sense::Max, Sense::Min];
/// assert!(dominates(&[2.0, 1.0], &[1.0, 1.0], &s));
/// assert!(!dominates(&[2.0, 1.0], &[2.0, 1.0], &s)); // a tie
/// assert!(!dominates(&[2.0, 2.0], &[1.0, 1.0], &s)); // a trade-off
/// ```
#[track_caller]
pub fn dominates(a: &[f64], b: &[f64], senses: &[Sense]) -> bool {
    assert_eq!(a.len(), senses.len(), "one sense per objective");
    assert_eq!(b.len(), senses.len(), "one sense per objective");
    let mut strictly = false;
    for ((&x, &y), s) in a.iter().zip(b).zip(senses) {
        if x.is_nan() || y.is_nan() {
            return false;
        }
        let (better, worse) = match s {
            Sense::Max => (x > y, x < y),
            Sense::Min => (x < y, x > y),
        };
        if worse {
            return false;
        }
        strictly |= better;
    }
    strictly
}

/// Indices (ascending) of the non-dominated points among `points`, each a vector of the
/// objectives in the order of `senses`.
///
/// Panics if a point's length differs from `senses`' (a bug of the caller).
///
/// # Examples
/// ```
/// use sfm_place::placement::{pareto_front, Sense};
/// // Maximise both: (3, 1) and (1, 3) trade off; (2, 2) too; (1, 1) is dominated.
/// let p = [[3.0, 1.0], [1.0, 1.0], [1.0, 3.0], [2.0, 2.0]];
/// assert_eq!(pareto_front(&p, &[Sense::Max, Sense::Max]), [0, 2, 3]);
/// ```
#[track_caller]
pub fn pareto_front<P: AsRef<[f64]>>(points: &[P], senses: &[Sense]) -> Vec<usize> {
    for p in points {
        assert_eq!(p.as_ref().len(), senses.len(), "one sense per objective");
    }
    (0..points.len())
        .filter(|&i| {
            let a = points[i].as_ref();
            !a.iter().any(|v| v.is_nan())
                && !points
                    .iter()
                    .enumerate()
                    .any(|(j, b)| j != i && dominates(b.as_ref(), a, senses))
        })
        .collect()
}
