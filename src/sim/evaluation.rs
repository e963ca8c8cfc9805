//! The study → plant → controller factory and the sweep-friendly [`evaluate`]: the FE
//! clamped modes of a layout projected into a [`ReducedModel`], the controller of a
//! [`ControllerKind`] designed for it, and one closed-loop run. It sits in the simulation
//! layer so that the placement criteria (one layer up) can call it.
//!
//! [`simulate_checked`] and [`evaluate_checked`] are the same run through [`closed_loop`]
//! (so output feedback and the drives are honoured) with the beam and patch surface
//! strains tracked by [`strain_probes`] (`ε = z Σ_k φ_k''(x) q_k` at the surface height `z`),
//! and the run's [`Validity`] against the study's `[limits]`; [`move_check`] is the move's
//! rigid-torque feasibility before any run.

use crate::control::{
    sampled_loop, sampled_loop_after_stop, spectral_radius, AfterStopFilter, CompositeController,
    CompositeDesign, Controller, Estimator, Feedback, NoControl, OutputModel, PztRateFeedback,
    Reference, SlidingMode, SmcController, SmcPztController,
};
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::fe::{ModalSolver, Modes};
use crate::model::{Boundary, ControllerKind, FeedbackKind, Layout, Study};
use crate::sim::{
    Actuator, Drives, EstimationError, Metrics, MoveCheck, OutputFeedback, RunSettings, Saturation,
    SensorBank, Simulator, StrainProbes, TimeHistory, Validity,
};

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

/// Runs `kind` on `plant` with the study's run settings (optionally recording), with
/// full-state feedback and the study's drives (use [`closed_loop`] for output feedback:
/// it needs the FE modes for the gauges).
pub fn simulate_model(
    study: &Study,
    plant: &ReducedModel,
    kind: ControllerKind,
    sim: &mut Simulator,
    history: Option<&mut TimeHistory>,
) -> Result<Metrics> {
    let state = Study {
        control: crate::model::ControlSettings {
            feedback: FeedbackKind::State,
            ..study.control.clone()
        },
        ..study.clone()
    };
    closed_loop(&state, plant, None, kind, sim, history, 0).map(|r| r.metrics)
}

/// One closed-loop run and, with output feedback, its observer.
#[derive(Debug, Clone)]
pub struct LoopRun {
    /// The run's metrics; the loop radius is the one of the loop the run closes
    /// (with the estimator and the drive lags when present).
    pub metrics: Metrics,
    /// The observer (output feedback only).
    pub observer: Option<ObserverRun>,
}

/// The estimator of an output-feedback run and its estimation errors.
#[derive(Debug, Clone)]
pub struct ObserverRun {
    /// The free-hub Kalman filter.
    pub estimator: Estimator,
    /// RMS estimation errors over the run.
    pub error: EstimationError,
    /// Spectral radius of the estimation-error transition `A − L C A`.
    pub error_radius: f64,
    /// The filter of the locked beam that takes over after a braked stop (state
    /// `[q, q']`), if the sensors observe the locked beam.
    pub locked: Option<Estimator>,
}

/// Runs `kind` on `plant` (its pairs at `sensing.0`, projected from the FE modes
/// `sensing.1`; both needed with `control.feedback = "output"`: the gauges sit under the
/// pairs) with the study's feedback, sensors and drives.
/// `candidate` seeds the sensor noise with `study.sensor_seed` (one generator per run:
/// the noise does not depend on threads or evaluation order).
///
/// With output feedback the loop spectral radius is [`sampled_loop`] with the estimator
/// (controller, filter on the controller's modes, plant on all its modes: spillover) and
/// the drive lags; with full-state feedback and lagged drives, [`sampled_loop`] with the
/// drives; otherwise the driver's own radius. With the brake, the radius after the stop is
/// [`sampled_loop_after_stop`] likewise: with the filter that takes over on the locked
/// beam (or the free filter when the sensors cannot observe the locked beam) under output
/// feedback, with the drives under full state and lagged drives, else the driver's.
#[allow(clippy::too_many_arguments)]
pub fn closed_loop(
    study: &Study,
    plant: &ReducedModel,
    sensing: Option<(&Layout, &Modes)>,
    kind: ControllerKind,
    sim: &mut Simulator,
    history: Option<&mut TimeHistory>,
    candidate: u64,
) -> Result<LoopRun> {
    let mut c = build_controller(kind, study, plant)?;
    closed_loop_with(study, plant, sensing, c.as_mut(), sim, history, candidate)
}

