//! Drive dynamics: a first-order lag with an optional slew-rate limit per channel.
//!
//! Each channel (motor torque, each pair's amplifier) follows its command `c` by
//! `ẏ = ω (c − y)`, `ω = 2π f_b`, with `|ẏ| ≤ S` when a slew rate `S` is set. Over a
//! substep of length `h` with `c` constant the solution is exact and piecewise:
//!
//! - while `ω |c − y| > S` the output ramps at `±S` (slew-limited), reaching the band
//!   `|c − y| = S/ω` after `t* = (|c − y₀| − S/ω)/S`;
//! - then `y(t) = c + (y − c) e^{−ω t}` (linear lag);
//! - `ω = 0` with `S > 0`: a pure rate limiter (ramp at `S` until `y = c`);
//!   `ω = 0`, `S = 0`: ideal, `y = c`.
//!
//! [`Lag::advance`] returns the mean of `y` over the substep (what a step of a
//! fixed-input integrator should apply) and leaves `y` at the end value. For the loop
//! analysis the slew limit is inactive (small signals) and a lagged channel is
//! `ż = −ω z + ω c`, applied `z` ([`ActuatorBank::state_space`]).

use crate::model::ActuatorDynamics;
use nalgebra::DMatrix;

/// One lagged, slew-limited channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lag {
    omega: f64,
    slew: f64,
    value: f64,
    command: f64,
}

impl Lag {
    /// A channel with bandwidth `bandwidth_hz` (0 = no lag) and slew limit `slew_rate`
    /// (units/s, 0 = none), at rest at 0. Panics on negative or non-finite values (settings
    /// are checked by [`ActuatorDynamics::validate`]).
    #[track_caller]
    pub fn new(bandwidth_hz: f64, slew_rate: f64) -> Self {
        assert!(
            bandwidth_hz.is_finite()
                && bandwidth_hz >= 0.0
                && slew_rate.is_finite()
                && slew_rate >= 0.0,
            "lag: bandwidth {bandwidth_hz} Hz, slew {slew_rate}"
        );
        Lag {
            omega: std::f64::consts::TAU * bandwidth_hz,
            slew: slew_rate,
            value: 0.0,
            command: 0.0,
        }
    }

    /// True when the output follows the command at once.
    pub fn is_ideal(&self) -> bool {
        self.omega <= 0.0 && self.slew <= 0.0
    }

    /// True when the channel has a lag state (`ω > 0`).
    pub fn is_lagged(&self) -> bool {
        self.omega > 0.0
    }

    /// Pole `ω = 2π f_b` (rad/s).
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// Sets output and command to `v`.
    pub fn reset(&mut self, v: f64) {
        self.value = v;
        self.command = v;
    }

    /// Sets the command held from now on (an ideal channel applies it at once).
    pub fn set_command(&mut self, c: f64) {
        self.command = c;
        if self.is_ideal() {
            self.value = c;
        }
    }

    /// The applied output now.
    pub fn value(&self) -> f64 {
        self.value
    }

    /// Advances by `dt` (s) with the held command; returns the mean output over `dt`.
    pub fn advance(&mut self, dt: f64) -> f64 {
        if self.is_ideal() || dt <= 0.0 {
            self.value = if self.is_ideal() {
                self.command
            } else {
                self.value
            };
            return self.value;
        }
        let c = self.command;
        let y0 = self.value;
        let gap = c - y0;
        let sign = gap.signum();
        let band = if self.omega > 0.0 {
            self.slew / self.omega
        } else {
            0.0
        };
        // Slew-limited ramp first.
        let mut t = 0.0;
        let mut y = y0;
        let mut integral = 0.0;
        if self.slew > 0.0 && gap.abs() > band {
            let t_star = (gap.abs() - band) / self.slew;
            let tr = t_star.min(dt);
            integral += y * tr + 0.5 * sign * self.slew * tr * tr;
            y += sign * self.slew * tr;
            t = tr;
        }
        let rest = dt - t;
        if rest > 0.0 {
            if self.omega > 0.0 {
                let e = (-self.omega * rest).exp();
                integral += c * rest + (y - c) * (1.0 - e) / self.omega;
                y = c + (y - c) * e;
            } else {
                // Pure rate limiter that has reached the command.
                y = c;
                integral += c * rest;
            }
        }
        self.value = y;
        integral / dt
    }
}

/// The drives of the arm: motor torque and one amplifier per pair.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorBank {
    /// Motor torque channel (N m).
    pub motor: Lag,
    /// Pair voltage channels (V).
    pub pzt: Vec<Lag>,
}

impl ActuatorBank {
    /// The drives of `dynamics` for `pairs` pairs, at rest.
    pub fn new(dynamics: &ActuatorDynamics, pairs: usize) -> Self {
        ActuatorBank {
            motor: Lag::new(dynamics.motor_bandwidth_hz, 0.0),
            pzt: vec![Lag::new(dynamics.pzt_bandwidth_hz, dynamics.pzt_slew_rate); pairs],
        }
    }

    /// Sets the held commands `τ`, `U` (p).
    #[track_caller]
    pub fn set_command(&mut self, tau: f64, u: &[f64]) {
        assert_eq!(u.len(), self.pzt.len(), "actuator bank: voltages");
        self.motor.set_command(tau);
        for (lag, &ui) in self.pzt.iter_mut().zip(u) {
            lag.set_command(ui);
        }
    }

    /// Advances all channels by `dt`; writes the mean applied torque and voltages over
    /// the substep.
    #[track_caller]
    pub fn advance(&mut self, dt: f64, tau: &mut f64, u: &mut [f64]) {
        assert_eq!(u.len(), self.pzt.len(), "actuator bank: voltages");
        *tau = self.motor.advance(dt);
        for (lag, ui) in self.pzt.iter_mut().zip(u) {
            *ui = lag.advance(dt);
        }
    }

    /// Sets every channel to rest at 0.
    pub fn reset(&mut self) {
        self.motor.reset(0.0);
        self.pzt.iter_mut().for_each(|l| l.reset(0.0));
    }

    /// Small-signal state space from the commands `c = [τ, U]` to the applied inputs:
    /// `ż = A z + B c`, `applied = C z + D c`, one state per lagged channel
    /// (`A = −ω`, `B = ω`, `C = 1`); an unlagged channel has `D = 1` (slew limits are
    /// inactive for small signals). Returns `(A, B, C, D)`.
    pub fn state_space(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let channels: Vec<&Lag> = std::iter::once(&self.motor).chain(&self.pzt).collect();
        let nc = channels.len();
        let lagged: Vec<usize> = (0..nc).filter(|&i| channels[i].is_lagged()).collect();
        let na = lagged.len();
        let mut a = DMatrix::zeros(na, na);
        let mut b = DMatrix::zeros(na, nc);
        let mut c = DMatrix::zeros(nc, na);
        let mut d = DMatrix::zeros(nc, nc);
        for (s, &i) in lagged.iter().enumerate() {
            let w = channels[i].omega;
            a[(s, s)] = -w;
            b[(s, i)] = w;
            c[(i, s)] = 1.0;
        }
        for i in 0..nc {
            if !channels[i].is_lagged() {
                d[(i, i)] = 1.0;
            }
        }
        (a, b, c, d)
    }
}
