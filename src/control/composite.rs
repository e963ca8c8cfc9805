//! Composite (singular-perturbation) controller: fuzzy sliding-mode slow law plus an LQR
//! on the fast (flexible) subsystem (docs/control.md#composite-law).
//!
//! ```text
//! τ_s = J_0 (θ_d'' + λ e' + ψ sat(s/φ) + δ s),   U_s = 0
//! q̄   = c τ_s,   c = K_qq⁻¹ N_qq⁻¹ N_qθ            (full, unsaturated τ_s of the sample)
//! u_f = [τ_f, U_f] = −K_f x
//! τ = τ_s + τ_f,  U = U_f                          (saturated by the driver)
//! ```
//!
//! Design models (`fast_design`):
//!
//! - `decoupled` (default): the fast subsystem `(Â, B̂)` of [`SlowFastSplit`] on
//!   `x = S [q − q̄; q']` (physical: `S = diag(Φ_L, Φ_L)`, m and m/s; `scaled`:
//!   `S = diag(I/ε², I/ε)`, the literal fast-time-scale state, with a warning);
//! - `coupled`: the arm linearised at rest with the hub free and the slow law's linear
//!   part closed, `τ = −J_0 ((λ + δ) θ̃' + λ δ θ̃) + τ_f` (θ̃ = θ − θ_d), modal damping
//!   included, on `x = [θ̃, S_1 (q − q̄), θ̃', S_2 q']`; the rigid states are not weighted
//!   (`Q = diag(0, Q_q, 0, Q_q')`), the gain's rigid columns act on the tracking error.
//!
//! Weights (`preset`): `paper`: `Q = diag(q)`, `R = diag(r_τ, r_U, …)`; `bryson`:
//! `Q = ρ diag(1/w², …, 1/(ω_1 w)², …)`, `R = diag(1/τ_B², 1/U_B², …)`.
//!
//! Gain (`lqr`): `discrete`: ZOH of (A, B) at the control period, DARE,
//! `K = (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d`; `continuous`: CARE, `K = R⁻¹ Bᵀ P`. The relative
//! Riccati residual must be below 1e-9.
//!
//! After a braked stop the torque is 0 and the voltage rows of the gain act on
//! `[q; q']` with `q̄ = 0` (rigid columns dropped: the hub is locked).

use super::controller::{Command, Controller, Observation};
use super::lanes::LawValue;
use super::smc::{slow_law_memory, SlidingMode};
use super::{dlqr, lqr, zoh};
use crate::dynamics::{ReducedModel, SlowFastSplit};
use crate::error::{Error, Result};
use crate::model::{FastDesign, FastState, LqrKind, LqrPreset, LqrSettings, SmcSettings};
use nalgebra::{DMatrix, DVector};

/// A fast-gain design and what `simulation.json` reports about it (docs/formats.md#simulation-summary).
#[derive(Debug, Clone, PartialEq)]
pub struct CompositeDesign {
    /// ε = 1/√k_c (s).
    pub epsilon: f64,
    /// Separation ratio λ ε of the slow controller (≪ 1 is healthy).
    pub separation_ratio: f64,
    /// Continuous design matrix A (Â of docs/model.md#fast-subsystem for `decoupled`).
    pub a_f: DMatrix<f64>,
    /// Continuous input matrix B (B̂ of docs/model.md#fast-subsystem for `decoupled`), inputs `[τ_f, U_f]`.
    pub b_f: DMatrix<f64>,
    /// State weight Q.
    pub q: DMatrix<f64>,
    /// Input weight R.
    pub r: DMatrix<f64>,
    /// Gain K_f in the design coordinates, `u_f = −K_f x`.
    pub k_f: DMatrix<f64>,
    /// Relative Riccati residual.
    pub riccati_residual: f64,
    /// Quasi-static deflection per unit slow torque c (n).
    pub q_bar_per_torque: DVector<f64>,
    /// Gain on the modal deviations: columns `[q − q̄ (n), q' (n)]` ((1 + p) × 2n).
    pub gain_modal: DMatrix<f64>,
    /// Gain on the rigid tracking deviations `[θ̃, θ̃']` ((1 + p) × 2; zero for
    /// `decoupled`).
    pub gain_rigid: DMatrix<f64>,
    /// Warnings for the user (e.g. `fast_state = "scaled"`).
    pub warnings: Vec<String>,
}

