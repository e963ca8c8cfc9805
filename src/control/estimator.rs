//! Discrete steady-state Kalman filter (current form) on the controller's sampled model.
//!
//! Model: the controller's reduced model linearised at rest
//! ([`ReducedModel::linearised_at_rest`]), zero-order hold at the control period
//! ([`zoh`]): `x_{k+1} = A x_k + B (u_k + w_k)`, and the sensors' output model
//! ([`OutputModel`]): `y_k = C x_k + D u_{k−1} + v_k`, where `u_{k−1}` is the input held
//! over the period that ends at sample k.
//!
//! Noise: `w_k` is an input disturbance constant over each period, independent between
//! periods, with covariance `Σ_u = diag(σ_τ², σ_U², …)` (the sensor settings'
//! `torque_disturbance`, `voltage_disturbance`), so the process noise is exactly
//! `W = B Σ_u Bᵀ`; the measurement noise is `V = diag(σ_i² + q_i²/12)` (gauge and
//! accelerometer noise; encoder noise plus the quantisation of step `q = 2π/counts`).
//!
//! Gain: the a-priori error covariance `P` solves the filter DARE
//! `P = A P Aᵀ − A P Cᵀ (C P Cᵀ + V)⁻¹ C P Aᵀ + W`, the dual of the control DARE with
//! `(A, B, Q, R) → (Aᵀ, Cᵀ, W, V)`, solved by [`solve_dare`] (doubling plus Newton
//! refinement; relative residual below 1e-9). The current-form gain is
//! `L = P Cᵀ (C P Cᵀ + V)⁻¹`.
//!
//! Update at sample k (once per sample, no allocation), with `y_k` and `u_{k−1}`:
//!
//! ```text
//! x̄_k = A x̂_{k−1} + B u_{k−1}                 (prediction)
//! x̂_k = x̄_k + L (y_k − C x̄_k − D u_{k−1})     (correction)
//! ```
//!
//! Right after [`Estimator::reset`]`(x0)` the first update only corrects `x0`.
//! The estimation error obeys `e_k = (I − L C) A e_{k−1}`: it decays with the spectral
//! radius of `A − L C A` (the same eigenvalues as the predictor form's `A − A L C`).
//!
//! Why the current form: the estimate used for the command of sample k already contains
//! `y_k`, so the loop has no extra sample of delay between measurement and command
//! (the predictor form `x̂_{k+1|k}` would feed the command with the estimate of one sample
//! earlier); the computation between sampling and command is a few hundred flops.
//!
//! # References
//! - G. F. Franklin, J. D. Powell, M. Workman, *Digital Control of Dynamic Systems*,
//!   3rd ed., Addison-Wesley 1998, §8.2 (current estimator) and §9.4 (steady-state
//!   Kalman filter).

use super::output::OutputModel;
use super::{solve_dare, zoh};
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::model::SensorSettings;
use nalgebra::{DMatrix, DVector, DVectorView};

/// Which estimator the filter is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimatorForm {
    /// `x̂_k` uses `y_k` (see the module docs).
    Current,
}

impl std::fmt::Display for EstimatorForm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EstimatorForm::Current => "current",
        })
    }
}

/// Steady-state Kalman filter, current form (see the module docs).
#[derive(Debug, Clone)]
pub struct Estimator {
    a_d: DMatrix<f64>,
    b_d: DMatrix<f64>,
    c_d: DMatrix<f64>,
    d_d: DMatrix<f64>,
    w: DMatrix<f64>,
    v: DMatrix<f64>,
    l: DMatrix<f64>,
    p: DMatrix<f64>,
    residual: f64,
    x_hat: DVector<f64>,
    x_bar: DVector<f64>,
    innovation: DVector<f64>,
    fresh: bool,
}

impl Estimator {
    /// The filter of the sampled model `x⁺ = A x + B u + w`, `y = C x + D u⁻ + v` with
    /// process-noise covariance `w` and measurement-noise covariance `v`.
    ///
    /// Panics on dimension mismatch. Errors: `V` not positive definite or `W` not positive
    /// semidefinite ([`Error::InvalidParameter`] from the Riccati solver, keys
    /// `control.lqr.r`/`control.lqr.q` of the dual problem, renamed `sensors`),
    /// `(A, C)` not detectable ([`Error::NotStabilisable`]), or no converged solution.
    #[track_caller]
    pub fn from_matrices(
        a_d: DMatrix<f64>,
        b_d: DMatrix<f64>,
        c_d: DMatrix<f64>,
        d_d: DMatrix<f64>,
        w: DMatrix<f64>,
        v: DMatrix<f64>,
    ) -> Result<Self> {
        let n = a_d.nrows();
        let ny = c_d.nrows();
        assert!(a_d.is_square(), "estimator: A is {:?}", a_d.shape());
        assert_eq!(b_d.nrows(), n, "estimator: B rows");
        assert_eq!(c_d.ncols(), n, "estimator: C columns");
        assert_eq!(d_d.shape(), (ny, b_d.ncols()), "estimator: D shape");
        assert_eq!(w.shape(), (n, n), "estimator: W shape");
        assert_eq!(v.shape(), (ny, ny), "estimator: V shape");
        let sol = solve_dare(&a_d.transpose(), &c_d.transpose(), &w, &v).map_err(|e| match e {
            Error::InvalidParameter { reason, .. } => Error::invalid("sensors", reason),
            other => other,
        })?;
        let p = sol.p;
        let s = &c_d * &p * c_d.transpose() + &v;
        let s = 0.5 * (&s + s.transpose());
        let chol = s.cholesky().ok_or_else(|| {
            Error::Numerical("estimator: C P Cᵀ + V is not positive definite".into())
        })?;
        // L = P Cᵀ S⁻¹  ⇔  S Lᵀ = C P.
        let l = chol.solve(&(&c_d * &p)).transpose();
        Ok(Estimator {
            x_hat: DVector::zeros(n),
            x_bar: DVector::zeros(n),
            innovation: DVector::zeros(ny),
            a_d,
            b_d,
            c_d,
            d_d,
            w,
            v,
            l,
            p,
            residual: sol.residual,
            fresh: true,
        })
    }

