//! Output feedback: the measurement stage of the sampled loop when the controller reads
//! estimates instead of the plant state.
//!
//! At each control sample k the driver hands the plant state to [`OutputFeedback::observe`]:
//!
//! 1. the sensors ([`SensorBank`], on all N plant modes, noise from one seeded generator
//!    per run) measure the plant: `y_k`;
//! 2. the steady-state Kalman filter ([`Estimator`], current form, on the controller's n
//!    modes) updates with `y_k` and the input it knows was applied over the period that
//!    ends now, `u_{k−1} = [τ, U]` — the controller's command clamped to the limits
//!    (`|τ| ≤ τ_max`, `|U_i| ≤ U_max`, τ = 0 with the hub locked). With drive lags the
//!    plant receives a lagged version of it; the filter is not told (its model is the
//!    ideal-drive model), which is part of what the drive lags cost;
//! 3. the controller receives the *fed state* `ξ = [θ_enc, q̂, θ̂', q̂']`, the estimate
//!    padded with zeros for the N − n plant modes the filter does not model:
//!    - the hub angle is the encoder's reading itself (quantised, with its noise), as a
//!      rig's slow loop reads it;
//!    - the hub rate is the filter's estimate θ̂' (not the differenced encoder: at the
//!      default 8192 counts per revolution and 2 kHz one count per sample is 1.5 rad/s,
//!      far coarser than the rates of the motion);
//!    - the fast LQR and the PZT rate feedback both use the estimated modal rates q̂'
//!      (the rate feedback is not closed on a differentiated gauge signal: the gauges
//!      measure strain, i.e. q, and differencing their noise at 2 kHz would amplify it).
//!
//! Without an encoder the angle is the filter's θ̂ as well.
//!
//! Braked stop: once the hub is locked the free-hub filter's model is wrong (the hub no
//! longer moves); the driver switches to a second filter on the locked arm, state
//! `[q, q']`, `q'' = −Ω² q − 2ζΩ q' + G_q U` (the hub row removed, the clamped modes of
//! the locked beam), measured by the gauges (and the accelerometer, which then reads
//! `Σ φ_k(L) q_k''`). It starts from the free filter's prediction to the first locked
//! sample with the same impulsive lock as the plant (`q'⁺ = q'⁻ + m_θq θ'⁻`), and θ stays
//! at its encoder reading with θ' = 0.
//!
//! Estimation error: the driver accumulates, at every sample, the error of the fed
//! state's tip deflection `w = Σ_k φ_k(L) q_k` (all N plant modes, so the unmodelled
//! modes count as error) and of the fed hub angle: [`EstimationError`].

use super::sensors::SensorBank;
use crate::control::{locked_beam, zoh, Command, Estimator, OutputModel, SensorKind};
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::model::SensorSettings;
use nalgebra::{DMatrix, DVector};

/// RMS estimation errors of a run (over the control samples).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimationError {
    /// RMS error of the fed tip deflection (m).
    pub rms_tip_m: f64,
    /// RMS error of the fed hub angle (rad).
    pub rms_angle_rad: f64,
    /// RMS error of the fed hub rate (rad/s), free-hub samples only.
    pub rms_rate_rad_s: f64,
}

/// The measurement stage with sensors and estimators (see the module docs).
#[derive(Debug, Clone)]
pub struct OutputFeedback {
    sensors: SensorBank,
    free: Estimator,
    locked: Option<Estimator>,
    model: ReducedModel,
    encoder_row: Option<usize>,
    max_torque: f64,
    max_voltage: f64,
    initial_estimate: Option<Vec<f64>>,
    y: Vec<f64>,
    u_prev: Vec<f64>,
    fed: Vec<f64>,
    was_braked: bool,
    locked_angle: f64,
    sum_tip: f64,
    sum_angle: f64,
    sum_rate: f64,
    samples: usize,
    free_samples: usize,
}

