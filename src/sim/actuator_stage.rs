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
//! input is piecewise constant at sub-step granularity (the default `etdrk4` then splits
//! the period into sub-steps of at most `simulation.step`, as `rk4` does, so a lag is
//! resolved as finely under either integrator). The integrators need no change: they see
//! a held input per step either way.

use crate::control::{ActuatorBank, Command, Observation};
use crate::model::ActuatorDynamics;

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

/// The rig's drives as an actuator stage: [`Saturation`] of the command, then the drive
/// lags and the amplifiers' slew limit ([`ActuatorBank`]). Not holding: the driver calls
/// [`Actuator::advance`] before every integrator sub-step, which applies the mean output
/// of each lag over the sub-step (exact for a held command, see [`ActuatorBank`]).
/// With the hub locked the motor command is 0 (and the locked hub ignores τ anyway).
#[derive(Debug, Clone)]
pub struct Drives {
    /// Limits applied to the command.
    pub limits: Saturation,
    /// The lags (state carried across samples).
    pub bank: ActuatorBank,
    clamped: Applied,
}

impl Drives {
    /// Saturation `limits` followed by the lags of `dynamics` for `pairs` pairs, at rest.
    pub fn new(limits: Saturation, dynamics: &ActuatorDynamics, pairs: usize) -> Self {
        Drives {
            limits,
            bank: ActuatorBank::new(dynamics, pairs),
            clamped: Applied {
                tau: 0.0,
                u: vec![0.0; pairs],
            },
        }
    }
}

impl Actuator for Drives {
    fn sample(&mut self, cmd: &Command, braked: bool, out: &mut Applied) -> bool {
        if self.holds() {
            // Ideal drives: the lags' output is the saturated command itself.
            let sat = self.limits.sample(cmd, braked, out);
            self.bank.set_command(out.tau, &out.u);
            return sat;
        }
        let sat = self.limits.sample(cmd, braked, &mut self.clamped);
        self.bank.set_command(self.clamped.tau, &self.clamped.u);
        // The applied input at the sample is the lags' present output.
        out.tau = self.bank.motor.value();
        for (o, lag) in out.u.iter_mut().zip(&self.bank.pzt) {
            *o = lag.value();
        }
        sat
    }

    fn holds(&self) -> bool {
        self.bank.motor.is_ideal() && self.bank.pzt.iter().all(|l| l.is_ideal())
    }

    fn advance(&mut self, _t: f64, h: f64, out: &mut Applied) {
        self.bank.advance(h, &mut out.tau, &mut out.u);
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

    /// A 100 Hz PZT lag driven by a held 10 V step: after the sub-steps covering 1 ms the
    /// output is `10 (1 − e^{−2π·100·0.001})` (exact solution of the first-order lag; the
    /// lag's own piecewise formula is exact, tolerance 1e-12 V for rounding).
    #[test]
    fn drives_follow_the_lag_works() {
        let dyn_ = ActuatorDynamics {
            motor_bandwidth_hz: 0.0,
            pzt_bandwidth_hz: 100.0,
            pzt_slew_rate: 0.0,
        };
        let lim = Saturation {
            max_torque: 5.0,
            max_voltage: 200.0,
        };
        let mut d = Drives::new(lim, &dyn_, 1);
        assert!(!d.holds());
        let mut out = Applied {
            tau: 0.0,
            u: vec![0.0],
        };
        let cmd = Command {
            tau: 1.0,
            u: vec![10.0],
            ..Default::default()
        };
        d.sample(&cmd, false, &mut out);
        assert!(out.u[0].abs() < 1e-300 && (out.tau - 1.0).abs() < 1e-15);
        for k in 0..10 {
            d.advance(k as f64 * 1e-4, 1e-4, &mut out);
        }
        let expected = 10.0 * (1.0 - (-std::f64::consts::TAU * 0.1).exp());
        assert!((d.bank.pzt[0].value() - expected).abs() < 1e-12);
        let ideal = Drives::new(lim, &ActuatorDynamics::default(), 1);
        assert!(ideal.holds());
    }
}
