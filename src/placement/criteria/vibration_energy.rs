//! `vibration-energy` (column `j_vib`, minimised): the vibration energy `J_vib` (J s)
//! integrated over the whole closed-loop run of the reference manoeuvre with the chosen
//! controller (the closed-loop evaluation of the workflow layer).

use super::{Descriptor, Kind};
use crate::placement::Sense;
use crate::sim::Metrics;

/// The registry entry of `vibration-energy`.
pub(super) const DESCRIPTOR: Descriptor = Descriptor {
    criterion: super::Criterion::VibrationEnergy,
    name: "vibration-energy",
    column: "j_vib",
    sense: Sense::Min,
    help: "Closed-loop vibration energy J_vib (minimised)",
    value_label: "J_vib (J s)",
    kind: Kind::ClosedLoop(j_vib),
};

/// The value of the criterion: `j_vib` of the run's metrics.
fn j_vib(metrics: &Metrics) -> f64 {
    metrics.j_vib
}
