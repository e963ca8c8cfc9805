//! `max-freq` (column `max_freq`, maximised): the weighted, normalised frequencies
//! `Σ_k w_k f_k / f_k⁰` over the first m modes, f⁰ the bare beam's, equal weights
//! `w_k = 1/m` unless given. Computed with the frequency columns by
//! [`super::super::frequency::FrequencyEvaluator`].

use super::{Descriptor, Kind};
use crate::placement::Sense;

/// The registry entry of `max-freq`.
pub(super) const DESCRIPTOR: Descriptor = Descriptor {
    criterion: super::Criterion::MaxFreq,
    name: "max-freq",
    column: "max_freq",
    sense: Sense::Max,
    help: "Weighted normalised frequencies Σ w_k f_k / f_k⁰ (maximised)",
    value_label: "max_freq = Σ w_k f_k/f_k⁰",
    kind: Kind::Frequencies,
};

/// The default weights of `m` modes: `1/m` each.
pub(super) fn equal_weights(m: usize) -> Vec<f64> {
    vec![1.0 / m as f64; m]
}