impl OutputFeedback {
    /// The stage for `plant` (N modes) with the controller's model `model` (its first n
    /// modes), sensors `sensors` on the plant (an output model on all N modes), the
    /// estimator's sensors `model_sensors` (the same sensors on the n modes), settings
    /// `settings` (process noise), period `period` (s), limits `max_torque` (N m) and
    /// `max_voltage` (V).
    ///
    /// Errors: those of [`Estimator::new`] (not detectable, bad noise levels); a locked-hub
    /// filter that cannot be built (no gauge and no accelerometer) is left out, and the
    /// free filter carries on after the stop.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        sensors: SensorBank,
        model: &ReducedModel,
        model_sensors: &OutputModel,
        settings: &SensorSettings,
        period: f64,
        max_torque: f64,
        max_voltage: f64,
    ) -> Result<Self> {
        let free = Estimator::new(model, model_sensors, settings, period)?;
        let locked = locked_estimator(model, model_sensors, settings, period).ok();
        let ny = sensors.output().outputs();
        if ny != model_sensors.outputs() {
            return Err(Error::invalid(
                "sensors",
                format!(
                    "plant sensors ({ny}) and estimator sensors ({}) differ",
                    model_sensors.outputs()
                ),
            ));
        }
        let encoder_row = sensors
            .output()
            .kinds
            .iter()
            .position(|k| matches!(k, SensorKind::Encoder));
        let n_plant = (sensors.output().c.ncols() - 2) / 2;
        Ok(OutputFeedback {
            sensors,
            free,
            locked,
            model: model.clone(),
            encoder_row,
            max_torque,
            max_voltage,
            initial_estimate: None,
            y: vec![0.0; ny],
            u_prev: vec![0.0; 1 + model.pairs()],
            fed: vec![0.0; 2 * n_plant + 2],
            was_braked: false,
            locked_angle: 0.0,
            sum_tip: 0.0,
            sum_angle: 0.0,
            sum_rate: 0.0,
            samples: 0,
            free_samples: 0,
        })
    }

    /// Starts the filter from `x0` (controller's model layout `[θ, q(n), θ', q'(n)]`)
    /// instead of the true initial state (for tests of the error decay).
    pub fn with_initial_estimate(mut self, x0: Vec<f64>) -> Self {
        self.initial_estimate = Some(x0);
        self
    }

    /// The free-hub filter.
    pub fn estimator(&self) -> &Estimator {
        &self.free
    }

    /// The locked-hub filter (state `[q, q']`), if the sensors observe the locked beam.
    pub fn locked_estimator(&self) -> Option<&Estimator> {
        self.locked.as_ref()
    }

    /// The plant's sensors.
    pub fn sensors(&self) -> &SensorBank {
        &self.sensors
    }

    /// RMS estimation errors since the last [`OutputFeedback::start`].
    pub fn error(&self) -> EstimationError {
        let rms = |s: f64, n: usize| if n > 0 { (s / n as f64).sqrt() } else { 0.0 };
        EstimationError {
            rms_tip_m: rms(self.sum_tip, self.samples),
            rms_angle_rad: rms(self.sum_angle, self.samples),
            rms_rate_rad_s: rms(self.sum_rate, self.free_samples),
        }
    }

    /// Resets the filters to the plant's initial state `x` (N modes; or to the initial
    /// estimate) and clears the error sums.
    pub fn start(&mut self, x: &[f64]) {
        let n = self.model.modes();
        let nn = (x.len() - 2) / 2;
        let x0 = match &self.initial_estimate {
            Some(v) => v.clone(),
            None => {
                let mut v = vec![0.0; 2 * n + 2];
                v[0] = x[0];
                v[n + 1] = x[nn + 1];
                for k in 0..n.min(nn) {
                    v[1 + k] = x[1 + k];
                    v[n + 2 + k] = x[nn + 2 + k];
                }
                v
            }
        };
        self.free.reset(&x0);
        self.u_prev.iter_mut().for_each(|v| *v = 0.0);
        self.was_braked = false;
        self.sum_tip = 0.0;
        self.sum_angle = 0.0;
        self.sum_rate = 0.0;
        self.samples = 0;
        self.free_samples = 0;
    }

    /// Measures the plant state `x` (input `tau`, `u` held just before the sample), updates
    /// the filter and returns the fed state (plant layout). `braked`: the hub is locked.
    pub fn observe(
        &mut self,
        plant: &ReducedModel,
        x: &[f64],
        tau: f64,
        u: &[f64],
        braked: bool,
    ) -> &[f64] {
        self.sensors.measure(plant, x, tau, u, &mut self.y);
        let n = self.model.modes();
        let nn = plant.modes();
        self.fed.iter_mut().for_each(|v| *v = 0.0);
        let encoder = self.encoder_row.map(|i| self.y[i]);
        if let (true, Some(locked)) = (braked, self.locked.as_mut()) {
            if !self.was_braked {
                // Predict the free filter to this sample, lock it like the plant.
                let a = self.free.a_d() * self.free.estimate()
                    + self.free.b_d() * DVector::from_column_slice(&self.u_prev);
                let mut xs: Vec<f64> = a.iter().copied().collect();
                self.model.lock_hub(&mut xs);
                let mut z0 = vec![0.0; 2 * n];
                z0[..n].copy_from_slice(&xs[1..=n]);
                z0[n..].copy_from_slice(&xs[n + 2..2 * n + 2]);
                locked.reset(&z0);
                self.locked_angle = xs[0];
            }
            // Without an encoder: the angle estimated at the lock (the hub does not move).
            self.fed[0] = encoder.unwrap_or(self.locked_angle);
            let z = locked.update(&self.y, &self.u_prev);
            for k in 0..n {
                self.fed[1 + k] = z[k];
                self.fed[nn + 2 + k] = z[n + k];
            }
            self.fed[nn + 1] = 0.0;
        } else {
            let e = self.free.update(&self.y, &self.u_prev);
            self.fed[0] = encoder.unwrap_or(e[0]);
            self.fed[nn + 1] = e[n + 1];
            for k in 0..n {
                self.fed[1 + k] = e[1 + k];
                self.fed[nn + 2 + k] = e[n + 2 + k];
            }
            let de = self.fed[nn + 1] - x[nn + 1];
            self.sum_rate += de * de;
            self.free_samples += 1;
        }
        if braked && !self.was_braked {
            self.was_braked = true;
        }
        let ew = plant.tip_deflection(&self.fed) - plant.tip_deflection(x);
        let ea = self.fed[0] - x[0];
        self.sum_tip += ew * ew;
        self.sum_angle += ea * ea;
        self.samples += 1;
        &self.fed
    }

    /// Records the command of this sample, clamped to the limits, as the input the filter
    /// assumes applied over the coming period.
    pub fn commanded(&mut self, cmd: &Command, braked: bool) {
        self.u_prev[0] = if braked {
            0.0
        } else {
            cmd.tau.clamp(-self.max_torque, self.max_torque)
        };
        for (v, &c) in self.u_prev[1..].iter_mut().zip(&cmd.u) {
            *v = c.clamp(-self.max_voltage, self.max_voltage);
        }
    }
}

