//! Controller construction from a study, and the sweep-friendly [`evaluate`].

use crate::control::{
    CompositeController, CompositeDesign, Controller, NoControl, PztRateFeedback, SlidingMode,
    SmcController, SmcPztController,
};
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::fe::{ModalSolver, Modes};
use crate::model::{Boundary, ControllerKind, Layout, Study};
use crate::sim::{Metrics, MoveCheck, RunSettings, Simulator, StrainProbes, TimeHistory, Validity};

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

/// Points along the beam at which the surface strain is tracked (evenly spaced, ends
/// included): 41, a 2.5 % pitch, fine enough for the curvature of the first few modes.
pub const STRAIN_BEAM_POINTS: usize = 41;

/// Points over each patch at which its outer-surface strain is tracked (ends and
/// interior, evenly spaced): 5.
pub const STRAIN_PATCH_POINTS: usize = 5;

/// The strain probes of `plant` from its FE `modes` (see `sim::StrainProbes`): the beam
/// surface `z = h_b/2` at [`STRAIN_BEAM_POINTS`] points, and each patch's outer surface
/// `z = h_b/2 + h_p` at [`STRAIN_PATCH_POINTS`] points over its span (just inside its
/// ends, where the curvature of the stiffer patch section applies).
pub fn strain_probes(
    study: &Study,
    layout: &Layout,
    plant: &ReducedModel,
    modes: &Modes,
) -> StrainProbes {
    let n = plant.modes();
    let length = study.arm.beam.length;
    let hb2 = plant.half_thickness;
    let zp = hb2 + study.arm.actuator.thickness;
    let lp = study.arm.actuator.length;
    let mut beam = Vec::with_capacity(STRAIN_BEAM_POINTS * n);
    for j in 0..STRAIN_BEAM_POINTS {
        let x = length * j as f64 / (STRAIN_BEAM_POINTS - 1) as f64;
        beam.extend((0..n).map(|k| hb2 * modes.shape_at(k, x).curvature));
    }
    let mut patch = Vec::with_capacity(layout.pairs() * STRAIN_PATCH_POINTS * n);
    let inset = 1e-6 * lp;
    for &a in layout.starts() {
        for j in 0..STRAIN_PATCH_POINTS {
            let x = a + inset + (lp - 2.0 * inset) * j as f64 / (STRAIN_PATCH_POINTS - 1) as f64;
            patch.extend((0..n).map(|k| zp * modes.shape_at(k, x).curvature));
        }
    }
    StrainProbes::new(n, beam, patch)
}

/// The feasibility of the study's move on `plant` (rigid torque `J_0 max|θ̈_d|` against
/// `control.max_torque`, see `sim::MoveCheck`).
pub fn move_check(study: &Study, plant: &ReducedModel) -> MoveCheck {
    let s = RunSettings::from_study(study);
    MoveCheck::new(
        plant.j0,
        &s.trajectory,
        s.max_torque,
        study.limits.rigid_torque_fraction,
    )
}

/// Runs `kind` on `plant` (projected from `modes` with `layout`) with strain tracking,
/// and assesses the run's physical validity against `study.limits`.
pub fn simulate_checked(
    study: &Study,
    layout: &Layout,
    plant: &ReducedModel,
    modes: &Modes,
    kind: ControllerKind,
    sim: &mut Simulator,
    history: Option<&mut TimeHistory>,
) -> Result<(Metrics, Validity)> {
    sim.set_strain_probes(Some(strain_probes(study, layout, plant, modes)));
    let r = simulate_model(study, plant, kind, sim, history);
    sim.set_strain_probes(None);
    let m = r?;
    let v = Validity::assess(
        &m,
        &sim.extremes(),
        study.arm.beam.length,
        study.arm.beam.youngs_modulus,
        &study.limits,
    );
    Ok((m, v))
}

/// [`evaluate`] with the run's physical validity (strain tracked).
pub fn evaluate_checked(
    study: &Study,
    layout: &Layout,
    controller: ControllerKind,
    ws: &mut EvalWorkspace,
) -> Result<(Metrics, Validity)> {
    let (plant, modes) = plant_and_modes(study, layout, &mut ws.solver)?;
    simulate_checked(study, layout, &plant, &modes, controller, &mut ws.sim, None)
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