impl CompositeDesign {
    /// Designs the fast gain for the controller model `model` (n modes, p pairs),
    /// slow settings `smc`, LQR settings `lqr_settings`, control period `period` (s).
    pub fn new(
        model: &ReducedModel,
        smc: &SmcSettings,
        lqr_settings: &LqrSettings,
        period: f64,
    ) -> Result<Self> {
        model.validate()?;
        let n = model.modes();
        let p = model.pairs();
        let split = SlowFastSplit::new(model);
        let mut warnings = Vec::new();
        if lqr_settings.fast_state == FastState::Scaled {
            warnings.push(format!(
                "fast_state = \"scaled\": the literal fast-time-scale state weighs the physical state 1/ε⁴ = {:.3e} and 1/ε² = {:.3e} times more; expect huge gains and an unstable sampled loop",
                split.epsilon.powi(-4),
                split.epsilon.powi(-2)
            ));
        }
        // Weights on the flexible part (2n) and the inputs (1 + p).
        let (qd, rd): (Vec<f64>, Vec<f64>) = match lqr_settings.preset {
            LqrPreset::Paper => {
                if lqr_settings.q.len() != 2 * n {
                    return Err(Error::invalid(
                        "control.lqr.q",
                        format!(
                            "needs 2n = {} entries for {n} controller modes, got {}",
                            2 * n,
                            lqr_settings.q.len()
                        ),
                    ));
                }
                let mut r = vec![lqr_settings.r_torque];
                r.extend(std::iter::repeat_n(lqr_settings.r_voltage, p));
                (lqr_settings.q.clone(), r)
            }
            LqrPreset::Bryson => {
                let (w, rho) = (lqr_settings.bryson_tip, lqr_settings.bryson_scale);
                let w1 = model.omega[0];
                let mut q = vec![rho / (w * w); n];
                q.extend(std::iter::repeat_n(rho / (w1 * w * w1 * w), n));
                let mut r = vec![1.0 / lqr_settings.bryson_torque.powi(2)];
                r.extend(std::iter::repeat_n(
                    1.0 / lqr_settings.bryson_voltage.powi(2),
                    p,
                ));
                (q, r)
            }
        };
        if qd.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(Error::invalid(
                "control.lqr.q",
                "state weights must be finite and ≥ 0",
            ));
        }
        if rd.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return Err(Error::invalid(
                "control.lqr.r_torque",
                "input weights must be finite and > 0",
            ));
        }
        let (s1, s2) = split.scaling(model, lqr_settings.fast_state);
        let (a, b, q) = match lqr_settings.fast_design {
            FastDesign::Decoupled => {
                let (a, b) = split.fast_subsystem(model, lqr_settings.fast_state);
                // A mode that no input reaches cannot be stabilised (undamped fast model).
                for k in 0..n {
                    let row = b.row(n + k);
                    if row.amax() <= 1e-14 * b.amax().max(f64::MIN_POSITIVE) {
                        return Err(Error::NotStabilisable {
                            reason: format!(
                                "mode {} is reached by no input (zero torque coupling and zero slope difference at every pair)",
                                k + 1
                            ),
                        });
                    }
                }
                (a, b, DMatrix::from_diagonal(&DVector::from_vec(qd)))
            }
            FastDesign::Coupled => {
                let (a, b) = coupled_model(model, smc, &s1, &s2);
                let mut d = vec![0.0];
                d.extend_from_slice(&qd[..n]);
                d.push(0.0);
                d.extend_from_slice(&qd[n..]);
                (a, b, DMatrix::from_diagonal(&DVector::from_vec(d)))
            }
        };
        let r = DMatrix::from_diagonal(&DVector::from_vec(rd));
        let gain = match lqr_settings.lqr {
            LqrKind::Discrete => {
                let (ad, bd) = zoh(&a, &b, period);
                dlqr(&ad, &bd, &q, &r)?
            }
            LqrKind::Continuous => lqr(&a, &b, &q, &r)?,
        };
        if gain.residual.is_nan() || gain.residual >= 1e-9 {
            return Err(Error::RiccatiNoConvergence {
                iterations: 0,
                residual: gain.residual,
            });
        }
        // Gains on the modal deviations and the rigid tracking deviations.
        let k = &gain.k;
        let mut gain_modal = DMatrix::zeros(1 + p, 2 * n);
        let mut gain_rigid = DMatrix::zeros(1 + p, 2);
        let off = match lqr_settings.fast_design {
            FastDesign::Decoupled => 0,
            FastDesign::Coupled => 1,
        };
        for i in 0..1 + p {
            for j in 0..n {
                gain_modal[(i, j)] = k[(i, off + j)] * s1[j];
                gain_modal[(i, n + j)] = k[(i, 2 * off + n + j)] * s2[j];
            }
            if off == 1 {
                gain_rigid[(i, 0)] = k[(i, 0)];
                gain_rigid[(i, 1)] = k[(i, n + 1)];
            }
        }
        Ok(CompositeDesign {
            epsilon: split.epsilon,
            separation_ratio: smc.lambda * split.epsilon,
            a_f: a,
            b_f: b,
            q,
            r,
            k_f: gain.k,
            riccati_residual: gain.residual,
            q_bar_per_torque: split.q_bar_per_torque,
            gain_modal,
            gain_rigid,
            warnings,
        })
    }
}

