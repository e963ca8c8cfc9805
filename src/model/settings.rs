//! Checked settings of a study besides the arm itself (docs/formats.md#keys). Every `Default` is the
//! reference study's value; the study file parser (`io::study`) fills these structs.

use super::{ActuatorDynamics, Arm, Boundary, Layout, Limits, SensorSettings};
use serde::{Deserialize, Serialize};

/// Finite-element mesh settings (`[mesh]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshSettings {
    /// Target element count over the beam. Defaults to 100.
    pub elements: usize,
    /// Root boundary condition. Defaults to [`Boundary::Clamped`].
    pub boundary: Boundary,
}

impl Default for MeshSettings {
    fn default() -> Self {
        MeshSettings {
            elements: 100,
            boundary: Boundary::Clamped,
        }
    }
}

/// Mode counts (`[modes]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeCounts {
    /// Modes used by the controller and the criteria (n). Defaults to 2.
    pub count: usize,
    /// Modes of the simulated plant (≥ `count`). Defaults to 2.
    pub plant: usize,
}

impl Default for ModeCounts {
    fn default() -> Self {
        ModeCounts { count: 2, plant: 2 }
    }
}

/// Desired hub motion (`[trajectory]`): quintic from `theta0` to `theta_end` in `t_end`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySettings {
    /// Start angle θ_0 (rad). Defaults to 0.
    pub theta0: f64,
    /// End angle θ_e (rad). Defaults to 1.
    pub theta_end: f64,
    /// Move time t_e (s). Defaults to 0.5.
    pub t_end: f64,
}

impl Default for TrajectorySettings {
    fn default() -> Self {
        TrajectorySettings {
            theta0: 0.0,
            theta_end: 1.0,
            t_end: 0.5,
        }
    }
}

/// Simulation settings (`[simulation]`).
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSettings {
    /// Simulated time T (s). Defaults to 2.
    pub duration: f64,
    /// RK4 step (s); must divide the control period. Used by `integrator = "rk4"`, and by
    /// the default ETDRK4 only as the sub-step bound under drive lags. Defaults to 1e-4
    /// ([`SimulationSettings::default_step`]).
    pub step: f64,
    /// Controller sample rate (Hz). Defaults to 2000.
    pub control_rate: f64,
    /// Initial modal coordinates q(0) (plant modes; missing entries are 0). Defaults to empty.
    pub initial_q: Vec<f64>,
    /// Initial hub rate θ'(0) (rad/s). Defaults to 0.
    pub initial_rate: f64,
    /// Hub locks at t_e (docs/simulation.md#braked-stop). Defaults to false.
    pub brake: bool,
    /// Plant integrator between control samples. Defaults to [`IntegratorKind::Etdrk4`].
    pub integrator: IntegratorKind,
}

/// Plant integrator of the closed-loop run (`simulation.integrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    /// Classical RK4 at `simulation.step`: the fine cross-check.
    Rk4,
    /// Exponential RK4 (Cox–Matthews) with the linear part at rest solved exactly, one
    /// step per control period (`simulation.step` bounds the sub-steps only under drive
    /// lags); within 2e-4 relative of the converged RK4 on J_vib and J_res
    /// (docs/simulation.md#accuracy-of-one-step-per-period). The default.
    #[default]
    Etdrk4,
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings {
            duration: 2.0,
            step: 1e-4,
            control_rate: 2000.0,
            initial_q: Vec::new(),
            initial_rate: 0.0,
            brake: false,
            integrator: IntegratorKind::Etdrk4,
        }
    }
}

/// Input of the PZT pairs on the hub equation (docs/model.md#input-on-the-hub-equation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PiezoHubCoupling {
    /// `g_θ = 0` (default): the pair's end moments cancel on the hub.
    Consistent,
    /// `g_θ[i] = κ`, as in the reference formulation.
    Paper,
}

/// Fuzzy sliding-mode parameters (`[control.smc]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmcSettings {
    /// Sliding-surface slope λ (1/s). Defaults to 50.
    pub lambda: f64,
    /// Proportional reaching gain δ (1/s). Defaults to 0.1.
    pub delta: f64,
    /// Scale of s into the fuzzy input S. Defaults to 5.
    pub k1: f64,
    /// Scale of s' into the fuzzy input DS. Defaults to 0.025.
    pub k2: f64,
    /// Scale of the fuzzy output: ψ = k3 Ψ (rad/s²). Defaults to 3.
    pub k3: f64,
    /// Boundary layer φ of sat(s/φ); 0 = pure sign. Defaults to 0.03.
    pub boundary_layer: f64,
}

