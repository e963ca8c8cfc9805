//! `residual-vibration` (column `j_res`, minimised): the vibration energy `J_res` (J s)
//! left after the end of the move, integrated over the rest of the closed-loop run with
//! the chosen controller (the closed-loop evaluation of the workflow layer).

use super::{Descriptor, Kind};
use crate::placement::Sense;
use crate::sim::Metrics;

/// The registry entry of `residual-vibration`.
pub(super) const DESCRIPTOR: Descriptor = Descriptor {
    criterion: super::Criterion::ResidualVibration,
    name: "residual-vibration",
    column: "j_res",
    sense: Sense::Min,
    help: "Closed-loop residual vibration energy J_res after the move (minimised)",
    value_label: "J_res (J s)",
    kind: Kind::ClosedLoop(j_res),
};

/// The value of the criterion: `j_res` of the run's metrics.
fn j_res(metrics: &Metrics) -> f64 {
    metrics.j_res
}