/// The arm linearised at rest (hub free) with the slow law's linear part closed, on
/// `x = [θ̃, S_1 q, θ̃', S_2 q']`, inputs `[τ_f, U]`:
/// `M(0) [θ̃''; q''] = [−J_0(λδ θ̃ + (λ+δ) θ̃') + τ_f + g_θ U; −K q − D q' + g_q U]`.
fn coupled_model(
    model: &ReducedModel,
    smc: &SmcSettings,
    s1: &DVector<f64>,
    s2: &DVector<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = model.modes();
    let p = model.pairs();
    let m = n + 1;
    let minv = model
        .mass_at_rest()
        .try_inverse()
        .expect("M(0) of a validated model is invertible");
    // Stiffness and damping including the slow loop (generalised coordinates [θ̃, q]).
    let mut kk = DMatrix::zeros(m, m);
    let mut dd = DMatrix::zeros(m, m);
    kk[(0, 0)] = model.j0 * smc.lambda * smc.delta;
    dd[(0, 0)] = model.j0 * (smc.lambda + smc.delta);
    for k in 0..n {
        let w = model.omega[k];
        kk[(k + 1, k + 1)] = w * w;
        dd[(k + 1, k + 1)] = 2.0 * model.zeta[k] * w;
    }
    let mut g = DMatrix::zeros(m, 1 + p);
    g[(0, 0)] = 1.0;
    for i in 0..p {
        g[(0, 1 + i)] = model.g_theta[i];
        for k in 0..n {
            g[(k + 1, 1 + i)] = model.g_q[(k, i)];
        }
    }
    let nk = -&minv * kk;
    let nd = -&minv * dd;
    let ng = &minv * g;
    // Scaling of the generalised coordinates and rates.
    let sc = |j: usize| if j == 0 { 1.0 } else { s1[j - 1] };
    let sr = |j: usize| if j == 0 { 1.0 } else { s2[j - 1] };
    let mut a = DMatrix::zeros(2 * m, 2 * m);
    let mut b = DMatrix::zeros(2 * m, 1 + p);
    for i in 0..m {
        a[(i, m + i)] = sc(i) / sr(i);
        for j in 0..m {
            a[(m + i, j)] = sr(i) * nk[(i, j)] / sc(j);
            a[(m + i, m + j)] = sr(i) * nd[(i, j)] / sr(j);
        }
        for j in 0..1 + p {
            b[(m + i, j)] = sr(i) * ng[(i, j)];
        }
    }
    (a, b)
}

/// `composite`: slow sliding mode plus the fast LQR.
///
/// The gains of the design are copied at construction into contiguous rows (one per
/// input), so a sample is two dot products per input and no allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct CompositeController {
    /// The slow law.
    pub slow: SlidingMode,
    design: CompositeDesign,
    /// `gain_modal` row-major: row i (input i) at `[2n i, 2n (i + 1))`.
    modal_rows: Vec<f64>,
    /// `gain_rigid` rows `[θ̃, θ̃']` per input.
    rigid_rows: Vec<[f64; 2]>,
    /// The modal deviations `[q − q̄, q']` of the sample (2n).
    z: Vec<f64>,
}