impl Default for SmcSettings {
    fn default() -> Self {
        SmcSettings {
            lambda: 50.0,
            delta: 0.1,
            k1: 5.0,
            k2: 0.025,
            k3: 3.0,
            boundary_layer: 0.03,
        }
    }
}

/// LQR weight preset (docs/control.md#weights-and-presets).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LqrPreset {
    /// Q and R as given (`q`, `r_torque`, `r_voltage`).
    Paper,
    /// Bryson's rule from `bryson_*`.
    Bryson,
}

/// Which Riccati equation designs the fast gain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LqrKind {
    /// ZOH discretisation at the control period, discrete ARE (default).
    Discrete,
    /// Continuous ARE.
    Continuous,
}

/// Coordinates of the fast subsystem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FastState {
    /// Tip-scaled physical state `[Φ_L (q − q̄); Φ_L q']` (default).
    Physical,
    /// Literal fast-time-scale state `η_1 = (q − q̄)/ε², η_2 = q'/ε` (warns).
    Scaled,
}

/// Model the fast LQR is designed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FastDesign {
    /// The method as published: fast model with the hub free (default).
    Decoupled,
    /// Linearised arm with the slow controller's linear part closed.
    Coupled,
}

/// Fast LQR settings (`[control.lqr]`).
#[derive(Debug, Clone, PartialEq)]
pub struct LqrSettings {
    /// Weight preset. Defaults to [`LqrPreset::Paper`].
    pub preset: LqrPreset,
    /// Diagonal of Q, ordered as the fast state (2n entries). Defaults to
    /// `[350000, 10000, 1000, 100]`.
    pub q: Vec<f64>,
    /// R entry of the torque. Defaults to 2.
    pub r_torque: f64,
    /// R entry of each pair's voltage. Defaults to 3.
    pub r_voltage: f64,
    /// Bryson tip-deflection scale w (m). Defaults to 1e-3.
    pub bryson_tip: f64,
    /// Bryson torque scale τ_B (N m). Defaults to 0.01.
    pub bryson_torque: f64,
    /// Bryson voltage scale U_B (V). Defaults to 200.
    pub bryson_voltage: f64,
    /// Bryson overall state weight ρ. Defaults to 0.1.
    pub bryson_scale: f64,
    /// Riccati equation. Defaults to [`LqrKind::Discrete`].
    pub lqr: LqrKind,
    /// Fast-state coordinates. Defaults to [`FastState::Physical`].
    pub fast_state: FastState,
    /// Fast design model. Defaults to [`FastDesign::Decoupled`].
    pub fast_design: FastDesign,
}

impl Default for LqrSettings {
    fn default() -> Self {
        LqrSettings {
            preset: LqrPreset::Paper,
            q: vec![350000.0, 10000.0, 1000.0, 100.0],
            r_torque: 2.0,
            r_voltage: 3.0,
            bryson_tip: 1e-3,
            bryson_torque: 0.01,
            bryson_voltage: 200.0,
            bryson_scale: 0.1,
            lqr: LqrKind::Discrete,
            fast_state: FastState::Physical,
            fast_design: FastDesign::Decoupled,
        }
    }
}

/// Collocated PZT rate feedback (`[control.pzt]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PztSettings {
    /// Rate gain k_r (V s/rad). Defaults to [`PztSettings::for_arm`]: the published
    /// 3000 V s/rad scaled by `κ_paper/κ`.
    pub rate_gain: f64,
}

impl PztSettings {
    /// The published rate gain k_r (V s/rad), tuned with the reference formulation's κ
    /// ([`crate::model::KappaModel::Paper`]).
    pub const PAPER_RATE_GAIN: f64 = 3000.0;

    /// The default rate feedback of `arm`: the loop gain of the published design kept,
    /// `κ k_r = κ_paper · 3000`, i.e. `k_r = 3000 κ_paper / κ` (V s/rad), with `κ_paper`
    /// the reference formulation's κ of the same arm. The pair moment of the rate
    /// feedback is `κ k_r (φ'(x_1) − φ'(x_0)) q'`, so the damping it adds to each mode
    /// depends on `κ k_r` only: the published design's damping is kept whatever κ model
    /// is chosen (3000 with the paper κ; 1374 with the block-force κ of the reference arm).
    pub fn for_arm(arm: &Arm) -> Self {
        let mut paper = *arm;
        paper.actuator.kappa_model = super::KappaModel::Paper;
        PztSettings {
            rate_gain: Self::PAPER_RATE_GAIN * paper.kappa() / arm.kappa(),
        }
    }
}

