//! Desired hub motion: the quintic rest-to-rest profile of docs/simulation.md#desired-motion.
//!
//! `θ_d = θ_0 + (θ_e − θ_0)(10 τ³ − 15 τ⁴ + 6 τ⁵)`, `τ = min(t/t_e, 1)`; velocity and
//! acceleration vanish at both ends.

use crate::model::TrajectorySettings;

/// Desired angle, rate and acceleration at one time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference {
    /// θ_d (rad).
    pub angle: f64,
    /// θ_d' (rad/s).
    pub rate: f64,
    /// θ_d'' (rad/s²).
    pub accel: f64,
}

/// Quintic rest-to-rest move from θ_0 to θ_e in t_e.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    /// Start angle θ_0 (rad).
    pub theta0: f64,
    /// End angle θ_e (rad).
    pub theta_end: f64,
    /// Move time t_e (s), > 0.
    pub t_end: f64,
}

impl From<TrajectorySettings> for Quintic {
    fn from(s: TrajectorySettings) -> Self {
        Quintic {
            theta0: s.theta0,
            theta_end: s.theta_end,
            t_end: s.t_end,
        }
    }
}

impl Quintic {
    /// θ_d alone at time `t` (s) (the integrands' hot path; same polynomial as
    /// [`Quintic::at`]).
    #[inline]
    pub fn angle(&self, t: f64) -> f64 {
        if t >= self.t_end {
            return self.theta_end;
        }
        let s = (t / self.t_end).max(0.0);
        let s3 = s * s * s;
        self.theta0 + (self.theta_end - self.theta0) * (s3 * (10.0 + s * (6.0 * s - 15.0)))
    }

    /// θ_d, θ_d', θ_d'' at time `t` (s); constant θ_e for t ≥ t_e, θ_0 for t ≤ 0.
    #[inline]
    pub fn at(&self, t: f64) -> Reference {
        let d = self.theta_end - self.theta0;
        if t >= self.t_end {
            return Reference {
                angle: self.theta_end,
                rate: 0.0,
                accel: 0.0,
            };
        }
        let s = (t / self.t_end).max(0.0);
        let (s2, s3) = (s * s, s * s * s);
        Reference {
            angle: self.theta0 + d * (10.0 * s3 - 15.0 * s2 * s2 + 6.0 * s3 * s2),
            rate: d * (30.0 * s2 - 60.0 * s3 + 30.0 * s2 * s2) / self.t_end,
            accel: d * (60.0 * s - 180.0 * s2 + 120.0 * s3) / (self.t_end * self.t_end),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_works() {
        let q = Quintic {
            theta0: 0.2,
            theta_end: 1.2,
            t_end: 0.5,
        };
        // Midpoint: half the move, peak rate 15/8 Δ/t_e, zero acceleration.
        let m = q.at(0.25);
        assert!((m.angle - 0.7).abs() < 1e-14);
        assert!((m.rate - 15.0 / 8.0 / 0.5).abs() < 1e-12);
        assert!(m.accel.abs() < 1e-10);
        // Derivatives by central differences (O(h²) ≈ 1e-8 relative).
        let h = 1e-5;
        for &t in &[0.05, 0.13, 0.41] {
            let (a, b, c) = (q.at(t - h), q.at(t), q.at(t + h));
            assert!(((c.angle - a.angle) / (2.0 * h) - b.rate).abs() < 1e-7);
            assert!(((c.rate - a.rate) / (2.0 * h) - b.accel).abs() < 1e-5);
        }
        for &t in &[-0.1, 0.0, 0.05, 0.13, 0.25, 0.41, 0.5, 0.7] {
            // Horner form against the expanded polynomial: round-off only.
            assert!((q.angle(t) - q.at(t).angle).abs() < 1e-14);
        }
        let e = q.at(0.7);
        assert!((e.angle - 1.2).abs() < 1e-15 && e.rate.abs() < 1e-15);
        let z = q.at(0.0);
        assert!((z.angle - 0.2).abs() < 1e-15 && z.rate.abs() < 1e-15 && z.accel.abs() < 1e-15);
    }
}