impl CompositeController {
    /// The controller from a slow law and a fast design.
    pub fn new(slow: SlidingMode, design: CompositeDesign) -> Self {
        let n = design.q_bar_per_torque.len();
        let g = &design.gain_modal;
        let gr = &design.gain_rigid;
        assert!(
            g.ncols() == 2 * n && gr.nrows() == g.nrows() && gr.ncols() == 2,
            "composite gains: {}×{} modal, {}×{} rigid for {n} modes",
            g.nrows(),
            g.ncols(),
            gr.nrows(),
            gr.ncols()
        );
        let modal_rows = (0..g.nrows())
            .flat_map(|i| (0..2 * n).map(move |j| g[(i, j)]))
            .collect();
        let rigid_rows = (0..gr.nrows()).map(|i| [gr[(i, 0)], gr[(i, 1)]]).collect();
        CompositeController {
            slow,
            design,
            modal_rows,
            rigid_rows,
            z: vec![0.0; 2 * n],
        }
    }

    /// The fast design.
    pub fn design(&self) -> &CompositeDesign {
        &self.design
    }
}

/// `Σ_j g_j z_j` (in index order).
impl CompositeController {
    /// The fast part of [`Controller::command`] for `N` controller modes (`M = 2N`)
    /// with fixed-size arrays: `τ_f` and the voltages from `z = [q − q̄ τ_s, q']` (hub
    /// free) or `z = [q, q']` (hub locked: voltages only), the same sums in the same order
    /// as the runtime-length path (each dot product from −0.0, as `Iterator::sum`).
    #[inline(always)]
    fn fast_sized<const N: usize, const M: usize>(
        &self,
        obs: &Observation<'_>,
        tau_s: f64,
        out: &mut Command,
    ) {
        let np = obs.plant_modes();
        let x = obs.state;
        let q: [f64; N] = x[1..1 + N].try_into().expect("plant modes");
        let qd: [f64; N] = x[np + 2..np + 2 + N].try_into().expect("plant modes");
        let relative = (!obs.braked).then(|| {
            (
                obs.theta() - obs.reference.angle,
                obs.theta_rate() - obs.reference.rate,
            )
        });
        let q_bar = self.design.q_bar_per_torque.as_slice();
        let (rows, rigid) = (&self.modal_rows, &self.rigid_rows);
        fast_part::<f64, N, M>(q, qd, q_bar, rows, rigid, relative, tau_s, out);
    }

    /// The slow law, the quasi-static deflection per unit torque, the modal gain rows
    /// (row-major, `2n` columns) and the rigid gain rows (for the lockstep law).
    pub(crate) fn parts(&self) -> (&SlidingMode, &[f64], &[f64], &[[f64; 2]]) {
        (
            &self.slow,
            self.design.q_bar_per_torque.as_slice(),
            &self.modal_rows,
            &self.rigid_rows,
        )
    }
}

/// What the fast part writes: `τ_f` and the voltages (a [`Command`], or the lanes'
/// command of a lockstep run).
pub(crate) trait FastOutput<T> {
    /// Sets τ_f.
    fn set_tau_f(&mut self, v: T);
    /// Sets voltage `i`.
    fn set_u(&mut self, i: usize, v: T);
    /// The number of voltages.
    fn pairs(&self) -> usize;
}

impl FastOutput<f64> for Command {
    #[inline(always)]
    fn set_tau_f(&mut self, v: f64) {
        self.tau_f = v;
    }
    #[inline(always)]
    fn set_u(&mut self, i: usize, v: f64) {
        self.u[i] = v;
    }
    #[inline(always)]
    fn pairs(&self) -> usize {
        self.u.len()
    }
}

/// The fast part of the composite law on `T` (`f64`, or lanes: the same operations lane
/// by lane) for `N` controller modes (`M = 2N`): `z = [q − q̄ τ_s, q']` with the hub free
/// (`relative` = the tracking errors `(θ − θ_d, θ' − θ_d')`), `u_f = −K_f z − K_r (θ̃, θ̃')`
/// into τ_f and the voltages; with the hub locked (`relative` = `None`) `z = [q, q']` and
/// the voltage rows only. Each dot product starts from −0.0 and adds in column order (as
/// `Iterator::sum`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn fast_part<T: LawValue, const N: usize, const M: usize>(
    q: [T; N],
    qd: [T; N],
    q_bar: &[T],
    rows: &[T],
    rigid: &[[T; 2]],
    relative: Option<(T, T)>,
    tau_s: T,
    out: &mut impl FastOutput<T>,
) {
    let q_bar: &[T; N] = q_bar.try_into().expect("controller modes");
    let mut z = [T::splat(0.0); M];
    for k in 0..N {
        z[k] = if relative.is_none() {
            q[k]
        } else {
            q[k] - q_bar[k] * tau_s
        };
        z[N + k] = qd[k];
    }
    let row_dot = |i: usize| {
        let g: &[T; M] = rows[i * M..(i + 1) * M].try_into().expect("gain row");
        let mut d = T::splat(-0.0);
        for j in 0..M {
            d += g[j] * z[j];
        }
        d
    };
    let pairs = out.pairs();
    let Some((th, thd)) = relative else {
        for i in 0..pairs {
            out.set_u(i, -row_dot(i + 1));
        }
        return;
    };
    let uf = |i: usize| {
        let r = &rigid[i];
        -row_dot(i) - r[0] * th - r[1] * thd
    };
    out.set_tau_f(uf(0));
    for i in 0..pairs {
        out.set_u(i, uf(i + 1));
    }
}

