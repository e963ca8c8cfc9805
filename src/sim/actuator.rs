//! The actuator stage of the sampled loop: from the controller's [`Command`] to the
//! input applied to the plant.
//!
//! At each control sample the driver (1) observes the plant ([`observe`]: the full state
//! today), (2) asks the controller for a command, (3) passes it through an [`Actuator`]
//! and (4) integrates the plant over the period with the applied input. Today's stage is
//! [`Saturation`] (`|τ| ≤ τ_max`, `|U_i| ≤ U_max`, held constant: zero-order hold).
//!
//! An actuator with dynamics (amplifier or motor lag, slew limit) returns `false` from
//! [`Actuator::holds`]; the driver then calls [`Actuator::advance`] before every
//! integrator sub-step and holds the input it writes over that sub-step, so the applied
//! input is piecewise constant at sub-step granularity (use `rk4`, or `etdrk4` with
//! several steps per period, to resolve a lag). The integrators need no change: they see
//! a held input per step either way.

use crate::control::{Command, Observation};

/// Input applied to the plant.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Applied {
    /// Hub torque τ (N m).
    pub tau: f64,
    /// Pair voltages U (p, V).
    pub u: Vec<f64>,
}

/// The stage between the controller's command and the plant.
pub trait Actuator {
    /// At a sample: writes the input applied from now on for the command `cmd` (hub
    /// locked: `braked`) into `out` (whose `u` has length p); returns true when a limit
    /// was active.
    fn sample(&mut self, cmd: &Command, braked: bool, out: &mut Applied) -> bool;
    /// True if the input written by [`Actuator::sample`] is held over the whole period.
    /// Defaults to true.
    fn holds(&self) -> bool {
        true
    }
    /// Evolves `out` to the start `t` of an integrator sub-step of length `h` (only
    /// called when [`Actuator::holds`] is false). Defaults to nothing.
    fn advance(&mut self, _t: f64, _h: f64, _out: &mut Applied) {}
}

/// Saturation with zero-order hold: `τ = clamp(τ_c, ±τ_max)` (0 with the hub locked),
/// `U_i = clamp(U_c,i, ±U_max)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    /// τ_max (N m).
    pub max_torque: f64,
    /// U_max (V).
    pub max_voltage: f64,
}

impl Actuator for Saturation {
    fn sample(&mut self, cmd: &Command, braked: bool, out: &mut Applied) -> bool {
        let mut sat = false;
        out.tau = if braked {
            0.0
        } else {
            if cmd.tau.abs() > self.max_torque {
                sat = true;
            }
            cmd.tau.clamp(-self.max_torque, self.max_torque)
        };
        for (ui, &ci) in out.u.iter_mut().zip(&cmd.u) {
            if ci.abs() > self.max_voltage {
                sat = true;
            }
            *ui = ci.clamp(-self.max_voltage, self.max_voltage);
        }
        sat
    }
}

/// The measurement stage: what the controller sees of the plant state `state` at time
/// `t` (full state today; an estimator replaces this).
pub fn observe<'a>(
    t: f64,
    reference: crate::control::Reference,
    state: &'a [f64],
    braked: bool,
) -> Observation<'a> {
    Observation {
        t,
        reference,
        state,
        braked,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_clamps_and_flags_works() {
        let mut a = Saturation {
            max_torque: 5.0,
            max_voltage: 200.0,
        };
        let mut out = Applied {
            tau: 0.0,
            u: vec![0.0; 2],
        };
        let cmd = Command {
            tau: -7.0,
            u: vec![150.0, 250.0],
            ..Default::default()
        };
        assert!(a.sample(&cmd, false, &mut out));
        assert!((out.tau + 5.0).abs() < 1e-15 && (out.u[1] - 200.0).abs() < 1e-15);
        assert!((out.u[0] - 150.0).abs() < 1e-15);
        let calm = Command {
            tau: 1.0,
            u: vec![10.0, -10.0],
            ..Default::default()
        };
        assert!(!a.sample(&calm, true, &mut out));
        assert!(out.tau.abs() < 1e-300 && (out.u[1] + 10.0).abs() < 1e-15);
    }
}
