//! Classical fourth-order Runge–Kutta with a reusable workspace.
//!
//! `x_{k+1} = x_k + (h/6)(k_1 + 2k_2 + 2k_3 + k_4)` for `x' = f(t, x)`; global error O(h⁴).
//!
//! # References
//! E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential Equations I*,
//! Springer, 2nd ed., 1993, §II.1.

// Numeric kernel: several arrays indexed in parallel by mode/pair.
#![allow(clippy::needless_range_loop)]

/// Right-hand side `x' = f(t, x)` of an ODE.
pub trait Rhs {
    /// State dimension.
    fn dim(&self) -> usize;
    /// Writes `f(t, x)` into `dx` (both of length [`Rhs::dim`]).
    fn eval(&self, t: f64, x: &[f64], dx: &mut [f64]);
}

/// Workspace of the RK4 stages; allocates only in [`Rk4::new`] / [`Rk4::resize`].
#[derive(Debug, Clone, Default)]
pub struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

impl Rk4 {
    /// A workspace for states of length `dim`.
    pub fn new(dim: usize) -> Self {
        let mut w = Rk4::default();
        w.resize(dim);
        w
    }

    /// Resizes the workspace to `dim` (no allocation if the capacity suffices).
    pub fn resize(&mut self, dim: usize) {
        for v in [
            &mut self.k1,
            &mut self.k2,
            &mut self.k3,
            &mut self.k4,
            &mut self.tmp,
        ] {
            v.clear();
            v.resize(dim, 0.0);
        }
    }

    /// One step of size `h` from `(t, x)`; `x` is overwritten with the new state.
    #[track_caller]
    pub fn step<R: Rhs + ?Sized>(&mut self, rhs: &R, t: f64, x: &mut [f64], h: f64) {
        let n = rhs.dim();
        assert!(x.len() == n && self.k1.len() == n, "RK4 workspace size");
        let (k1, k2, k3, k4, tmp) = (
            &mut self.k1[..n],
            &mut self.k2[..n],
            &mut self.k3[..n],
            &mut self.k4[..n],
            &mut self.tmp[..n],
        );
        let x = &mut x[..n];
        let hh = 0.5 * h;
        rhs.eval(t, x, k1);
        for ((ti, xi), ki) in tmp.iter_mut().zip(x.iter()).zip(k1.iter()) {
            *ti = xi + hh * ki;
        }
        rhs.eval(t + hh, tmp, k2);
        for ((ti, xi), ki) in tmp.iter_mut().zip(x.iter()).zip(k2.iter()) {
            *ti = xi + hh * ki;
        }
        rhs.eval(t + hh, tmp, k3);
        for ((ti, xi), ki) in tmp.iter_mut().zip(x.iter()).zip(k3.iter()) {
            *ti = xi + h * ki;
        }
        rhs.eval(t + h, tmp, k4);
        let h6 = h / 6.0;
        for (i, xi) in x.iter_mut().enumerate() {
            *xi += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Oscillator;
    impl Rhs for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn eval(&self, _t: f64, x: &[f64], dx: &mut [f64]) {
            dx[0] = x[1];
            dx[1] = -x[0];
        }
    }

    #[test]
    fn rk4_fourth_order_works() {
        // x'' = −x from (1, 0) to t = 1: error ∝ h⁴; halving h divides it by ≈ 16.
        let err = |steps: usize| {
            let mut w = Rk4::new(2);
            let mut x = [1.0, 0.0];
            let h = 1.0 / steps as f64;
            for k in 0..steps {
                w.step(&Oscillator, k as f64 * h, &mut x, h);
            }
            (x[0] - 1f64.cos()).abs()
        };
        let ratio = err(20) / err(40);
        assert!((ratio - 16.0).abs() < 1.0, "ratio {ratio}");
    }
}
