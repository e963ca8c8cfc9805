//! The rig's instruments and drives: sensors (hub encoder, strain gauges, tip
//! accelerometer) with their noise levels, the estimator's process-noise levels, and the
//! actuator dynamics (PZT amplifier and motor current loop). Data and invariants only; the
//! measurement is the simulation layer's `SensorBank`, the output matrix the control
//! layer's `OutputModel`, the lags its `ActuatorBank` (the layers above this one).
//!
//! Noise levels are one standard deviation of white Gaussian noise per sample. The
//! encoder's quantisation step is `q = 2π / counts` (rad); rounding to the nearest count
//! adds an error uniform on `[−q/2, q/2]`, variance `q²/12`, which the estimator adds to the
//! encoder's noise variance.

use super::{Arm, Layout};
use crate::error::{Error, Result};

/// Hub angle encoder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    /// Counts per revolution (after quadrature decoding); 0 = no quantisation.
    pub counts_per_rev: f64,
    /// Additional white noise on the angle (rad, 1σ).
    pub noise: f64,
}

impl Encoder {
    /// Quantisation step `2π / counts` (rad); 0 without quantisation.
    pub fn quantum(&self) -> f64 {
        if self.counts_per_rev > 0.0 {
            std::f64::consts::TAU / self.counts_per_rev
        } else {
            0.0
        }
    }

    /// Variance of the measured angle's error, `σ² + q²/12` (rad²).
    pub fn variance(&self) -> f64 {
        self.noise * self.noise + self.quantum().powi(2) / 12.0
    }
}

/// Strain gauges bonded on the beam surface (below the PZT patches).
#[derive(Debug, Clone, PartialEq)]
pub struct StrainGauges {
    /// Gauge positions x (m from the root); `None`: one under the centre of each pair.
    pub positions: Option<Vec<f64>>,
    /// White noise on each strain (strain, 1σ).
    pub noise: f64,
}

/// Accelerometer at the tip, measuring the tangential acceleration `(r + L) θ'' + w''(L)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipAccelerometer {
    /// White noise (m/s², 1σ).
    pub noise: f64,
}

/// The rig's sensors and the estimator's process-noise levels.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSettings {
    /// Hub encoder (`None`: no angle measurement).
    pub encoder: Option<Encoder>,
    /// Strain gauges (`None`: none).
    pub gauges: Option<StrainGauges>,
    /// Tip accelerometer (`None`: none).
    pub accelerometer: Option<TipAccelerometer>,
    /// Process noise on the hub torque (N m, 1σ, constant over a control period): the
    /// unmodelled friction, cogging and amplifier ripple the estimator must allow for.
    pub torque_disturbance: f64,
    /// Process noise on each pair voltage (V, 1σ, constant over a control period).
    pub voltage_disturbance: f64,
}

/// Counts per revolution of the default encoder: a 2048-line optical encoder read in
/// quadrature (a common DC-servo bench encoder).
pub const DEFAULT_ENCODER_COUNTS: f64 = 8192.0;
/// Default strain-gauge noise: 1 µε rms (quarter bridge, instrumentation amplifier at a
/// few kHz bandwidth).
pub const DEFAULT_GAUGE_NOISE: f64 = 1e-6;
/// Default torque process noise (N m, 1σ): 1 % of a 0.5 N m hub torque.
pub const DEFAULT_TORQUE_DISTURBANCE: f64 = 5e-3;
/// Default voltage process noise (V, 1σ).
pub const DEFAULT_VOLTAGE_DISTURBANCE: f64 = 1.0;

impl Default for SensorSettings {
    /// Encoder with [`DEFAULT_ENCODER_COUNTS`] and no extra noise, one gauge under the centre
    /// of each pair with [`DEFAULT_GAUGE_NOISE`], no accelerometer, process noise
    /// [`DEFAULT_TORQUE_DISTURBANCE`] and [`DEFAULT_VOLTAGE_DISTURBANCE`].
    fn default() -> Self {
        SensorSettings {
            encoder: Some(Encoder {
                counts_per_rev: DEFAULT_ENCODER_COUNTS,
                noise: 0.0,
            }),
            gauges: Some(StrainGauges {
                positions: None,
                noise: DEFAULT_GAUGE_NOISE,
            }),
            accelerometer: None,
            torque_disturbance: DEFAULT_TORQUE_DISTURBANCE,
            voltage_disturbance: DEFAULT_VOLTAGE_DISTURBANCE,
        }
    }
}