/// [`closed_loop`] with a controller built by the caller (by [`build_controller`] for
/// `study` and `plant`; it is reset before the run), e.g. to report a design error of
/// its own before the run without designing twice.
pub fn closed_loop_with(
    study: &Study,
    plant: &ReducedModel,
    sensing: Option<(&Layout, &Modes)>,
    c: &mut dyn Controller,
    sim: &mut Simulator,
    history: Option<&mut TimeHistory>,
    candidate: u64,
) -> Result<LoopRun> {
    let settings = RunSettings::from_study(study);
    let limits = Saturation {
        max_torque: settings.max_torque,
        max_voltage: settings.max_voltage,
    };
    let mut drives = Drives::new(limits, &study.drives, plant.pairs());
    let ideal = drives.holds();
    // Ideal drives apply the saturated command itself: the saturation stage alone.
    let mut saturation = limits;
    let stage: &mut dyn Actuator = if ideal { &mut saturation } else { &mut drives };
    let t_e = study.trajectory.t_end;
    let rest = Reference {
        angle: study.trajectory.theta_end,
        rate: 0.0,
        accel: 0.0,
    };
    let period = settings.period();
    match study.control.feedback {
        FeedbackKind::State => {
            // The driver's own (full-state) radius only when it is the loop's.
            let mut m = sim.run_loop(plant, c, stage, None, &settings, history, ideal)?;
            if !ideal {
                let t = t_e.max(0.0) + period;
                m.loop_spectral_radius =
                    sampled_loop(plant, c, rest, t, period, &study.drives, Feedback::State)?.radius;
                if settings.brake {
                    m.loop_spectral_radius_after_stop = Some(
                        sampled_loop_after_stop(
                            plant,
                            c,
                            rest,
                            t,
                            period,
                            &study.drives,
                            Feedback::State,
                            None,
                        )?
                        .radius,
                    );
                }
            }
            Ok(LoopRun {
                metrics: m,
                observer: None,
            })
        }
        FeedbackKind::Output => {
            let (layout, modes) = sensing.ok_or_else(|| {
                Error::invalid(
                    "control.feedback",
                    "output feedback needs the FE mode shapes of the plant",
                )
            })?;
            let n = study.modes.count.min(plant.modes());
            let model = plant.truncated(n);
            let on_plant = OutputModel::new(&study.sensors, &study.arm, layout, plant, modes)?;
            let on_model = OutputModel::new(&study.sensors, &study.arm, layout, &model, modes)?;
            let bank = SensorBank::new(on_plant.clone(), study.sensor_seed, candidate, true);
            let mut fb = OutputFeedback::new(
                bank,
                &model,
                &on_model,
                &study.sensors,
                period,
                settings.max_torque,
                settings.max_voltage,
            )?;
            // The radius is the estimated loop's (below), not the driver's full-state one.
            let mut m = sim.run_loop(plant, c, stage, Some(&mut fb), &settings, history, false)?;
            let t = t_e.max(0.0) + period;
            m.loop_spectral_radius = sampled_loop(
                plant,
                c,
                rest,
                t,
                period,
                &study.drives,
                Feedback::Estimated {
                    sensors: &on_plant,
                    estimator: fb.estimator(),
                },
            )?
            .radius;
            if settings.brake {
                let filter = match fb.locked_estimator() {
                    Some(e) => AfterStopFilter::Locked(e),
                    None => AfterStopFilter::Free(fb.estimator()),
                };
                m.loop_spectral_radius_after_stop = Some(
                    sampled_loop_after_stop(
                        plant,
                        c,
                        rest,
                        t,
                        period,
                        &study.drives,
                        Feedback::Estimated {
                            sensors: &on_plant,
                            estimator: fb.estimator(),
                        },
                        Some(filter),
                    )?
                    .radius,
                );
            }
            let error_radius = spectral_radius(&fb.estimator().error_transition());
            Ok(LoopRun {
                metrics: m,
                observer: Some(ObserverRun {
                    estimator: fb.estimator().clone(),
                    error: fb.error(),
                    error_radius,
                    locked: fb.locked_estimator().cloned(),
                }),
            })
        }
    }
}

