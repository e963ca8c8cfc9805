//! The [`Controller`] role and the data it exchanges with the simulation driver.
//!
//! The driver samples the plant at the control rate, asks the controller for a
//! [`Command`] (unsaturated), saturates it (`|τ| ≤ τ_max`, `|U_i| ≤ U_max`) and holds it
//! (zero-order hold) until the next sample.

use super::Reference;

/// What the controller sees at a sample: time, desired motion and the full plant state.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Sample time t (s).
    pub t: f64,
    /// Desired angle, rate, acceleration at t.
    pub reference: Reference,
    /// Plant state `[θ, q_1 … q_N, θ', q_1' … q_N']` (N plant modes).
    pub state: &'a [f64],
    /// The hub is locked (braked stop, docs/simulation.md#braked-stop).
    pub braked: bool,
}

impl Observation<'_> {
    /// Number of plant modes N.
    pub fn plant_modes(&self) -> usize {
        (self.state.len() - 2) / 2
    }
    /// Hub angle θ (rad).
    pub fn theta(&self) -> f64 {
        self.state[0]
    }
    /// Hub rate θ' (rad/s).
    pub fn theta_rate(&self) -> f64 {
        self.state[self.plant_modes() + 1]
    }
    /// Modal coordinates q (N).
    pub fn q(&self) -> &[f64] {
        let n = self.plant_modes();
        &self.state[1..=n]
    }
    /// Modal rates q' (N).
    pub fn q_rate(&self) -> &[f64] {
        let n = self.plant_modes();
        &self.state[n + 2..2 * n + 2]
    }
}

/// Unsaturated controller output of one sample, with the quantities the time history
/// records.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Command {
    /// Total hub torque τ = τ_s + τ_f (N m), before saturation.
    pub tau: f64,
    /// Slow (sliding-mode) torque τ_s (N m), full and unsaturated.
    pub tau_s: f64,
    /// Fast (LQR) torque τ_f (N m).
    pub tau_f: f64,
    /// Pair voltages U (p, V), before saturation.
    pub u: Vec<f64>,
    /// Sliding variable s (rad/s).
    pub s: f64,
    /// Switching gain ψ (rad/s²).
    pub psi: f64,
}

impl Command {
    /// A zero command for `pairs` pairs.
    pub fn zeros(pairs: usize) -> Self {
        Command {
            u: vec![0.0; pairs],
            ..Default::default()
        }
    }

    /// Sets every entry to zero (keeps the voltage vector's length).
    pub fn clear(&mut self) {
        self.tau = 0.0;
        self.tau_s = 0.0;
        self.tau_f = 0.0;
        self.s = 0.0;
        self.psi = 0.0;
        self.u.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// A sampled-data controller (docs/control.md#sampled-data-loop): one call per control sample.
///
/// Controllers with memory (e.g. the previous sliding variable for the backward
/// difference `s'`) expose it through [`Controller::memory`] / [`Controller::set_memory`]
/// so that the loop can be linearised including those states.
pub trait Controller: Send {
    /// Short name (`none`, `smc`, `smc-pzt`, `composite`).
    fn name(&self) -> &'static str;
    /// Forgets all memory (start of a run).
    fn reset(&mut self);
    /// Writes the unsaturated command for the observation into `out` (whose `u` has
    /// length p).
    fn command(&mut self, obs: &Observation<'_>, out: &mut Command);
    /// Number of memory states. Defaults to 0.
    fn memory_len(&self) -> usize {
        0
    }
    /// Copies the memory states into `out` (length [`Controller::memory_len`]).
    fn memory(&self, _out: &mut [f64]) {}
    /// Sets the memory states (and marks the memory as valid).
    fn set_memory(&mut self, _m: &[f64]) {}
    /// The law's parameters for a lockstep run of several candidates
    /// ([`super::LaneLaw`]); `None`: the lockstep run calls this controller itself.
    /// Defaults to `None`.
    fn lane_terms(&self) -> Option<super::LaneTerms<'_>> {
        None
    }
}

/// No control: τ = U = 0.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoControl;

impl Controller for NoControl {
    fn name(&self) -> &'static str {
        "none"
    }
    fn reset(&mut self) {}
    fn command(&mut self, _obs: &Observation<'_>, out: &mut Command) {
        out.clear();
    }
}