/// Controller settings (`[control]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSettings {
    /// Pair input on the hub equation. Defaults to [`PiezoHubCoupling::Consistent`].
    pub piezo_hub_coupling: PiezoHubCoupling,
    /// Torque limit |τ| ≤ τ_max (N m). Defaults to 5.
    pub max_torque: f64,
    /// Slow controller.
    pub smc: SmcSettings,
    /// Fast controller.
    pub lqr: LqrSettings,
    /// PZT rate feedback.
    pub pzt: PztSettings,
    /// What the controller reads (`control.feedback`). Defaults to the plant state.
    pub feedback: FeedbackKind,
}

/// What the controller reads at a sample (`control.feedback`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeedbackKind {
    /// The exact plant state (default).
    #[default]
    State,
    /// The encoder angle and the Kalman filter's estimates from the `[sensors]`.
    Output,
}

impl std::fmt::Display for FeedbackKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FeedbackKind::State => "state",
            FeedbackKind::Output => "output",
        })
    }
}

impl Default for ControlSettings {
    fn default() -> Self {
        ControlSettings {
            piezo_hub_coupling: PiezoHubCoupling::Consistent,
            max_torque: 5.0,
            smc: SmcSettings::default(),
            lqr: LqrSettings::default(),
            pzt: PztSettings::for_arm(&Arm::reference()),
            feedback: FeedbackKind::State,
        }
    }
}

/// Which controller a simulation runs (docs/control.md#controllers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Slow fuzzy SMC plus fast LQR.
    Composite,
    /// Slow controller only.
    Smc,
    /// SMC torque plus collocated PZT rate feedback.
    SmcPzt,
    /// τ = U = 0.
    None,
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ControllerKind::Composite => "composite",
            ControllerKind::Smc => "smc",
            ControllerKind::SmcPzt => "smc-pzt",
            ControllerKind::None => "none",
        })
    }
}

/// A checked study: everything a command needs (docs/formats.md#study-files). Built from a study file by
/// `io::study`; `Study::default()` is the embedded reference study.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// Study name; default output folder `results/<name>/`.
    pub name: String,
    /// The mechanical system.
    pub arm: Arm,
    /// The pair layout (`[placement] pairs`).
    pub layout: Layout,
    /// Minimum gap between neighbouring pairs (m) (`[placement] min_gap`).
    pub min_gap: f64,
    /// Mesh settings.
    pub mesh: MeshSettings,
    /// Mode counts.
    pub modes: ModeCounts,
    /// Modal damping ratio ζ of every mode (`[damping] ratio`).
    pub damping_ratio: f64,
    /// Desired motion.
    pub trajectory: TrajectorySettings,
    /// Simulation settings.
    pub simulation: SimulationSettings,
    /// Controller settings.
    pub control: ControlSettings,
    /// The rig's sensors (`[sensors]`), used with `control.feedback = "output"`.
    pub sensors: SensorSettings,
    /// Seed of the sensor noise (`sensors.seed`); each run's generator is seeded from it
    /// and the candidate's index.
    pub sensor_seed: u64,
    /// Drive dynamics (`[actuator]` `motor_bandwidth`, `amplifier_bandwidth`,
    /// `slew_rate`); ideal by default.
    pub drives: ActuatorDynamics,
    /// Bounds of a physically valid run (`[limits]`).
    pub limits: Limits,
}

impl Default for Study {
    fn default() -> Self {
        Study {
            name: "paper".to_string(),
            arm: Arm::reference(),
            layout: Layout::new(vec![0.0, 0.255]),
            min_gap: 0.0,
            mesh: MeshSettings::default(),
            modes: ModeCounts::default(),
            damping_ratio: 0.0,
            trajectory: TrajectorySettings::default(),
            simulation: SimulationSettings::default(),
            control: ControlSettings::default(),
            sensors: SensorSettings::default(),
            sensor_seed: 0,
            drives: ActuatorDynamics::default(),
            limits: Limits::default(),
        }
    }
}

// ---------------------------------------------------------------------------------------
// Defaults that follow the rest of the study.

/// Relative tolerance of "the integrator step divides the control period".
pub const DIVIDES_TOL: f64 = 1e-9;

impl SimulationSettings {
    /// The reference integrator step (s), used whenever it divides the control period:
    /// five RK4 steps per 2 kHz control period.
    pub const REFERENCE_STEP: f64 = 1e-4;

