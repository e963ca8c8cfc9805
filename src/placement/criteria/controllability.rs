//! `controllability` (column `controllability`, maximised): the Hac–Liu index
//! `(Σ λ_i(W_c)) · (Π λ_i(W_c))^(1/(2n))` of the controllability Gramian `W_c` of the
//! damped modal model of the `modes.count` clamped modes, driven by the pairs' modal
//! inputs `g_q`. An undamped model has an unbounded Gramian, so the criterion needs
//! modal damping ζ > 0.

use nalgebra::DMatrix;

use super::{Descriptor, Kind};
use crate::control::ModalGramian;
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::fe::ModalSolver;
use crate::model::{Boundary, Layout, Study};
use crate::placement::Sense;

/// The registry entry of `controllability`.
pub(super) const DESCRIPTOR: Descriptor = Descriptor {
    criterion: super::Criterion::Controllability,
    name: "controllability",
    column: "controllability",
    sense: Sense::Max,
    help: "Hac–Liu controllability index (maximised; needs damping.ratio > 0)",
    value_label: "Hac–Liu index",
    kind: Kind::Gramian,
};

/// The modal damping ratios of the Gramian, one per mode, checked: bad input (key
/// `damping.ratio`) when ζ ≤ 0.
pub(super) fn damping(study: &Study) -> Result<Vec<f64>> {
    if study.damping_ratio.is_nan() || study.damping_ratio <= 0.0 {
        return Err(Error::invalid(
            "damping.ratio",
            format!(
                "the controllability criterion needs modal damping ζ > 0 (the Gramian of an undamped model is unbounded); got {}",
                study.damping_ratio
            ),
        ));
    }
    Ok(vec![study.damping_ratio; study.modes.count])
}

/// The Hac–Liu index of `layout` on `study`'s arm with damping ratios `zeta`.
pub(super) fn hac_liu(
    study: &Study,
    zeta: &[f64],
    solver: &mut ModalSolver,
    layout: &Layout,
) -> Result<f64> {
    let n = study.modes.count;
    layout.validate(&study.arm, study.min_gap)?;
    let modes = solver.solve(
        &study.arm,
        layout,
        Boundary::Clamped,
        study.mesh.elements,
        n,
    )?;
    let model = ReducedModel::from_fe(
        &study.arm,
        layout,
        &modes,
        study.control.piezo_hub_coupling,
        study.damping_ratio,
    )?;
    let omega: Vec<f64> = model.omega.iter().copied().collect();
    let g_q: DMatrix<f64> = model.g_q.clone();
    Ok(ModalGramian::new(&omega, zeta)?.hac_liu_index(&g_q))
}