/// Points along the beam at which the surface strain is tracked (evenly spaced, ends
/// included): 41, a 2.5 % pitch, fine enough for the curvature of the first few modes.
pub const STRAIN_BEAM_POINTS: usize = 41;

/// Points over each patch at which its outer-surface strain is tracked (ends and
/// interior, evenly spaced): 5.
pub const STRAIN_PATCH_POINTS: usize = 5;

/// The strain probes of `plant` from its FE `modes` (see [`StrainProbes`]): the beam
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
/// `control.max_torque`, see [`MoveCheck`]).
pub fn move_check(study: &Study, plant: &ReducedModel) -> MoveCheck {
    let s = RunSettings::from_study(study);
    MoveCheck::new(
        plant.j0,
        &s.trajectory,
        s.max_torque,
        study.limits.rigid_torque_fraction,
    )
}

/// The physical validity of the last run of `sim` against `study.limits` (see
/// [`Validity::assess`]).
pub fn assess_run(study: &Study, metrics: &Metrics, sim: &Simulator) -> Validity {
    Validity::assess(
        metrics,
        &sim.extremes(),
        study.arm.beam.length,
        study.arm.beam.youngs_modulus,
        &study.limits,
    )
}

/// [`closed_loop`] of `kind` on `plant` (projected from `modes` with `layout`, the
/// sensing of output feedback) with strain tracking, and the run's physical validity
/// against `study.limits`.
#[allow(clippy::too_many_arguments)]
pub fn simulate_checked(
    study: &Study,
    layout: &Layout,
    plant: &ReducedModel,
    modes: &Modes,
    kind: ControllerKind,
    sim: &mut Simulator,
    history: Option<&mut TimeHistory>,
    candidate: u64,
) -> Result<(LoopRun, Validity)> {
    sim.set_strain_probes(Some(strain_probes(study, layout, plant, modes)));
    let r = closed_loop(
        study,
        plant,
        Some((layout, modes)),
        kind,
        sim,
        history,
        candidate,
    );
    let run = match r {
        Ok(run) => run,
        Err(e) => {
            sim.set_strain_probes(None);
            return Err(e);
        }
    };
    let v = assess_run(study, &run.metrics, sim);
    sim.set_strain_probes(None);
    Ok((run, v))
}

/// [`evaluate`] with the run's physical validity (strain tracked; output feedback and
/// drives as in [`closed_loop`]).
pub fn evaluate_checked(
    study: &Study,
    layout: &Layout,
    controller: ControllerKind,
    ws: &mut EvalWorkspace,
) -> Result<(Metrics, Validity)> {
    let (plant, modes) = plant_and_modes(study, layout, &mut ws.solver)?;
    let candidate = layout_index(layout);
    simulate_checked(
        study,
        layout,
        &plant,
        &modes,
        controller,
        &mut ws.sim,
        None,
        candidate,
    )
    .map(|(run, v)| (run.metrics, v))
}

/// Candidates a lockstep closed-loop evaluation takes at once.
pub const LOCKSTEP_LANES: usize = 4;

/// [`evaluate_checked`] of every layout of `layouts` (at most [`LOCKSTEP_LANES`]), in order;
/// results as if evaluated one after another with `ws`.
pub fn evaluate_checked_many(
    study: &Study,
    layouts: &[Layout],
    controller: ControllerKind,
    ws: &mut EvalWorkspace,
) -> Vec<Result<(Metrics, Validity)>> {
    layouts
        .iter()
        .map(|l| evaluate_checked(study, l, controller, ws))
        .collect()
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
/// # use sfm_place::sim::{evaluate, EvalWorkspace};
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
    let (plant, modes) = plant_and_modes(study, layout, &mut ws.solver)?;
    let candidate = layout_index(layout);
    closed_loop(
        study,
        &plant,
        Some((layout, &modes)),
        controller,
        &mut ws.sim,
        None,
        candidate,
    )
    .map(|r| r.metrics)
}

/// The candidate index of a layout for the noise seed: a hash of its pair starts (bit
/// patterns, FNV-1a), so that the same layout gets the same noise in any sweep, shard,
/// thread count or evaluation order.
pub fn layout_index(layout: &Layout) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for a in layout.starts() {
        for b in a.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}
