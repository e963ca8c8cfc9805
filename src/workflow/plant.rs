//! Controller construction from a study, and the sweep-friendly [`evaluate`].

use crate::control::{
    CompositeController, CompositeDesign, Controller, NoControl, PztRateFeedback, SlidingMode,
    SmcController, SmcPztController,
};
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::fe::{ModalSolver, Modes};
use crate::model::{Boundary, ControllerKind, Layout, Study};
use crate::sim::{Metrics, RunSettings, Simulator, TimeHistory};

/// The fast design of the composite controller of `study` for the plant `plant` (on its
/// first `study.modes.count` modes).
pub fn composite_design(study: &Study, plant: &ReducedModel) -> Result<CompositeDesign> {
    let n = study.modes.count;
    if n == 0 || n > plant.modes() {
        return Err(Error::invalid(
            "modes.count",
            format!(
                "must be between 1 and the plant's {} modes, got {n}",
                plant.modes()
            ),
        ));
    }
    CompositeDesign::new(
        &plant.truncated(n),
        &study.control.smc,
        &study.control.lqr,
        1.0 / study.simulation.control_rate,
    )
}

/// Builds the controller `kind` of `study` for the plant `plant` (its first
/// `study.modes.count` modes are the composite controller's model; the PZT rate feedback
/// uses all plant modes).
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
        ControllerKind::Composite => Box::new(CompositeController::new(
            slow(),
            composite_design(study, plant)?,
        )),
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

/// Reusable buffers of [`evaluate`] (modal solver and simulator). One per thread.
#[derive(Debug, Clone, Default)]
pub struct EvalWorkspace {
    /// The FE modal solver.
    pub solver: ModalSolver,
    /// The closed-loop simulator.
    pub sim: Simulator,
}

impl EvalWorkspace {
    /// An empty workspace.
    pub fn new() -> Self {
        Self::default()
    }
}

/// The note for a closed-loop command when the study sets `mesh.boundary = "hub"`, `None`
/// for the clamped boundary.
///
/// The closed-loop model does not read `mesh.boundary`: its assumed modes are always the
/// clamped-root modes of the patched beam, and the hub angle θ is its own coordinate with
/// the hub inertia in `J_0` and the coupling `m_θq`, so the free hub is already in the
/// dynamics. Linearised at rest without control, the model's nonzero frequencies are the
/// free-hub (`"hub"` boundary) frequencies of the frequency model, up to the truncation of
/// the clamped-mode basis (see `tests/hub_boundary.rs`). The boundary key chooses only the
/// frequencies of the frequency criteria and of `modes`; a closed-loop run with `"hub"` is
/// the same run as with `"clamped"`.
pub fn boundary_note(study: &Study) -> Option<String> {
    (study.mesh.boundary == Boundary::Hub).then(|| {
        "mesh.boundary = \"hub\" does not change the closed-loop run: the rigid–flexible \
         model always has the hub angle as a coordinate (clamped assumed modes plus the free \
         hub), so its free-hub frequencies already are the \"hub\" ones; the key sets the \
         boundary of the frequency criteria only"
            .to_string()
    })
}

/// The plant of `study` with `layout`: FE clamped modes (`study.modes.plant` of them,
/// at least `study.modes.count`) projected into a [`ReducedModel`].
pub fn plant_model(
    study: &Study,
    layout: &Layout,
    solver: &mut ModalSolver,
) -> Result<ReducedModel> {
    plant_and_modes(study, layout, solver).map(|(plant, _)| plant)
}

/// [`plant_model`] together with the FE clamped modes it was projected from (for the
/// shapes along the beam, e.g. the surface strain `ε(x) = (h_b/2) Σ φ_k''(x) q_k`).
pub fn plant_and_modes(
    study: &Study,
    layout: &Layout,
    solver: &mut ModalSolver,
) -> Result<(ReducedModel, Modes)> {
    layout.validate(&study.arm, study.min_gap)?;
    let n = study.modes.plant.max(study.modes.count);
    let modes = solver.solve(
        &study.arm,
        layout,
        Boundary::Clamped,
        study.mesh.elements,
        n,
    )?;
    let plant = ReducedModel::from_fe(
        &study.arm,
        layout,
        &modes,
        study.control.piezo_hub_coupling,
        study.damping_ratio,
    )?;
    Ok((plant, modes))
}

/// Closed-loop metrics of `controller` on `study` with the pairs at `layout`: FE modes,
/// reduced model, controller design and the sampled-data run of docs/simulation.md#scenario. No file output;
/// `ws` is reused across calls (sweeps).
///
/// # Examples
/// ```no_run
/// # use sfm_place::model::{ControllerKind, Study};
/// # use sfm_place::workflow::{evaluate, EvalWorkspace};
/// let study = Study::default();
/// let mut ws = EvalWorkspace::new();
/// let m = evaluate(&study, &study.layout, ControllerKind::Smc, &mut ws)?;
/// assert!(m.final_error_rad < 1e-3);
/// # Ok::<(), sfm_place::Error>(())
/// ```
pub fn evaluate(
    study: &Study,
    layout: &Layout,
    controller: ControllerKind,
    ws: &mut EvalWorkspace,
) -> Result<Metrics> {
    let plant = plant_model(study, layout, &mut ws.solver)?;
    simulate_model(study, &plant, controller, &mut ws.sim, None)
}