    /// The filter for the controller's reduced model `model`, sensors `output` (built for
    /// the same model) and process noise of `sensors`, at control period `period` (s).
    pub fn new(
        model: &ReducedModel,
        output: &OutputModel,
        sensors: &SensorSettings,
        period: f64,
    ) -> Result<Self> {
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::invalid(
                "simulation.control_rate",
                format!("control period must be positive, got {period}"),
            ));
        }
        let (a, b) = model.linearised_at_rest();
        assert_eq!(output.c.ncols(), a.nrows(), "output model of another model");
        let (a_d, b_d) = zoh(&a, &b, period);
        let p = model.pairs();
        let mut sigma = vec![sensors.torque_disturbance.powi(2)];
        sigma.extend(std::iter::repeat_n(sensors.voltage_disturbance.powi(2), p));
        let sigma = DMatrix::from_diagonal(&DVector::from_vec(sigma));
        let w = &b_d * sigma * b_d.transpose();
        let w = 0.5 * (&w + w.transpose());
        Self::from_matrices(
            a_d,
            b_d,
            output.c.clone(),
            output.d.clone(),
            w,
            output.noise_covariance(),
        )
    }

    /// Sets the estimate of the state at the next sample to `x0`; the next
    /// [`Estimator::update`] only corrects it with its measurement.
    #[track_caller]
    pub fn reset(&mut self, x0: &[f64]) {
        assert_eq!(x0.len(), self.x_hat.len(), "estimator state length");
        self.x_hat.copy_from_slice(x0);
        self.fresh = true;
    }

    /// One sample: measurement `y` (outputs) and the input `u_prev = [τ, U]` applied over
    /// the period that ends now (ignored right after a reset); returns `x̂_k`.
    #[track_caller]
    pub fn update(&mut self, y: &[f64], u_prev: &[f64]) -> &DVector<f64> {
        let ny = self.c_d.nrows();
        let nu = self.b_d.ncols();
        assert_eq!(y.len(), ny, "estimator: measurement length");
        assert_eq!(u_prev.len(), nu, "estimator: input length");
        let u = DVectorView::from_slice(u_prev, nu);
        if self.fresh {
            self.x_bar.copy_from(&self.x_hat);
        } else {
            self.x_bar.gemv(1.0, &self.a_d, &self.x_hat, 0.0);
            self.x_bar.gemv(1.0, &self.b_d, &u, 1.0);
        }
        self.innovation.copy_from_slice(y);
        self.innovation.gemv(-1.0, &self.c_d, &self.x_bar, 1.0);
        if !self.fresh {
            self.innovation.gemv(-1.0, &self.d_d, &u, 1.0);
        }
        self.x_hat.copy_from(&self.x_bar);
        self.x_hat.gemv(1.0, &self.l, &self.innovation, 1.0);
        self.fresh = false;
        &self.x_hat
    }

    /// The current estimate `x̂`.
    pub fn estimate(&self) -> &DVector<f64> {
        &self.x_hat
    }

    /// Estimation-error transition `A − L C A` (`e_k = (A − L C A) e_{k−1}`).
    pub fn error_transition(&self) -> DMatrix<f64> {
        &self.a_d - &self.l * &self.c_d * &self.a_d
    }

    /// Sampled state matrix `A_d`.
    pub fn a_d(&self) -> &DMatrix<f64> {
        &self.a_d
    }
    /// Sampled input matrix `B_d` (inputs `[τ, U]`).
    pub fn b_d(&self) -> &DMatrix<f64> {
        &self.b_d
    }
    /// Output matrix `C`.
    pub fn c_d(&self) -> &DMatrix<f64> {
        &self.c_d
    }
    /// Feedthrough `D` of the previous input.
    pub fn d_d(&self) -> &DMatrix<f64> {
        &self.d_d
    }
    /// Process-noise covariance `W`.
    pub fn w(&self) -> &DMatrix<f64> {
        &self.w
    }
    /// Measurement-noise covariance `V`.
    pub fn v(&self) -> &DMatrix<f64> {
        &self.v
    }
    /// Current-form gain `L = P Cᵀ (C P Cᵀ + V)⁻¹`.
    pub fn l(&self) -> &DMatrix<f64> {
        &self.l
    }
    /// A-priori error covariance `P` (the filter DARE's solution).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.p
    }
    /// Relative residual of the filter DARE.
    pub fn riccati_residual(&self) -> f64 {
        self.residual
    }
    /// The estimator's form.
    pub fn form(&self) -> EstimatorForm {
        EstimatorForm::Current
    }
}
