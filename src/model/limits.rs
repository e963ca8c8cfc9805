//! Limits of a physically valid closed-loop run (the `[limits]` study table).
//!
//! The arm model is linear Euler–Bernoulli beam theory on a rigid hub, with PZT patches
//! bonded on both faces. A run is only meaningful while that model holds and the
//! hardware survives it; [`Limits`] holds the bounds each run is checked against
//! (`sim::Validity`) and the bound on the move itself, checked before anything is
//! simulated (`sim::MoveCheck`).
//!
//! Defaults and their reasoning:
//!
//! - `max_torque_saturation = 0.2`, `max_voltage_saturation = 0.5`: fraction of control
//!   samples at the limit. A hub torque at its limit for a fifth of the run is no longer
//!   the designed loop (the sliding surface is not reached at the designed rate); PZT
//!   voltage saturation is routine in vibration suppression (bang-bang-like damping), so
//!   half of the run is tolerated.
//! - `max_final_error = 0.01` rad, `max_peak_error = 0.1` rad: a rest-to-rest move that
//!   ends more than 0.01 rad (0.57°) from its goal has failed its task; a peak error of
//!   0.1 rad means the hub did not follow the quintic at all.
//! - `tip_deflection_ratio = 0.1`: |w_tip| ≤ 0.1 L. Linear beam theory uses the curvature
//!   w'' for `w''/(1 + w'²)^{3/2}`, an error of ≈ 1.5 w'². A cantilever bent by a tip load
//!   has tip slope w'(L) = 1.5 w(L)/L, so at w/L = 0.1 the slope is 0.15 rad and the
//!   curvature is off by ≈ 3.4 %, the axial shortening `∫ w'²/2 dx ≈ 0.6 w²/L` about 0.6 %
//!   of L: beyond that the model's frequencies and tip kinematics are no longer trustworthy.
//! - `patch_strain = 500e-6`: PZT ceramic is brittle in tension; its tensile strength is
//!   about 30 MPa and its Young's modulus about 63 GPa, so it cracks near
//!   30e6 / 63e9 ≈ 476 µε (rounded to 500 µε; the manufacturers' data sheets give
//!   500–600 µε as the dynamic tensile limit). Depoling fields are not checked here.
//! - `beam_yield_stress = 250e6` Pa, `beam_strain_fraction = 0.5`: the beam's surface
//!   strain must stay below half its yield strain σ_y / E_b (the reference beam is a
//!   glass–epoxy strip, E_b ≈ 25 GPa, whose tensile strength is ≈ 250–300 MPa; half of
//!   it keeps the run in the linear, fatigue-safe range).
//! - `rigid_torque_fraction = 0.5`: the rigid-body torque of the desired move,
//!   `J_0 max|θ̈_d|`, must not exceed half of `control.max_torque`, so that the other half
//!   is left for the feedback (tracking the vibrating arm and rejecting the reaction of
//!   the flexible modes).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Bounds of a physically valid run (see the module docs for the defaults' reasoning).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Largest fraction of control samples with the hub torque at its limit.
    /// Defaults to 0.2.
    pub max_torque_saturation: f64,
    /// Largest fraction of control samples with any PZT voltage at its limit.
    /// Defaults to 0.5.
    pub max_voltage_saturation: f64,
    /// Largest tracking error at the end of the run |e(T)| (rad). Defaults to 0.01.
    pub max_final_error: f64,
    /// Largest tracking error over the run (rad). Defaults to 0.1.
    pub max_peak_error: f64,
    /// Largest |w_tip| as a fraction of the beam length L. Defaults to 0.1.
    pub tip_deflection_ratio: f64,
    /// Largest strain at a patch's outer surface (-). Defaults to 500e-6.
    pub patch_strain: f64,
    /// Yield (or tensile) stress of the beam material σ_y (Pa). Defaults to 250e6.
    pub beam_yield_stress: f64,
    /// Fraction of the beam's yield strain σ_y / E_b allowed at its surface.
    /// Defaults to 0.5.
    pub beam_strain_fraction: f64,
    /// Largest rigid-body torque of the desired move `J_0 max|θ̈_d|` as a fraction of
    /// `control.max_torque`. Defaults to 0.5.
    pub rigid_torque_fraction: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_torque_saturation: 0.2,
            max_voltage_saturation: 0.5,
            max_final_error: 0.01,
            max_peak_error: 0.1,
            tip_deflection_ratio: 0.1,
            patch_strain: 500e-6,
            beam_yield_stress: 250e6,
            beam_strain_fraction: 0.5,
            rigid_torque_fraction: 0.5,
        }
    }
}

impl Limits {
    /// The beam's allowed surface strain `fraction · σ_y / E_b` for a beam of Young's
    /// modulus `youngs_modulus` (Pa).
    pub fn beam_strain(&self, youngs_modulus: f64) -> f64 {
        self.beam_strain_fraction * self.beam_yield_stress / youngs_modulus
    }

    /// Every bound out of range, as (`limits.<key>`, reason): fractions must be in
    /// (0, 1], the other bounds positive and finite. Empty when all are fine.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let fractions = [
            ("limits.max_torque_saturation", self.max_torque_saturation),
            ("limits.max_voltage_saturation", self.max_voltage_saturation),
            ("limits.beam_strain_fraction", self.beam_strain_fraction),
            ("limits.rigid_torque_fraction", self.rigid_torque_fraction),
            ("limits.tip_deflection_ratio", self.tip_deflection_ratio),
        ];
        for (key, v) in fractions {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                out.push((key, format!("must be in (0, 1] (got {v})")));
            }
        }
        let positive = [
            ("limits.max_final_error", self.max_final_error),
            ("limits.max_peak_error", self.max_peak_error),
            ("limits.patch_strain", self.patch_strain),
            ("limits.beam_yield_stress", self.beam_yield_stress),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                out.push((key, format!("must be a positive number (got {v})")));
            }
        }
        out
    }

    /// Checks every bound ([`Limits::problems`]); the error names the first bad
    /// `limits.<key>`.
    pub fn validate(&self) -> Result<()> {
        match self.problems().into_iter().next() {
            Some((key, reason)) => Err(Error::invalid(key, reason)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_validate_captures_errors() {
        assert!(Limits::default().validate().is_ok());
        let bad = Limits {
            tip_deflection_ratio: 1.5,
            ..Limits::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("tip_deflection_ratio"));
        let bad = Limits {
            patch_strain: -1.0,
            ..Limits::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("patch_strain"));
    }

    /// 0.5 · 250 MPa / 25 GPa = 5000 µε (exact up to one rounding).
    #[test]
    fn beam_strain_works() {
        let l = Limits::default();
        assert!((l.beam_strain(25e9) - 5e-3).abs() < 1e-15);
    }
}
