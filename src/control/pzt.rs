//! Collocated PZT rate feedback (docs/control.md#pzt-rate-feedback, active damping, not in the published method).
//!
//! `U_i = sat(−k_r ṙ_i)`, `r_i = w'(a_i + L_p) − w'(a_i)` the pair's slope difference,
//! `ṙ_i = (g_q[:, i]/κ)ᵀ q'` summed over the plant's modes. The saturation is applied by
//! the simulation driver (`|U_i| ≤ U_max`). Passive: with `g_q` as input and output
//! matrix, `U = −(k_r/κ) g_qᵀ q'` only removes energy.

use super::controller::{Command, Controller, Observation};
use super::smc::{slow_law_memory, SlidingMode};
use crate::dynamics::ReducedModel;
use nalgebra::DMatrix;

/// The rate feedback law on the plant's modes.
#[derive(Debug, Clone, PartialEq)]
pub struct PztRateFeedback {
    /// Rate gain k_r (V s/rad).
    pub gain: f64,
    /// Slope-difference directions `g_q/κ` (N × p, rad per unit modal coordinate).
    pub directions: DMatrix<f64>,
}

impl PztRateFeedback {
    /// The law for the plant `model` and gain `k_r` (V s/rad).
    pub fn new(model: &ReducedModel, gain: f64) -> Self {
        PztRateFeedback {
            gain,
            directions: &model.g_q / model.kappa,
        }
    }

    /// Writes `U_i = −k_r ṙ_i` (unsaturated) into `u` for modal rates `q_rate` (N).
    #[track_caller]
    pub fn voltages(&self, q_rate: &[f64], u: &mut [f64]) {
        let (n, p) = self.directions.shape();
        assert!(q_rate.len() == n && u.len() == p, "PZT feedback sizes");
        // Column i of the (column-major) directions is contiguous: r'_i = Σ_k d_ki q'_k.
        let d = self.directions.as_slice();
        for (i, ui) in u.iter_mut().enumerate() {
            let rd: f64 = d[i * n..(i + 1) * n]
                .iter()
                .zip(q_rate)
                .map(|(d, v)| d * v)
                .sum();
            *ui = -self.gain * rd;
        }
    }
}

/// `smc-pzt`: sliding-mode torque plus the PZT rate feedback (which stays on after a
/// braked stop; the torque is then 0).
#[derive(Debug, Clone, PartialEq)]
pub struct SmcPztController {
    /// The slow law.
    pub slow: SlidingMode,
    /// The rate feedback.
    pub pzt: PztRateFeedback,
}

impl Controller for SmcPztController {
    fn name(&self) -> &'static str {
        "smc-pzt"
    }
    fn command(&mut self, obs: &Observation<'_>, out: &mut Command) {
        out.clear();
        if !obs.braked {
            self.slow.command(obs, out);
        }
        self.pzt.voltages(obs.q_rate(), &mut out.u);
    }
    slow_law_memory!();
}
