//! Measurement of the rig's sensors on the simulated plant, with seeded white noise.
//!
//! Noise: one generator per run (xoshiro256++), seeded from the study seed and the
//! candidate's index through SplitMix64 (`seed_from_u64` of a mixed word), never shared
//! between runs or threads, so a run's noise does not depend on the thread count or the
//! order in which candidates are evaluated. Standard normal samples by the Box–Muller
//! transform of two uniforms on (0, 1].
//!
//! Measurement of a plant state `x = [θ, q_1 … q_N, θ', q']` (N plant modes) with the
//! input `(τ, U)` held over the period ending now:
//! - encoder: `round(θ / q) q + σ n` (rounded to the nearest count);
//! - gauges: `(h_b/2) Σ_k φ_k''(x_g) q_k + σ n` (linear, the output model's row);
//! - accelerometer: `(r + L) θ'' + Σ_k φ_k(L) q_k'' + σ n` from the nonlinear equations
//!   of motion ([`ReducedModel::accelerations`]).

use crate::control::{OutputModel, SensorKind};
use crate::dynamics::ReducedModel;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Seeded standard-normal generator of one run.
#[derive(Debug, Clone)]
pub struct NoiseSource {
    rng: Xoshiro256PlusPlus,
    spare: Option<f64>,
}

impl NoiseSource {
    /// The generator of the run of candidate `candidate` in a study with seed `seed`.
    pub fn new(seed: u64, candidate: u64) -> Self {
        // Mix the two words (golden-ratio multiplier, then the SplitMix64 finaliser inside
        // seed_from_u64) so that neighbouring indices give unrelated streams.
        let word = seed
            ^ candidate
                .wrapping_add(1)
                .wrapping_mul(0x9E37_79B9_7F4A_7C15);
        NoiseSource {
            rng: Xoshiro256PlusPlus::seed_from_u64(word),
            spare: None,
        }
    }

    /// Uniform on (0, 1] with 53 random bits.
    fn uniform(&mut self) -> f64 {
        ((self.rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal sample (Box–Muller; the second value of each pair is kept).
    pub fn standard_normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let phi = std::f64::consts::TAU * self.uniform();
        self.spare = Some(r * phi.sin());
        r * phi.cos()
    }
}

/// The sensors on the plant (its N modes), with their noise generator.
#[derive(Debug, Clone)]
pub struct SensorBank {
    output: OutputModel,
    noise: NoiseSource,
    noisy: bool,
    qdd: Vec<f64>,
}

impl SensorBank {
    /// Sensors `output` (built on the plant's model, all N modes), noise from
    /// `NoiseSource::new(seed, candidate)`; `noisy = false` gives exact measurements
    /// (quantisation kept).
    pub fn new(output: OutputModel, seed: u64, candidate: u64, noisy: bool) -> Self {
        let n = (output.c.ncols() - 2) / 2;
        SensorBank {
            output,
            noise: NoiseSource::new(seed, candidate),
            noisy,
            qdd: vec![0.0; n],
        }
    }

    /// The output model.
    pub fn output(&self) -> &OutputModel {
        &self.output
    }

    /// Measures the plant state `x` with held inputs `tau`, `u` into `y` (outputs).
    #[track_caller]
    pub fn measure(&mut self, plant: &ReducedModel, x: &[f64], tau: f64, u: &[f64], y: &mut [f64]) {
        let c = &self.output.c;
        assert_eq!(x.len(), c.ncols(), "sensor bank: plant state length");
        assert_eq!(y.len(), self.output.outputs(), "sensor bank: outputs");
        for (i, yi) in y.iter_mut().enumerate() {
            let exact = match self.output.kinds[i] {
                SensorKind::Encoder => {
                    let q = self.output.quantum[i];
                    if q > 0.0 {
                        (x[0] / q).round() * q
                    } else {
                        x[0]
                    }
                }
                SensorKind::StrainGauge { .. } => {
                    (0..x.len()).map(|j| c[(i, j)] * x[j]).sum::<f64>()
                }
                SensorKind::TipAccelerometer => {
                    let thdd = plant.accelerations(x, tau, u, &mut self.qdd);
                    plant.tip_radius * thdd
                        + self
                            .qdd
                            .iter()
                            .zip(plant.phi_tip.iter())
                            .map(|(a, p)| a * p)
                            .sum::<f64>()
                }
            };
            let sd = self.output.noise_sd[i];
            *yi = if self.noisy && sd > 0.0 {
                exact + sd * self.noise.standard_normal()
            } else {
                exact
            };
        }
    }
}
