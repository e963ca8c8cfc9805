//! Linear output model of the rig's sensors: `y = C x + D u⁻`.
//!
//! State `x = [θ, q_1 … q_n, θ', q_1' … q_n']` of a reduced model with n modes, inputs
//! `u = [τ, U_1 … U_p]`; `u⁻` is the input applied just before the sample (the value held
//! over the period that ends at the sample). Rows, in this order:
//!
//! - encoder: `θ` (before quantisation);
//! - one row per strain gauge at `x_g`: the surface strain `ε = (h_b/2) Σ_k φ_k''(x_g) q_k`;
//! - tip accelerometer: the tangential acceleration `a = (r + L) θ'' + Σ_k φ_k(L) q_k''`,
//!   with `[θ''; q''] = M(0)⁻¹ (G u − diag(0, K) [θ; q] − diag(0, D) [θ'; q'])` at rest (the
//!   rows of `A` and `B` of [`ReducedModel::linearised_at_rest`]), hence a feedthrough `D`.
//!
//! The measurement-noise covariance is `V = diag(σ_i²)`, with `σ² + q²/12` for the encoder
//! (rounding to the nearest count, step `q = 2π/counts`).

use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::fe::Modes;
use crate::model::{Arm, Layout, SensorSettings};
use nalgebra::{DMatrix, DVector};

/// What one output row measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorKind {
    /// Hub angle θ (rad), quantised by the encoder.
    Encoder,
    /// Surface strain at `position` (m from the root).
    StrainGauge {
        /// Gauge position x (m).
        position: f64,
    },
    /// Tangential tip acceleration (m/s²).
    TipAccelerometer,
}

/// The sensors' linear output matrices for a reduced model, with their noise levels.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputModel {
    /// What each row measures.
    pub kinds: Vec<SensorKind>,
    /// Output matrix C (rows = sensors, columns = `[θ, q, θ', q']`).
    pub c: DMatrix<f64>,
    /// Feedthrough D of the input held before the sample (rows = sensors, columns
    /// `[τ, U]`; nonzero only for the accelerometer).
    pub d: DMatrix<f64>,
    /// White-noise level of each row (1σ, unit of the row).
    pub noise_sd: Vec<f64>,
    /// Quantisation step of each row (0 = none; the encoder's `2π/counts`).
    pub quantum: Vec<f64>,
}

impl OutputModel {
    /// The output model of `sensors` on the reduced model `model` (its n modes, which must
    /// be the first n of `modes`, the clamped FE modes it was projected from) of `arm`
    /// with pairs `layout`.
    ///
    /// Errors: invalid sensor settings ([`SensorSettings::validate`]), or fewer FE modes
    /// than the model has.
    pub fn new(
        sensors: &SensorSettings,
        arm: &Arm,
        layout: &Layout,
        model: &ReducedModel,
        modes: &Modes,
    ) -> Result<Self> {
        sensors.validate(arm, layout)?;
        let n = model.modes();
        if modes.count() < n {
            return Err(Error::invalid(
                "modes.count",
                format!("the output model needs {n} FE modes, got {}", modes.count()),
            ));
        }
        let nx = 2 * n + 2;
        let nu = 1 + model.pairs();
        let mut kinds = Vec::new();
        let mut c_rows: Vec<DVector<f64>> = Vec::new();
        let mut d_rows: Vec<DVector<f64>> = Vec::new();
        let mut noise_sd = Vec::new();
        let mut quantum = Vec::new();
        if let Some(e) = &sensors.encoder {
            let mut row = DVector::zeros(nx);
            row[0] = 1.0;
            kinds.push(SensorKind::Encoder);
            c_rows.push(row);
            d_rows.push(DVector::zeros(nu));
            noise_sd.push(e.noise);
            quantum.push(e.quantum());
        }
        let gauge_noise = sensors.gauges.as_ref().map_or(0.0, |g| g.noise);
        for x in sensors.gauge_positions(arm, layout) {
            let mut row = DVector::zeros(nx);
            for k in 0..n {
                row[1 + k] = model.half_thickness * modes.shape_at(k, x).curvature;
            }
            kinds.push(SensorKind::StrainGauge { position: x });
            c_rows.push(row);
            d_rows.push(DVector::zeros(nu));
            noise_sd.push(gauge_noise);
            quantum.push(0.0);
        }
        if let Some(acc) = &sensors.accelerometer {
            let (a, b) = model.linearised_at_rest();
            // a = w_a · [θ''; q''], w_a = [r + L, φ_1(L) … φ_n(L)].
            let mut w = DVector::zeros(n + 1);
            w[0] = model.tip_radius;
            w.rows_mut(1, n).copy_from(&model.phi_tip);
            let acc_rows = |m: &DMatrix<f64>| -> DVector<f64> { m.rows(n + 1, n + 1).tr_mul(&w) };
            kinds.push(SensorKind::TipAccelerometer);
            c_rows.push(acc_rows(&a));
            d_rows.push(acc_rows(&b));
            noise_sd.push(acc.noise);
            quantum.push(0.0);
        }
        let ny = kinds.len();
        let c = DMatrix::from_fn(ny, nx, |i, j| c_rows[i][j]);
        let d = DMatrix::from_fn(ny, nu, |i, j| d_rows[i][j]);
        Ok(OutputModel {
            kinds,
            c,
            d,
            noise_sd,
            quantum,
        })
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.kinds.len()
    }

    /// Measurement-noise covariance `V = diag(σ_i² + q_i²/12)`.
    pub fn noise_covariance(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_iterator(
            self.outputs(),
            self.noise_sd
                .iter()
                .zip(&self.quantum)
                .map(|(s, q)| s * s + q * q / 12.0),
        ))
    }
}
