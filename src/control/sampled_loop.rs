//! Spectral radius of the linearised sampled loop with sensors, estimator and drive lags.
//!
//! Around the rest state at the reference angle (q = 0, rates 0, reference at rest,
//! controller memory 0):
//!
//! - plant: its N modes linearised at rest ([`ReducedModel::linearised_at_rest`]), with
//!   the lagged drive channels appended ([`ActuatorBank::state_space`]), zero-order hold
//!   of the commands over the period `T` (exact, [`zoh`]):
//!   `[x; z]_{k+1} = Φ [x; z]_k + Γ c_k`;
//! - controller: its command and memory update linearised by central differences
//!   (step 1e-7) in the observed state and the memory, `c = F_x ξ + F_m m`,
//!   `m⁺ = G_x ξ + G_m m` — the controller's linear part (LQR, PZT rate feedback and the
//!   slow law's linearisation, whatever the controller is);
//! - full-state feedback: `ξ = x`; loop state `[x, z, m]`;
//! - estimated feedback: the sensors on the plant (all N modes: spillover of the modes the
//!   estimator does not model) `y_k = C_y x_k + D_y (C_a z_k + D_a c_{k−1})`, the estimator
//!   (current form, n ≤ N modes) `x̂_k = (I − L C) (A x̂_{k−1} + B c_{k−1}) + L y_k −
//!   L D c_{k−1}`, and `ξ = P x̂` (the estimate padded with zeros for the unmodelled modes);
//!   loop state `[x, z, x̂_{k−1}, c_{k−1}, m]`.
//!
//! With full-state feedback and ideal drives the loop matrix is
//! `[[Φ + Γ F_x, Γ F_m], [G_x, G_m]]`, the period map that the simulation driver
//! differentiates numerically.
//!
//! After a braked stop ([`sampled_loop_after_stop`]) the hub is locked: the plant is the
//! locked beam `x_l = [q, q']` (N modes, [`locked_beam`]), `x = E x_l` in the plant layout
//! with θ, θ' frozen (their perturbations are 0); the torque is 0 (the command's τ is
//! masked, `M c`, before the drives, the filter and the sensors' feedthrough); the
//! controller is linearised with `braked = true` and its memory, no longer updated, is
//! left out (as the driver does). Full state: `ξ = E x_l`, loop state `[x_l, z]`.
//! Estimated: the sensors as in the run, `y_k = C_y E x_l,k + D_y (C_a z_k + D_a M c_{k−1})`,
//! and the filter that runs after the stop ([`AfterStopFilter`]) — the filter of the
//! locked beam (state `[q̂, q̂']`, n ≤ N modes, fed as `q̂`, `q̂'`, θ' = 0), or the
//! free-hub filter carrying on (fed as during the motion, without θ̂ when an encoder reads
//! the angle); loop state `[x_l, z, x̂_{k−1}, M c_{k−1}]`.

use super::controller::{Command, Controller, Observation};
use super::drive_lag::ActuatorBank;
use super::estimator::Estimator;
use super::output::OutputModel;
use super::spectrum::spectral_radius;
use super::zoh;
use crate::control::Reference;
use crate::dynamics::ReducedModel;
use crate::error::{Error, Result};
use crate::model::ActuatorDynamics;
use nalgebra::DMatrix;

/// What the controller reads.
#[derive(Debug, Clone, Copy)]
pub enum Feedback<'a> {
    /// The exact plant state.
    State,
    /// The estimate of `estimator` from the plant's `sensors` (an output model on all the
    /// plant's modes).
    Estimated {
        /// Sensors on the plant.
        sensors: &'a OutputModel,
        /// The estimator (on the controller's model, n ≤ N modes).
        estimator: &'a Estimator,
    },
}

/// The filter that runs after a braked stop (see [`sampled_loop_after_stop`]).
#[derive(Debug, Clone, Copy)]
pub enum AfterStopFilter<'a> {
    /// The filter of the locked beam, state `[q̂(n), q̂'(n)]`.
    Locked(&'a Estimator),
    /// The free-hub filter (state `[θ̂, q̂(n), θ̂', q̂'(n)]`) carrying on.
    Free(&'a Estimator),
}

/// The locked beam of `model` (N modes), state `[q, q']`, inputs `[τ, U]` (the torque
/// column is 0): `q'' = −Ω² q − 2ζΩ q' + G_q U`, i.e. `ẋ_l = A x_l + B u`.
pub fn locked_beam(model: &ReducedModel) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = model.modes();
    let p = model.pairs();
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    let mut b = DMatrix::zeros(2 * n, 1 + p);
    for k in 0..n {
        let w = model.omega[k];
        a[(k, n + k)] = 1.0;
        a[(n + k, k)] = -w * w;
        a[(n + k, n + k)] = -2.0 * model.zeta[k] * w;
        for i in 0..p {
            b[(n + k, 1 + i)] = model.g_q[(k, i)];
        }
    }
    (a, b)
}