/// The filter of the locked arm (state `[q, q']`, see the module docs) for the sensors
/// `sensors` on the model `model`; the encoder row is kept (it then measures a constant,
/// its C row is zero) so that the measurement vector is the same.
fn locked_estimator(
    model: &ReducedModel,
    sensors: &OutputModel,
    settings: &SensorSettings,
    period: f64,
) -> Result<Estimator> {
    let n = model.modes();
    let p = model.pairs();
    let (a, b) = locked_beam(model);
    let (a_d, b_d) = zoh(&a, &b, period);
    let ny = sensors.outputs();
    let mut c = DMatrix::zeros(ny, 2 * n);
    let mut d = DMatrix::zeros(ny, 1 + p);
    let mut observes = false;
    for (r, kind) in sensors.kinds.iter().enumerate() {
        match kind {
            SensorKind::Encoder => {}
            SensorKind::StrainGauge { .. } => {
                for k in 0..n {
                    c[(r, k)] = sensors.c[(r, 1 + k)];
                }
                observes = true;
            }
            SensorKind::TipAccelerometer => {
                let phi = &model.phi_tip;
                for j in 0..2 * n {
                    c[(r, j)] = (0..n).map(|k| phi[k] * a[(n + k, j)]).sum();
                }
                for j in 0..1 + p {
                    d[(r, j)] = (0..n).map(|k| phi[k] * b[(n + k, j)]).sum();
                }
                observes = true;
            }
        }
    }
    if !observes {
        return Err(Error::invalid(
            "sensors",
            "the locked beam needs a gauge or an accelerometer",
        ));
    }
    let sigma = DMatrix::from_diagonal(&DVector::from_iterator(
        1 + p,
        std::iter::once(0.0).chain(std::iter::repeat_n(settings.voltage_disturbance.powi(2), p)),
    ));
    let w = &b_d * sigma * b_d.transpose();
    let w = 0.5 * (&w + w.transpose());
    // The encoder reads a constant once the hub is locked: keep its variance so that V
    // stays positive definite (its row of C is zero, it carries no information).
    Estimator::from_matrices(a_d, b_d, c, d, w, sensors.noise_covariance())
}