impl SensorSettings {
    /// Gauge positions (m): the explicit ones, or the centre `a_i + L_p/2` of each pair.
    pub fn gauge_positions(&self, arm: &Arm, layout: &Layout) -> Vec<f64> {
        match &self.gauges {
            None => Vec::new(),
            Some(g) => match &g.positions {
                Some(x) => x.clone(),
                None => layout
                    .starts()
                    .iter()
                    .map(|a| a + 0.5 * arm.actuator.length)
                    .collect(),
            },
        }
    }

    /// Checks the settings: finite, non-negative noise levels and counts; gauges on the
    /// beam (`0 ≤ x ≤ L`); at least one sensor. Errors name the key under `sensors.`.
    pub fn validate(&self, arm: &Arm, layout: &Layout) -> Result<()> {
        let nonneg = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    key,
                    format!("must be finite and ≥ 0, got {v}"),
                ))
            }
        };
        if let Some(e) = &self.encoder {
            nonneg("sensors.encoder_counts", e.counts_per_rev)?;
            nonneg("sensors.encoder_noise", e.noise)?;
        }
        if let Some(g) = &self.gauges {
            nonneg("sensors.gauge_noise", g.noise)?;
        }
        for x in self.gauge_positions(arm, layout) {
            if !(x.is_finite() && (0.0..=arm.beam.length).contains(&x)) {
                return Err(Error::invalid(
                    "sensors.gauge_positions",
                    format!(
                        "gauge at {x} m is not on the beam [0, {}] m",
                        arm.beam.length
                    ),
                ));
            }
        }
        if let Some(a) = &self.accelerometer {
            nonneg("sensors.accelerometer_noise", a.noise)?;
        }
        nonneg("sensors.torque_disturbance", self.torque_disturbance)?;
        nonneg("sensors.voltage_disturbance", self.voltage_disturbance)?;
        if self.encoder.is_none()
            && self.gauge_positions(arm, layout).is_empty()
            && self.accelerometer.is_none()
        {
            return Err(Error::invalid("sensors", "at least one sensor is needed"));
        }
        Ok(())
    }
}

/// Dynamics of the drives: first-order lags (bandwidth `f_b`, pole at `−2π f_b`) and the
/// PZT amplifier's slew-rate limit. 0 means ideal (the command is applied at once).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorDynamics {
    /// Motor torque (current-loop) bandwidth (Hz); 0 = ideal (default).
    pub motor_bandwidth_hz: f64,
    /// PZT amplifier small-signal bandwidth (Hz); 0 = ideal (default).
    pub pzt_bandwidth_hz: f64,
    /// PZT amplifier slew-rate limit (V/s); 0 = unlimited (default).
    pub pzt_slew_rate: f64,
}

/// Typical DC-servo amplifier current-loop bandwidth (Hz): servo drive datasheets give
/// 1–3 kHz for the torque loop; the low end is taken.
pub const BENCH_MOTOR_BANDWIDTH_HZ: f64 = 1000.0;
/// Typical small-signal bandwidth (Hz) of a ±200 V piezo amplifier into a few tens of nF
/// (a pair of the reference patches is ≈ 30 nF: ε₃₃ ≈ 3400 ε₀, 40 × 10 × 0.8 mm each).
pub const BENCH_PZT_BANDWIDTH_HZ: f64 = 2000.0;
/// Slew rate (V/s) of a ±200 V piezo amplifier limited to ≈ 3 mA peak into ≈ 30 nF
/// (`I/C ≈ 1e5 V/s`, i.e. 0.1 V/µs, the low end of laboratory piezo drivers).
pub const BENCH_PZT_SLEW_RATE: f64 = 1e5;

impl ActuatorDynamics {
    /// A typical bench rig: [`BENCH_MOTOR_BANDWIDTH_HZ`], [`BENCH_PZT_BANDWIDTH_HZ`],
    /// [`BENCH_PZT_SLEW_RATE`] (the built-in default is ideal, [`ActuatorDynamics::default`]).
    pub fn bench() -> Self {
        ActuatorDynamics {
            motor_bandwidth_hz: BENCH_MOTOR_BANDWIDTH_HZ,
            pzt_bandwidth_hz: BENCH_PZT_BANDWIDTH_HZ,
            pzt_slew_rate: BENCH_PZT_SLEW_RATE,
        }
    }

    /// Checks that every value is finite and ≥ 0 (keys under `actuator_dynamics.`).
    pub fn validate(&self) -> Result<()> {
        for (key, v) in [
            ("actuator_dynamics.motor_bandwidth", self.motor_bandwidth_hz),
            ("actuator_dynamics.pzt_bandwidth", self.pzt_bandwidth_hz),
            ("actuator_dynamics.pzt_slew_rate", self.pzt_slew_rate),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    key,
                    format!("must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}