/// The linearised sampled loop.
#[derive(Debug, Clone)]
pub struct SampledLoop {
    /// One-period transition matrix of the loop state.
    pub matrix: DMatrix<f64>,
    /// Its spectral radius (< 1: the sampled loop is stable at rest).
    pub radius: f64,
}

/// Central-difference step of the controller linearisation.
const STEP: f64 = 1e-7;

/// The linearised sampled loop of `controller` on `plant` (see the module docs), at rest
/// at `reference` (its angle; rate and acceleration should be 0) at time `t`, control
/// period `period` (s), drives `drives`, feedback `feedback`. The controller is reset
/// afterwards.
///
/// Errors: non-finite entries in the loop matrix ([`Error::Numerical`]).
#[allow(clippy::too_many_arguments)]
pub fn sampled_loop(
    plant: &ReducedModel,
    controller: &mut dyn Controller,
    reference: Reference,
    t: f64,
    period: f64,
    drives: &ActuatorDynamics,
    feedback: Feedback<'_>,
) -> Result<SampledLoop> {
    let nn = plant.modes();
    let p = plant.pairs();
    let nx = 2 * nn + 2;
    let nc = 1 + p;
    let nm = controller.memory_len();
    // Plant plus drive lags, ZOH.
    let (ap, bp) = plant.linearised_at_rest();
    let bank = ActuatorBank::new(drives, p);
    let (aa, ba, ca, da) = bank.state_space();
    let na = aa.nrows();
    let mut a_aug = DMatrix::zeros(nx + na, nx + na);
    a_aug.view_mut((0, 0), (nx, nx)).copy_from(&ap);
    a_aug.view_mut((0, nx), (nx, na)).copy_from(&(&bp * &ca));
    a_aug.view_mut((nx, nx), (na, na)).copy_from(&aa);
    let mut b_aug = DMatrix::zeros(nx + na, nc);
    b_aug.view_mut((0, 0), (nx, nc)).copy_from(&(&bp * &da));
    b_aug.view_mut((nx, 0), (na, nc)).copy_from(&ba);
    let (phi, gamma) = zoh(&a_aug, &b_aug, period);
    // Controller linearisation in the observed plant state and its memory.
    let (fx, fm, gx, gm) = linearise_controller(controller, reference, t, nx, nc, nm, false);
    let matrix = match feedback {
        Feedback::State => {
            let d = nx + na + nm;
            let sel = |off: usize, len: usize| selector(off, len, d);
            let sxz = sel(0, nx + na);
            let sx = sel(0, nx);
            let sm = sel(nx + na, nm);
            let cmd = &fx * &sx + &fm * &sm;
            let mut t_mat = DMatrix::zeros(d, d);
            t_mat
                .rows_mut(0, nx + na)
                .copy_from(&(&phi * &sxz + &gamma * &cmd));
            t_mat
                .rows_mut(nx + na, nm)
                .copy_from(&(&gx * &sx + &gm * &sm));
            t_mat
        }
        Feedback::Estimated { sensors, estimator } => {
            assert_eq!(
                sensors.c.ncols(),
                nx,
                "sensors must be on the plant's modes"
            );
            let nh = estimator.a_d().nrows();
            let n = (nh - 2) / 2;
            assert!(n <= nn, "estimator has more modes than the plant");
            assert_eq!(estimator.b_d().ncols(), nc, "estimator inputs");
            assert_eq!(
                estimator.c_d().nrows(),
                sensors.outputs(),
                "estimator outputs"
            );
            let d = nx + na + nh + nc + nm;
            let sel = |off: usize, len: usize| selector(off, len, d);
            let sx = sel(0, nx);
            let sz = sel(nx, na);
            let sxz = sel(0, nx + na);
            let sh = sel(nx + na, nh);
            let sc = sel(nx + na + nh, nc);
            let sm = sel(nx + na + nh + nc, nm);
            let applied_prev = &ca * &sz + &da * &sc;
            let y = &sensors.c * &sx + &sensors.d * applied_prev;
            let x_bar = estimator.a_d() * &sh + estimator.b_d() * &sc;
            let l = estimator.l();
            let i_lc = DMatrix::identity(nh, nh) - l * estimator.c_d();
            let x_hat = &i_lc * x_bar + l * y - l * estimator.d_d() * &sc;
            // Pad the estimate [θ, q(n), θ', q'(n)] to the plant's layout.
            let mut pad = DMatrix::zeros(nx, nh);
            pad[(0, 0)] = 1.0;
            pad[(nn + 1, n + 1)] = 1.0;
            for k in 0..n {
                pad[(1 + k, 1 + k)] = 1.0;
                pad[(nn + 2 + k, n + 2 + k)] = 1.0;
            }
            let xi = &pad * &x_hat;
            let cmd = &fx * &xi + &fm * &sm;
            let mut t_mat = DMatrix::zeros(d, d);
            t_mat
                .rows_mut(0, nx + na)
                .copy_from(&(&phi * &sxz + &gamma * &cmd));
            t_mat.rows_mut(nx + na, nh).copy_from(&x_hat);
            t_mat.rows_mut(nx + na + nh, nc).copy_from(&cmd);
            t_mat
                .rows_mut(nx + na + nh + nc, nm)
                .copy_from(&(&gx * &xi + &gm * &sm));
            t_mat
        }
    };
    if matrix.iter().any(|v| !v.is_finite()) {
        return Err(Error::Numerical(
            "linearised sampled loop has non-finite entries".to_string(),
        ));
    }
    let radius = spectral_radius(&matrix);
    Ok(SampledLoop { matrix, radius })
}

