//! Metrics of a closed-loop run (docs/simulation.md#metrics) and its optional time history (docs/formats.md#time-history).

use serde::Serialize;

/// Metrics of one run (docs/simulation.md#metrics; keys of `simulation.json` `metrics`, docs/formats.md#simulation-summary).
///
/// Integrals are carried as extra RK4 states (`j_vib`, `j_res`, the RMS integrands) or are
/// exact sums where the integrand is piecewise constant under the zero-order hold
/// (`j_qs`, `control_energy_v2s`). Extremes are taken over the integrator's sub-steps.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Metrics {
    /// `J_vib = ∫_0^T ½ (q'ᵀq' + qᵀ K q) dt` (J s), plant modes.
    pub j_vib: f64,
    /// `J_res`: the same integral over t ≥ t_e (J s).
    pub j_res: f64,
    /// Quasi-static floor `J_qs` (J s): the J_vib integrand of `q̄ = c τ_s` (the full,
    /// unsaturated slow torque of each sample), `q̄'` its backward difference over the
    /// control period (0 at the first sample); 0 for `none`.
    pub j_qs: f64,
    /// RMS tracking error `√(∫ e² dt / T)` (rad), `e = θ_d − θ`.
    pub rms_error_rad: f64,
    /// Max |e| over the sub-steps (rad).
    pub max_error_rad: f64,
    /// |e(T)| (rad).
    pub final_error_rad: f64,
    /// Residual tip vibration: max |w_L| for t ≥ t_e (m).
    pub residual_tip_m: f64,
    /// 2 % settling time of w_L after t_e (s): last time t ≥ t_e with |w_L| above 2 % of
    /// the run's peak |w_L|, minus t_e; `T − t_e` when it never settles, 0 when it never
    /// leaves the band.
    pub settling_time_s: f64,
    /// RMS tip deflection `√(∫ w_L² dt / T)` (m).
    pub rms_tip_m: f64,
    /// Peak |τ| applied (N m).
    pub peak_torque_nm: f64,
    /// Peak |U_i| applied over all pairs (V).
    pub peak_voltage_v: f64,
    /// Control energy `∫ Uᵀ U dt` (V² s).
    pub control_energy_v2s: f64,
    /// Fraction of samples in which τ or any U_i hit its limit.
    pub saturation_fraction: f64,
    /// Fraction of sample pairs in which τ changes sign (pairs where both |τ| are below
    /// 1e-9 τ_max, i.e. round-off around rest, are not counted as changes).
    pub chatter_fraction: f64,
    /// Spectral radius of the linearised sampled closed loop around the rest state at θ_e
    /// (one control period; controller memory included). > 1: the sampled loop is unstable.
    pub loop_spectral_radius: f64,
    /// The same after the braked stop (hub locked; q, q' and memory states), when braking.
    pub loop_spectral_radius_after_stop: Option<f64>,
}

/// Decimated time history of a run: one row per recorded control sample (the state at
/// the sample time and the command applied from it), plus a last row with the final
/// state at T, columns as
/// [`TimeHistory::columns`] (docs/formats.md#time-history `simulation.csv`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TimeHistory {
    /// Record every `every`-th control sample (≥ 1).
    pub every: usize,
    pairs: usize,
    modes: usize,
    data: Vec<f64>,
}

impl TimeHistory {
    /// An empty history recording every `every`-th sample (`every` ≥ 1).
    pub fn new(every: usize) -> Self {
        TimeHistory {
            every: every.max(1),
            ..Default::default()
        }
    }

    /// Starts a run with `pairs` pairs and `modes` plant modes (drops earlier rows).
    pub fn start(&mut self, pairs: usize, modes: usize) {
        self.pairs = pairs;
        self.modes = modes;
        self.data.clear();
    }

    /// Row width.
    pub fn width(&self) -> usize {
        12 + self.pairs + self.modes
    }

    /// Column names: `t_s, theta_d_rad, theta_rad, theta_tip_rad, error_rad, s, psi,
    /// tau_nm, tau_s_nm, tau_f_nm, u1_v … up_v, q1 … qn, w_tip_m, energy_j`.
    pub fn columns(&self) -> Vec<String> {
        let mut c: Vec<String> = [
            "t_s",
            "theta_d_rad",
            "theta_rad",
            "theta_tip_rad",
            "error_rad",
            "s",
            "psi",
            "tau_nm",
            "tau_s_nm",
            "tau_f_nm",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        c.extend((1..=self.pairs).map(|i| format!("u{i}_v")));
        c.extend((1..=self.modes).map(|k| format!("q{k}")));
        c.push("w_tip_m".to_string());
        c.push("energy_j".to_string());
        c
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        if self.width() == 0 {
            0
        } else {
            self.data.len() / self.width()
        }
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row `i` (columns as [`TimeHistory::columns`]).
    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.width();
        &self.data[i * w..(i + 1) * w]
    }

    /// Rows in order.
    pub fn rows(&self) -> impl Iterator<Item = &[f64]> {
        self.data.chunks_exact(self.width())
    }

    pub(crate) fn push(&mut self, values: impl IntoIterator<Item = f64>) {
        let before = self.data.len();
        self.data.extend(values);
        debug_assert_eq!(self.data.len() - before, self.width());
    }
}
