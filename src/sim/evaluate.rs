//! Controller construction from a study, and the sweep-friendly [`evaluate`].

use super::metrics::{Metrics, TimeHistory};
use super::simulation::{RunSettings, Simulator};
use crate::control::{
    Controller, NoControl, PztRateFeedback, SlidingMode, SmcController, SmcPztController,
};
use crate::dynamics::ReducedModel;
use crate::error::Result;
use crate::model::{ControllerKind, Study};

/// Builds the controller `kind` of `study` for the plant `plant` (its first
/// `study.modes.count` modes are the controller's model).
pub fn build_controller(
    kind: ControllerKind,
    study: &Study,
    plant: &ReducedModel,
) -> Result<Box<dyn Controller>> {
    let period = 1.0 / study.simulation.control_rate;
    let slow = || SlidingMode::new(study.control.smc, plant.j0, period);
    Ok(match kind {
        ControllerKind::None => Box::new(NoControl),
        ControllerKind::Smc => Box::new(SmcController { slow: slow() }),
        ControllerKind::SmcPzt => Box::new(SmcPztController {
            slow: slow(),
            pzt: PztRateFeedback::new(plant, study.control.pzt.rate_gain),
        }),
        ControllerKind::Composite => {
            return Err(crate::Error::invalid(
                "controller",
                "composite not built yet",
            ))
        }
    })
}

/// Runs `kind` on `plant` with the study's run settings (optionally recording).
pub fn simulate_model(
    study: &Study,
    plant: &ReducedModel,
    kind: ControllerKind,
    sim: &mut Simulator,
    history: Option<&mut TimeHistory>,
) -> Result<Metrics> {
    let mut c = build_controller(kind, study, plant)?;
    sim.run(plant, c.as_mut(), &RunSettings::from_study(study), history)
}