/// The linearised sampled loop after a braked stop (see the module docs) of `controller`
/// on `plant`, the hub locked at `reference` (its angle) at time `t`, control period
/// `period` (s), drives `drives`; `feedback`: the exact state, or the plant's `sensors`
/// (output model on all N plant modes) with the filter `filter` that runs after the stop
/// (`Feedback::Estimated`'s estimator is not used: pass the same sensors with any
/// estimator). The controller is reset afterwards.
///
/// Errors: non-finite entries in the loop matrix ([`Error::Numerical`]).
#[allow(clippy::too_many_arguments)]
pub fn sampled_loop_after_stop(
    plant: &ReducedModel,
    controller: &mut dyn Controller,
    reference: Reference,
    t: f64,
    period: f64,
    drives: &ActuatorDynamics,
    feedback: Feedback<'_>,
    filter: Option<AfterStopFilter<'_>>,
) -> Result<SampledLoop> {
    let nn = plant.modes();
    let p = plant.pairs();
    let nx = 2 * nn + 2;
    let nl = 2 * nn;
    let nc = 1 + p;
    let nm = controller.memory_len();
    let (al, bl) = locked_beam(plant);
    let bank = ActuatorBank::new(drives, p);
    let (aa, ba, ca, da) = bank.state_space();
    let na = aa.nrows();
    let mut a_aug = DMatrix::zeros(nl + na, nl + na);
    a_aug.view_mut((0, 0), (nl, nl)).copy_from(&al);
    a_aug.view_mut((0, nl), (nl, na)).copy_from(&(&bl * &ca));
    a_aug.view_mut((nl, nl), (na, na)).copy_from(&aa);
    let mut b_aug = DMatrix::zeros(nl + na, nc);
    b_aug.view_mut((0, 0), (nl, nc)).copy_from(&(&bl * &da));
    b_aug.view_mut((nl, 0), (na, nc)).copy_from(&ba);
    let (phi, gamma) = zoh(&a_aug, &b_aug, period);
    let (fx, _, _, _) = linearise_controller(controller, reference, t, nx, nc, nm, true);
    // The torque is 0 with the hub locked.
    let mut mask = DMatrix::identity(nc, nc);
    mask[(0, 0)] = 0.0;
    let mut embed = DMatrix::zeros(nx, nl);
    for k in 0..nn {
        embed[(1 + k, k)] = 1.0;
        embed[(nn + 2 + k, nn + k)] = 1.0;
    }
    let matrix = match (feedback, filter) {
        (Feedback::State, _) => {
            let cmd = &mask * &fx * &embed;
            let d = nl + na;
            let sx = selector(0, nl, d);
            &phi + &gamma * cmd * sx
        }
        (Feedback::Estimated { sensors, .. }, Some(f)) => {
            assert_eq!(
                sensors.c.ncols(),
                nx,
                "sensors must be on the plant's modes"
            );
            let (est, locked) = match f {
                AfterStopFilter::Locked(e) => (e, true),
                AfterStopFilter::Free(e) => (e, false),
            };
            let nh = est.a_d().nrows();
            let n = if locked { nh / 2 } else { (nh - 2) / 2 };
            assert!(n <= nn, "estimator has more modes than the plant");
            assert_eq!(est.b_d().ncols(), nc, "estimator inputs");
            assert_eq!(est.c_d().nrows(), sensors.outputs(), "estimator outputs");
            let d = nl + na + nh + nc;
            let sel = |off: usize, len: usize| selector(off, len, d);
            let sl = sel(0, nl);
            let sz = sel(nl, na);
            let sh = sel(nl + na, nh);
            let sc = sel(nl + na + nh, nc);
            let applied_prev = &ca * &sz + &da * &sc;
            let y = &sensors.c * &embed * &sl + &sensors.d * applied_prev;
            let x_bar = est.a_d() * &sh + est.b_d() * &sc;
            let l = est.l();
            let i_lc = DMatrix::identity(nh, nh) - l * est.c_d();
            let x_hat = &i_lc * x_bar + l * &y - l * est.d_d() * &sc;
            // The fed state in the plant layout (θ' = 0 and θ frozen for the locked filter).
            let mut pad = DMatrix::zeros(nx, nh);
            if locked {
                for k in 0..n {
                    pad[(1 + k, k)] = 1.0;
                    pad[(nn + 2 + k, n + k)] = 1.0;
                }
            } else {
                let encoder = sensors
                    .kinds
                    .iter()
                    .any(|k| matches!(k, super::output::SensorKind::Encoder));
                if !encoder {
                    pad[(0, 0)] = 1.0;
                }
                pad[(nn + 1, n + 1)] = 1.0;
                for k in 0..n {
                    pad[(1 + k, 1 + k)] = 1.0;
                    pad[(nn + 2 + k, n + 2 + k)] = 1.0;
                }
            }
            let cmd = &mask * &fx * &pad * &x_hat;
            let mut t_mat = DMatrix::zeros(d, d);
            t_mat
                .rows_mut(0, nl + na)
                .copy_from(&(&phi * sel(0, nl + na) + &gamma * &cmd));
            t_mat.rows_mut(nl + na, nh).copy_from(&x_hat);
            t_mat.rows_mut(nl + na + nh, nc).copy_from(&cmd);
            t_mat
        }
        (Feedback::Estimated { .. }, None) => {
            panic!("estimated feedback after the stop needs the filter that runs then")
        }
    };
    if matrix.iter().any(|v| !v.is_finite()) {
        return Err(Error::Numerical(
            "linearised sampled loop after the stop has non-finite entries".to_string(),
        ));
    }
    let radius = spectral_radius(&matrix);
    Ok(SampledLoop { matrix, radius })
}