    /// True when `step` divides the control period `T_c = 1/control_rate`: the ratio
    /// `r = T_c / step` is an integer ≥ 1 to within [`DIVIDES_TOL`] relative.
    pub fn divides(step: f64, control_rate: f64) -> bool {
        let ratio = 1.0 / (control_rate * step);
        ratio.round() >= 1.0 && (ratio - ratio.round()).abs() <= DIVIDES_TOL * ratio
    }

    /// The step nearest to `step` that divides the control period:
    /// `T_c / max(1, round(T_c / step))`, `T_c = 1/control_rate`.
    pub fn nearest_dividing_step(step: f64, control_rate: f64) -> f64 {
        let tc = 1.0 / control_rate;
        tc / (tc / step).round().max(1.0)
    }

    /// The default step for a control rate: [`Self::REFERENCE_STEP`] if it divides the
    /// control period, else the nearest step that does. Defaults to 1e-4 at 2000 Hz.
    ///
    /// One RK4 step per period (`T_c`) is within 0.5 % on the closed-loop metrics wherever
    /// they are well posed, but a free undamped run then loses ~1e-4 … 8e-4 of its energy
    /// over 3 s (docs/simulation.md#accuracy-of-one-step-per-period); the default
    /// integrator, ETDRK4 at one step per period, is not subject to that.
    pub fn default_step(control_rate: f64) -> f64 {
        if Self::divides(Self::REFERENCE_STEP, control_rate) {
            Self::REFERENCE_STEP
        } else {
            Self::nearest_dividing_step(Self::REFERENCE_STEP, control_rate)
        }
    }
}

/// The scales of Bryson's rule for the fast LQR weights (`preset = "bryson"`):
/// `Q = ρ diag(1/w², …, 1/(ω_1 w)², …)`, `R = diag(1/τ_B², 1/U_B², …)`, i.e. each state
/// and input is weighed by the inverse square of its acceptable size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrysonScales {
    /// Tip-deflection scale w (m).
    pub tip: f64,
    /// Torque scale τ_B (N m).
    pub torque: f64,
    /// Voltage scale U_B (V).
    pub voltage: f64,
}

impl BrysonScales {
    /// Beam length over w: w = L/400 (1 mm on the 0.4 m reference beam).
    pub const TIP_FRACTION: f64 = 400.0;
    /// Torque limit over τ_B: τ_B = τ_max/500 (0.01 N m for the reference 5 N m).
    pub const TORQUE_FRACTION: f64 = 500.0;

    /// The default scales for an arm with torque limit `max_torque` (N m): `w = L/400`,
    /// `τ_B = τ_max/500`, `U_B = U_max` (the pairs' voltage limit). On the reference arm
    /// these are the reference values 1e-3 m, 0.01 N m and 200 V; on another arm they
    /// scale with it, so the weights stay meaningful for any beam, limit and mode count
    /// (the rate weight uses the arm's own first frequency ω_1).
    pub fn for_arm(arm: &Arm, max_torque: f64) -> Self {
        BrysonScales {
            tip: arm.beam.length / Self::TIP_FRACTION,
            torque: max_torque / Self::TORQUE_FRACTION,
            voltage: arm.actuator.max_voltage,
        }
    }
}

#[cfg(test)]
mod default_tests {
    use super::*;

    #[test]
    fn default_step_works() {
        // 2000 Hz: T_c = 5e-4 s, 1e-4 divides it (ratio 5): kept exactly.
        assert!(SimulationSettings::divides(1e-4, 2000.0));
        assert!((SimulationSettings::default_step(2000.0) - 1e-4).abs() < 1e-20);
        // 3000 Hz: T_c = 1/3000 s, T_c/1e-4 = 3.33 -> 3 steps of 1/9000 s.
        assert!(!SimulationSettings::divides(1e-4, 3000.0));
        let h = SimulationSettings::default_step(3000.0);
        assert!((h - 1.0 / 9000.0).abs() < 1e-18);
        assert!(SimulationSettings::divides(h, 3000.0));
        // A step longer than the period: one step per period.
        let h = SimulationSettings::nearest_dividing_step(1e-2, 3000.0);
        assert!((h - 1.0 / 3000.0).abs() < 1e-18);
    }

    #[test]
    fn bryson_scales_work() {
        // The reference arm gives the reference scales (studies/paper-brake.toml).
        let s = BrysonScales::for_arm(&Arm::reference(), 5.0);
        assert!((s.tip - 1e-3).abs() < 1e-18);
        assert!((s.torque - 0.01).abs() < 1e-18);
        assert!((s.voltage - 200.0).abs() < 1e-12);
    }
}