fn dot(g: &[f64], z: &[f64]) -> f64 {
    g.iter().zip(z).map(|(g, z)| g * z).sum::<f64>()
}

impl Controller for CompositeController {
    fn name(&self) -> &'static str {
        "composite"
    }
    fn command(&mut self, obs: &Observation<'_>, out: &mut Command) {
        // Every entry is written below (the voltages row by row: no clearing first).
        let n = self.design.q_bar_per_torque.len();
        let m = 2 * n;
        assert!(
            obs.plant_modes() >= n,
            "controller has more modes than the plant"
        );
        assert_eq!(
            out.u.len() + 1,
            self.rigid_rows.len(),
            "composite: voltages"
        );
        // Row 0 is the torque, rows 1… the pair voltages. One to four modes: fixed sizes.
        let sized = |c: &Self, tau_s: f64, out: &mut Command| match n {
            1 => c.fast_sized::<1, 2>(obs, tau_s, out),
            2 => c.fast_sized::<2, 4>(obs, tau_s, out),
            3 => c.fast_sized::<3, 6>(obs, tau_s, out),
            4 => c.fast_sized::<4, 8>(obs, tau_s, out),
            _ => unreachable!("sized fast part of {n} modes"),
        };
        if (1..=4).contains(&n) {
            if obs.braked {
                (out.tau, out.tau_s, out.tau_f, out.s, out.psi) = (0.0, 0.0, 0.0, 0.0, 0.0);
                sized(self, 0.0, out);
            } else {
                let o = self.slow.command(obs, out);
                sized(self, o.tau_s, out);
                out.tau = o.tau_s + out.tau_f;
            }
            return;
        }
        let (q, qd) = (obs.q(), obs.q_rate());
        // Element-wise copies (a runtime-length copy_from_slice calls memcpy).
        let (z_q, z_rate) = self.z.split_at_mut(n);
        for (zk, &v) in z_rate.iter_mut().zip(&qd[..n]) {
            *zk = v;
        }
        if obs.braked {
            (out.tau, out.tau_s, out.tau_f, out.s, out.psi) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (zk, &v) in z_q.iter_mut().zip(&q[..n]) {
                *zk = v;
            }
            for (ui, g) in out
                .u
                .iter_mut()
                .zip(self.modal_rows.chunks_exact(m).skip(1))
            {
                *ui = -dot(g, &self.z);
            }
            return;
        }
        let o = self.slow.command(obs, out);
        let q_bar = self.design.q_bar_per_torque.as_slice();
        for ((zk, &qk), &ck) in z_q.iter_mut().zip(&q[..n]).zip(q_bar) {
            *zk = qk - ck * o.tau_s;
        }
        let th = obs.theta() - obs.reference.angle;
        let thd = obs.theta_rate() - obs.reference.rate;
        let z = &self.z;
        let uf = |g: &[f64], r: &[f64; 2]| -> f64 { -dot(g, z) - r[0] * th - r[1] * thd };
        out.tau_f = uf(&self.modal_rows[..m], &self.rigid_rows[0]);
        let voltage_rows = self.modal_rows.chunks_exact(m).skip(1);
        for ((ui, g), r) in out
            .u
            .iter_mut()
            .zip(voltage_rows)
            .zip(&self.rigid_rows[1..])
        {
            *ui = uf(g, r);
        }
        out.tau = o.tau_s + out.tau_f;
    }
    fn lane_terms(&self) -> Option<super::LaneTerms<'_>> {
        let (slow, q_bar, rows, rigid) = self.parts();
        Some(super::LaneTerms {
            slow,
            fast: Some(super::FastTerms { q_bar, rows, rigid }),
        })
    }
    slow_law_memory!();
}