/// `len × d` matrix picking entries `off .. off + len` of a `d`-vector.
fn selector(off: usize, len: usize, d: usize) -> DMatrix<f64> {
    let mut s = DMatrix::zeros(len, d);
    for i in 0..len {
        s[(i, off + i)] = 1.0;
    }
    s
}

/// `(F_x, F_m, G_x, G_m)` of `c = [τ, U] = F_x ξ + F_m m`, `m⁺ = G_x ξ + G_m m` by
/// central differences around rest at `reference` (state length `nx`), hub locked or not.
fn linearise_controller(
    controller: &mut dyn Controller,
    reference: Reference,
    t: f64,
    nx: usize,
    nc: usize,
    nm: usize,
    braked: bool,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let mut z0 = vec![0.0; nx + nm];
    z0[0] = reference.angle;
    let mut cmd = Command::zeros(nc - 1);
    let mut eval = |z: &[f64], c_out: &mut [f64], m_out: &mut [f64]| {
        controller.set_memory(&z[nx..]);
        let obs = Observation {
            t,
            reference,
            state: &z[..nx],
            braked,
        };
        controller.command(&obs, &mut cmd);
        c_out[0] = cmd.tau;
        c_out[1..].copy_from_slice(&cmd.u);
        controller.memory(m_out);
    };
    let mut jac_c = DMatrix::zeros(nc, nx + nm);
    let mut jac_m = DMatrix::zeros(nm, nx + nm);
    let (mut cp, mut cn) = (vec![0.0; nc], vec![0.0; nc]);
    let (mut mp, mut mn) = (vec![0.0; nm], vec![0.0; nm]);
    let mut z = z0.clone();
    for j in 0..nx + nm {
        z.copy_from_slice(&z0);
        z[j] += STEP;
        eval(&z, &mut cp, &mut mp);
        z[j] -= 2.0 * STEP;
        eval(&z, &mut cn, &mut mn);
        for i in 0..nc {
            jac_c[(i, j)] = (cp[i] - cn[i]) / (2.0 * STEP);
        }
        for i in 0..nm {
            jac_m[(i, j)] = (mp[i] - mn[i]) / (2.0 * STEP);
        }
    }
    controller.reset();
    (
        jac_c.columns(0, nx).into_owned(),
        jac_c.columns(nx, nm).into_owned(),
        jac_m.columns(0, nx).into_owned(),
        jac_m.columns(nx, nm).into_owned(),
    )
}
