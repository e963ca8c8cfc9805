//! Exponential fourth-order Runge–Kutta (ETDRK4, Cox–Matthews) for the plant with its
//! linear part at rest solved exactly.
//!
//! # Splitting
//!
//! The plant state `x = [θ, q, θ', q']` (length `2n + 2`) obeys `x' = f(x)`. Around the
//! rest state the equations of motion are linear with the mass matrix at rest
//! `M_0 = [[J_0, m_θqᵀ], [m_θq, I]]`:
//!
//! ```text
//! x' = A x + N(t, x),   A = [[0, I], [−M_0⁻¹ [0 0; 0 K], −M_0⁻¹ [0 0; 0 D]]]
//! ```
//!
//! and `N = f − A x` holds everything else: the held inputs (constant over a control
//! period under the zero-order hold) and the small nonlinear hub coupling (`θ'² q`,
//! `2 θ' qᵀq'`, the `qᵀq` inertia). With the hub locked the plant is exactly linear
//! (`q'' = g_q U − D q' − K q`), `A` is the modal oscillator and `N` is the constant
//! input, so a braked step is exact up to round-off. The run integrals appended to the
//! state have no linear part: on them the scheme is the classical RK4 quadrature.
//!
//! # Scheme
//!
//! With `φ_0(Z) = e^Z`, `φ_{k+1}(Z) = Z⁻¹(φ_k(Z) − 1/k!)`, `Z = hA`, one step from `u` is
//!
//! ```text
//! a  = e^{Z/2} u + (h/2) φ_1(Z/2) N(u)
//! b  = e^{Z/2} u + (h/2) φ_1(Z/2) N(a)
//! c  = e^{Z/2} a + (h/2) φ_1(Z/2) (2 N(b) − N(u))
//! u⁺ = e^Z u + h [(φ_1 − 3φ_2 + 4φ_3) N(u) + 2 (φ_2 − 2φ_3)(N(a) + N(b)) + (4φ_3 − φ_2) N(c)]
//! ```
//!
//! (stage times t, t + h/2, t + h/2, t + h). `N` has no position half, so the φ-functions
//! are only needed on the rates columns: they are read off one matrix exponential of the
//! block matrix `[[Z, C, 0, 0], [0, 0, I, 0], [0, 0, 0, I], 0]` (`C` the `ns × ns/2`
//! selection of the rates columns, `I` of size `ns/2`), whose first block row is
//! `[e^Z, φ_1 C, φ_2 C, φ_3 C]` (and of `[[Z/2, C], 0]` for the half step); they depend
//! only on the plant and `h`, so [`Etdrk4::prepare`] computes them once per run and step
//! length and the step itself is a few small matrix–vector products and four evaluations
//! of `f`. Of `e^Z` only the `2n` flexible columns are stored: the θ and θ' columns have
//! a closed form ([`Coefficients`]).
//!
//! # Accuracy
//!
//! For non-stiff `hA` (here `‖hA‖ ≲ 1`) the scheme has classical order four: local error
//! `O(h⁵)`, global error `O(h⁴)`, with the error constant set by the derivatives of `N`
//! only (the linear oscillator and the held input are integrated exactly, whatever
//! `ω h`). Because `N` is small (the nonlinear terms are of relative size `θ'²/ω²`,
//! `|q|²/J_0`), one step per control period (the study default,
//! [`crate::sim::ETDRK4_STEPS_PER_PERIOD`]) is accurate: on the two-pair 5 mm sweep of the
//! reference arm J_vib and J_res are within 1.9e-5 and 1.6e-4 relative of RK4 at T_c/10
//! along the default law's inputs, and within 8.6e-8 and 5.8e-7 in the contracting
//! closed loop; two steps per period divide these by ≈ 16
//! (docs/simulation.md#accuracy-of-one-step-per-period). A free undamped run keeps its
//! energy to 2.5e-8 over 3 s. The switching closed loops with the default slow law are
//! chaotic on some rows, so there any two discretisations (two RK4 steps as much as RK4
//! and ETDRK4) differ by up to ≈ 20 % in J_res (see [`crate::sim::Simulator`]).
//!
//! # Cost
//!
//! The coefficient matrices are stored column-major, so every product is a sequence of
//! column axpys whose rows, for the constant plant sizes of [`Etdrk4::step`] (one to
//! four modes), unroll into vector lanes; the φ-matrices act on the rates half only.
//!
//! # References
//! S. M. Cox, P. C. Matthews, *Exponential time differencing for stiff systems*,
//! J. Comput. Phys. 176 (2002) 430–455. M. Hochbruck, A. Ostermann, *Exponential
//! integrators*, Acta Numerica 19 (2010) 209–286, §2 (the block-matrix formula for φ_k).

// Numeric kernel: small dense matrices as flat slices, indexed in parallel.
#![allow(clippy::needless_range_loop)]

use super::integrator::Rhs;
use super::system::INTEGRALS;
use crate::dynamics::ReducedModel;
use nalgebra::DMatrix;

/// Coefficient matrices of one step length and one hub mode, column-major.
///
/// `e` and `e2` keep only the `2n` flexible columns (`q`, `q'`; `ns × 2n`): the columns
/// of θ and θ' are known in closed form. `A` does not depend on θ (its column 0 is zero),
/// so `e^{hA} e_θ = e_θ`; with the hub free `A e_θ' = e_θ` (θ' only drives θ), so
/// `e^{hA} e_θ' = e_θ' + h e_θ`, and with the hub locked the θ and θ' rows and columns
/// of `A` vanish, so `e^{hA} e_θ' = e_θ'`.
#[derive(Debug, Clone, Default)]
struct Coefficients {
    h: f64,
    braked: bool,
    /// `e^{hA}` on the flexible columns.
    e: Vec<f64>,
    /// `e^{hA/2}` on the flexible columns.
    e2: Vec<f64>,
    /// The θ-row entry of the θ' column of `e^{hA}`: `h` with the hub free, 0 locked.
    e_rate: f64,
    /// The same of `e^{hA/2}`.
    e2_rate: f64,
    /// `(h/2) φ_1(hA/2)`; this and `f1`, `f2`, `f3` keep only the columns of the rates
    /// half (`ns × ns/2`): they act on `N`, whose position half vanishes.
    p: Vec<f64>,
    /// `h (φ_1 − 3φ_2 + 4φ_3)`.
    f1: Vec<f64>,
    /// `2 h (φ_2 − 2φ_3)`.
    f2: Vec<f64>,
    /// `h (4φ_3 − φ_2)`.
    f3: Vec<f64>,
}

/// A borrowed [`Coefficients`] set (for the lockstep integrator, which interleaves the
/// sets of several plants).
#[derive(Debug, Clone, Copy)]
pub(crate) struct CoefficientsView<'a> {
    pub e: &'a [f64],
    pub e2: &'a [f64],
    pub e_rate: f64,
    pub e2_rate: f64,
    pub p: &'a [f64],
    pub f1: &'a [f64],
    pub f2: &'a [f64],
    pub f3: &'a [f64],
}

/// The ETDRK4 integrator of the plant: linear parts, cached coefficients and stage
/// buffers. Allocates only in [`Etdrk4::load`] and [`Etdrk4::prepare`].
#[derive(Debug, Clone, Default)]
pub struct Etdrk4 {
    /// Plant state length `2n + 2`.
    ns: usize,
    /// `A` with the hub free (row-major).
    a_free: Vec<f64>,
    /// `A` with the hub locked.
    a_braked: Vec<f64>,
    /// The rates rows of `a_free` (column-major `ns/2 × ns`).
    av_free: Vec<f64>,
    /// The rates rows of `a_braked` (column-major `ns/2 × ns`).
    av_braked: Vec<f64>,
    cache: Vec<Coefficients>,
    nu: Vec<f64>,
    na: Vec<f64>,
    nb: Vec<f64>,
    nc: Vec<f64>,
    sa: Vec<f64>,
    sb: Vec<f64>,
    sc: Vec<f64>,
}

/// Relative tolerance under which two step lengths share coefficients.
pub(super) const H_TOL: f64 = 1e-12;

/// `y = M x` (`+= M x` with `ADD`) for a column-major `rows × cols` matrix: one axpy per
/// column. With a constant row count `R` (the sizes of [`Etdrk4::step`]'s instances;
/// `R = 0`: `rows` at run time) the sums accumulate in a local array that stays in
/// registers, the rows forming unrolled vector lanes; the order of the additions is
/// the same either way.
#[inline(always)]
fn matvec<const R: usize, const ADD: bool>(
    m: &[f64],
    x: &[f64],
    y: &mut [f64],
    rows: usize,
    cols: usize,
) {
    let (m, x) = (&m[..rows * cols], &x[..cols]);
    if R == 0 {
        let y = &mut y[..rows];
        if !ADD {
            y.fill(0.0);
        }
        for (col, &xj) in m.chunks_exact(rows).zip(x) {
            for (yi, &mij) in y.iter_mut().zip(col) {
                *yi += mij * xj;
            }
        }
        return;
    }
    let y: &mut [f64; R] = (&mut y[..R]).try_into().expect("R rows");
    let mut acc = if ADD { *y } else { [0.0; R] };
    for (col, &xj) in m.chunks_exact(R).zip(x) {
        for i in 0..R {
            acc[i] += col[i] * xj;
        }
    }
    *y = acc;
}

/// `v −= A_v x` on the rates rows (`A_v` the lower half of `A` on the flexible columns,
/// column-major `rows × 2n`; `R` as in [`matvec`]): turns the rates part of `f` into that
/// of `N = f − A x`. The position rows of `N` vanish identically (`θ'`, `q'` are both the
/// first half of `f` and of `A x`), so only the rates half of `N` is formed and
/// multiplied; the θ and θ' columns of `A_v` vanish (no force depends on θ, and the hub
/// has no damping of its own).
#[inline(always)]
fn remove_linear<const R: usize>(av: &[f64], x: &[f64], v: &mut [f64], rows: usize, n: usize) {
    let cols = 2 * n;
    let av = &av[..rows * cols];
    let (q, qd) = (&x[1..=n], &x[n + 2..2 * n + 2]);
    let xs = q.iter().chain(qd);
    if R == 0 {
        let v = &mut v[..rows];
        for (col, &xj) in av.chunks_exact(rows).zip(xs) {
            for (vi, &aij) in v.iter_mut().zip(col) {
                *vi -= aij * xj;
            }
        }
        return;
    }
    let v: &mut [f64; R] = (&mut v[..R]).try_into().expect("R rows");
    let mut acc = *v;
    for (col, &xj) in av.chunks_exact(R).zip(xs) {
        for i in 0..R {
            acc[i] -= col[i] * xj;
        }
    }
    *v = acc;
}

/// `y = e^{Z} x` (or `e^{Z/2} x`) for the state `x` of length `ns`: the stored flexible
/// columns `m`, then the closed-form θ and θ' columns (`rate` the θ-row entry of the θ'
/// column, see [`Coefficients`]); `R` as in [`matvec`].
#[inline(always)]
fn exp_times<const R: usize>(m: &[f64], rate: f64, x: &[f64], y: &mut [f64], ns: usize) {
    let n = ns / 2 - 1;
    matvec_flex::<R, false>(m, x, y, ns, n);
    y[0] += x[0] + rate * x[n + 1];
    y[n + 1] += x[n + 1];
}

/// `s = x + c k` on the extra states (the run integrals' RK4 stages).
#[inline(always)]
fn extra_stage(s: &mut [f64], x: &[f64], c: f64, k: &[f64]) {
    for ((si, &xi), &ki) in s.iter_mut().zip(x).zip(k) {
        *si = xi + c * ki;
    }
}

/// The flexible columns of a plant state of `n` modes: `q` (1..=n), then `q'`
/// (n+2..2n+2); θ (0) and θ' (n+1) are left out.
fn flexible_columns(n: usize) -> impl Iterator<Item = usize> {
    (1..=n).chain(n + 2..2 * n + 2)
}

/// The column-major copy of rows `r0..r1` and the flexible columns of the row-major
/// `ns × ns` matrix `a`.
fn rows_column_major(a: &[f64], ns: usize, r0: usize, r1: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity((r1 - r0) * ns);
    for j in flexible_columns(ns / 2 - 1) {
        for i in r0..r1 {
            out.push(a[i * ns + j]);
        }
    }
    out
}

/// `y = M x_f` (`+=` with `ADD`) for the column-major `rows × 2n` matrix `m` on the
/// flexible columns ([`flexible_columns`]) of the state `x`; `R` as in [`matvec`].
#[inline(always)]
fn matvec_flex<const R: usize, const ADD: bool>(
    m: &[f64],
    x: &[f64],
    y: &mut [f64],
    rows: usize,
    n: usize,
) {
    let (mq, mv) = m[..2 * rows * n].split_at(rows * n);
    matvec::<R, ADD>(mq, &x[1..=n], y, rows, n);
    matvec::<R, true>(mv, &x[n + 2..2 * n + 2], y, rows, n);
}

impl Etdrk4 {
    /// An empty integrator ([`Etdrk4::load`] before use).
    pub fn new() -> Self {
        Etdrk4::default()
    }

    /// Sets the linear parts from `model` (hub free: linearisation at rest; hub locked:
    /// the modal oscillator) and drops the cached coefficients. `extra` states (the run
    /// integrals) follow the plant state and have no linear part.
    pub fn load(&mut self, model: &ReducedModel, extra: usize) {
        model.assert_consistent();
        let n = model.modes();
        let ns = 2 * n + 2;
        self.ns = ns;
        // M_0⁻¹ by its Schur complement s = J_0 − |m|² (> 0 for a validated model).
        let m = &model.m_theta_q;
        let s = model.j0 - m.norm_squared();
        let minv = |i: usize, j: usize| -> f64 {
            match (i, j) {
                (0, 0) => 1.0 / s,
                (0, j) => -m[j - 1] / s,
                (i, 0) => -m[i - 1] / s,
                (i, j) => f64::from(u8::from(i == j)) + m[i - 1] * m[j - 1] / s,
            }
        };
        let fill = |braked: bool| {
            let mut a = vec![0.0; ns * ns];
            for i in 0..=n {
                a[i * ns + n + 1 + i] = 1.0;
            }
            for i in 0..=n {
                if braked && i == 0 {
                    continue;
                }
                let row = n + 1 + i;
                for k in 0..n {
                    let w = model.omega[k];
                    let (stiff, damp) = (w * w, 2.0 * model.zeta[k] * w);
                    let g = if braked {
                        f64::from(u8::from(i == k + 1))
                    } else {
                        minv(i, k + 1)
                    };
                    a[row * ns + 1 + k] = -g * stiff;
                    a[row * ns + n + 2 + k] = -g * damp;
                }
            }
            if braked {
                // θ and θ' frozen.
                for c in 0..ns {
                    a[c] = 0.0;
                }
            }
            a
        };
        self.a_free = fill(false);
        self.a_braked = fill(true);
        self.av_free = rows_column_major(&self.a_free, ns, n + 1, ns);
        self.av_braked = rows_column_major(&self.a_braked, ns, n + 1, ns);
        self.cache.clear();
        let dim = ns + extra;
        for v in [
            &mut self.nu,
            &mut self.na,
            &mut self.nb,
            &mut self.nc,
            &mut self.sa,
            &mut self.sb,
            &mut self.sc,
        ] {
            v.clear();
            v.resize(dim, 0.0);
        }
    }

    /// The linear part `A` (row-major `(2n+2)²`) with the hub free or locked.
    pub fn linear_part(&self, braked: bool) -> &[f64] {
        if braked {
            &self.a_braked
        } else {
            &self.a_free
        }
    }

    /// Computes and caches the coefficients of step length `h` (s) for the hub free or
    /// locked (no-op if cached).
    pub fn prepare(&mut self, h: f64, braked: bool) {
        if self.find(h, braked).is_some() {
            return;
        }
        let ns = self.ns;
        let a = self.linear_part(braked);
        // φ_0 … φ_3 of Z = hA, on the rates columns only, from the exponential of the
        // block matrix W = [[Z, C, 0, 0], [0, 0, I, 0], [0, 0, 0, I], 0] (C: the ns × nh
        // selection of the rates columns, I: nh × nh), whose first block row is
        // [e^Z, φ_1 C, φ_2 C, φ_3 C]; likewise [[Z/2, C], 0] for the half step.
        let nh = ns / 2;
        let mut w = DMatrix::<f64>::zeros(ns + 3 * nh, ns + 3 * nh);
        let mut w2 = DMatrix::<f64>::zeros(ns + nh, ns + nh);
        for i in 0..ns {
            for j in 0..ns {
                w[(i, j)] = h * a[i * ns + j];
                w2[(i, j)] = 0.5 * h * a[i * ns + j];
            }
        }
        for r in 0..nh {
            w[(nh + r, ns + r)] = 1.0;
            w2[(nh + r, ns + r)] = 1.0;
            for b in 0..2 {
                w[(ns + b * nh + r, ns + (b + 1) * nh + r)] = 1.0;
            }
        }
        let ew = w.exp();
        let ew2 = w2.exp();
        // Block b ≥ 1 of the first block row, rates column j (nh ≤ j < ns).
        let blk = |m: &DMatrix<f64>, b: usize, i: usize, j: usize| {
            if b == 0 {
                m[(i, j)]
            } else {
                m[(i, ns + (b - 1) * nh + j - nh)]
            }
        };
        let mut c = Coefficients {
            h,
            braked,
            ..Default::default()
        };
        let n = ns / 2 - 1;
        for j in flexible_columns(n) {
            for i in 0..ns {
                c.e.push(blk(&ew, 0, i, j));
                c.e2.push(blk(&ew2, 0, i, j));
            }
        }
        (c.e_rate, c.e2_rate) = if braked { (0.0, 0.0) } else { (h, 0.5 * h) };
        debug_assert!(
            (0..ns).all(|i| {
                let unit = |j: usize| f64::from(u8::from(i == j));
                let rate = |r: f64| unit(n + 1) + if i == 0 { r } else { 0.0 };
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
                close(blk(&ew, 0, i, 0), unit(0))
                    && close(blk(&ew2, 0, i, 0), unit(0))
                    && close(blk(&ew, 0, i, n + 1), rate(c.e_rate))
                    && close(blk(&ew2, 0, i, n + 1), rate(c.e2_rate))
            }),
            "closed-form θ, θ' columns of the exponential"
        );
        for j in ns / 2..ns {
            for i in 0..ns {
                let (p1, p2, p3) = (blk(&ew, 1, i, j), blk(&ew, 2, i, j), blk(&ew, 3, i, j));
                c.p.push(0.5 * h * blk(&ew2, 1, i, j));
                c.f1.push(h * (p1 - 3.0 * p2 + 4.0 * p3));
                c.f2.push(2.0 * h * (p2 - 2.0 * p3));
                c.f3.push(h * (4.0 * p3 - p2));
            }
        }
        self.cache.push(c);
    }

    /// The cached coefficients of `(h, braked)` ([`Etdrk4::prepare`]), in the layouts of
    /// [`Coefficients`]: `e`, `e2` on the flexible columns (`ns × 2n`), `p`, `f1`, `f2`,
    /// `f3` on the rates columns (`ns × ns/2`), all column-major.
    pub(crate) fn coefficients(&self, h: f64, braked: bool) -> Option<CoefficientsView<'_>> {
        self.find(h, braked).map(|i| {
            let c = &self.cache[i];
            CoefficientsView {
                e: &c.e,
                e2: &c.e2,
                e_rate: c.e_rate,
                e2_rate: c.e2_rate,
                p: &c.p,
                f1: &c.f1,
                f2: &c.f2,
                f3: &c.f3,
            }
        })
    }

    /// The rates rows of `A` on the flexible columns (column-major `ns/2 × 2n`), with the
    /// hub free or locked.
    pub(crate) fn rates_linear(&self, braked: bool) -> &[f64] {
        if braked {
            &self.av_braked
        } else {
            &self.av_free
        }
    }

    /// The `(h, braked)` of the cached coefficient sets, in caching order.
    pub(crate) fn cached(&self) -> impl Iterator<Item = (f64, bool)> + '_ {
        self.cache.iter().map(|c| (c.h, c.braked))
    }

    fn find(&self, h: f64, braked: bool) -> Option<usize> {
        self.cache
            .iter()
            .position(|c| c.braked == braked && (c.h - h).abs() <= H_TOL * h.abs())
    }

    /// One step of length `h` from `(t, x)` (`x` overwritten); `rhs` evaluates the full
    /// `f` of `[plant, extra]`. The coefficients of `(h, braked)` must have been
    /// [`Etdrk4::prepare`]d (computed here otherwise, which allocates).
    #[track_caller]
    pub fn step<R: Rhs + ?Sized>(&mut self, rhs: &R, t: f64, x: &mut [f64], h: f64, braked: bool) {
        // Constant plant sizes (1 to 4 modes), with the closed loop's run integrals or
        // without extra states, get unrolled instances.
        const I: usize = INTEGRALS;
        match (self.ns, rhs.dim().saturating_sub(self.ns)) {
            (4, I) => self.step_sized::<4, 2, I, R>(rhs, t, x, h, braked),
            (6, I) => self.step_sized::<6, 3, I, R>(rhs, t, x, h, braked),
            (8, I) => self.step_sized::<8, 4, I, R>(rhs, t, x, h, braked),
            (10, I) => self.step_sized::<10, 5, I, R>(rhs, t, x, h, braked),
            (4, _) => self.step_sized::<4, 2, 0, R>(rhs, t, x, h, braked),
            (6, _) => self.step_sized::<6, 3, 0, R>(rhs, t, x, h, braked),
            (8, _) => self.step_sized::<8, 4, 0, R>(rhs, t, x, h, braked),
            (10, _) => self.step_sized::<10, 5, 0, R>(rhs, t, x, h, braked),
            _ => self.step_sized::<0, 0, 0, R>(rhs, t, x, h, braked),
        }
    }

    /// [`Etdrk4::step`] for plant state length `NS`, half length `NH = NS/2` (both 0:
    /// the runtime lengths) and `X` extra states (0: the runtime count, with `NS` given).
    #[track_caller]
    #[inline(always)]
    fn step_sized<const NS: usize, const NH: usize, const X: usize, R: Rhs + ?Sized>(
        &mut self,
        rhs: &R,
        t: f64,
        x: &mut [f64],
        h: f64,
        braked: bool,
    ) {
        let dim = if NS != 0 && X != 0 { NS + X } else { rhs.dim() };
        debug_assert_eq!(dim, rhs.dim());
        assert!(
            x.len() == dim && self.nu.len() == dim && dim >= self.ns,
            "ETDRK4 workspace size"
        );
        let idx = match self.find(h, braked) {
            Some(i) => i,
            None => {
                self.prepare(h, braked);
                self.cache.len() - 1
            }
        };
        let ns = if NS == 0 { self.ns } else { NS };
        let nh = ns / 2;
        let n = nh - 1;
        let av = if braked {
            &self.av_braked
        } else {
            &self.av_free
        };
        let c = &self.cache[idx];
        let (nu, na, nb, nc) = (&mut self.nu, &mut self.na, &mut self.nb, &mut self.nc);
        let (sa, sb, sc) = (&mut self.sa, &mut self.sb, &mut self.sc);
        let hh = 0.5 * h;
        // Stage u: N(u) (rates half in nu[nh..ns], integrands in nu[ns..]).
        rhs.eval(t, x, nu);
        remove_linear::<NH>(av, x, &mut nu[nh..ns], nh, n);
        // Stage a = e^{Z/2} u + P N(u); sb keeps e^{Z/2} u for stage b.
        exp_times::<NS>(&c.e2, c.e2_rate, x, sb, ns);
        sa[..ns].copy_from_slice(&sb[..ns]);
        matvec::<NS, true>(&c.p, &nu[nh..ns], &mut sa[..ns], ns, nh);
        extra_stage(&mut sa[ns..dim], &x[ns..dim], hh, &nu[ns..dim]);
        rhs.eval(t + hh, sa, na);
        remove_linear::<NH>(av, sa, &mut na[nh..ns], nh, n);
        // Stage b = e^{Z/2} u + P N(a).
        matvec::<NS, true>(&c.p, &na[nh..ns], &mut sb[..ns], ns, nh);
        extra_stage(&mut sb[ns..dim], &x[ns..dim], hh, &na[ns..dim]);
        rhs.eval(t + hh, sb, nb);
        remove_linear::<NH>(av, sb, &mut nb[nh..ns], nh, n);
        // Stage c = e^{Z/2} a + P (2 N(b) − N(u)); nc[nh..ns] is scratch for 2N(b) − N(u).
        for i in nh..ns {
            nc[i] = 2.0 * nb[i] - nu[i];
        }
        exp_times::<NS>(&c.e2, c.e2_rate, sa, sc, ns);
        matvec::<NS, true>(&c.p, &nc[nh..ns], &mut sc[..ns], ns, nh);
        extra_stage(&mut sc[ns..dim], &x[ns..dim], h, &nb[ns..dim]);
        rhs.eval(t + h, sc, nc);
        remove_linear::<NH>(av, sc, &mut nc[nh..ns], nh, n);
        // u⁺ = e^Z u + F1 N(u) + F2 (N(a) + N(b)) + F3 N(c); sa[nh..ns] is scratch.
        for i in nh..ns {
            sa[i] = na[i] + nb[i];
        }
        exp_times::<NS>(&c.e, c.e_rate, x, sb, ns);
        matvec::<NS, true>(&c.f1, &nu[nh..ns], &mut sb[..ns], ns, nh);
        matvec::<NS, true>(&c.f2, &sa[nh..ns], &mut sb[..ns], ns, nh);
        matvec::<NS, true>(&c.f3, &nc[nh..ns], &mut sb[..ns], ns, nh);
        x[..ns].copy_from_slice(&sb[..ns]);
        let h6 = h / 6.0;
        let (xe, ue, ae, be, ce) = (
            &mut x[ns..dim],
            &nu[ns..dim],
            &na[ns..dim],
            &nb[ns..dim],
            &nc[ns..dim],
        );
        for i in 0..xe.len() {
            xe[i] += h6 * (ue[i] + 2.0 * (ae[i] + be[i]) + ce[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::integrator::Rk4;
    use crate::sim::PlantRhs;
    use nalgebra::DVector;

    fn model() -> ReducedModel {
        ReducedModel {
            zeta: DVector::from_vec(vec![0.01, 0.02]),
            ..ReducedModel::hand_made()
        }
    }

    #[test]
    fn linear_part_is_the_jacobian_at_rest_works() {
        // A against central differences of the plant's f at rest (independent code path:
        // ReducedModel::accelerations). f is linear at rest up to O(δ²) terms.
        let m = model();
        let mut e = Etdrk4::new();
        e.load(&m, 0);
        let u = [0.0, 0.0];
        for braked in [false, true] {
            let rhs = PlantRhs {
                model: &m,
                tau: 0.0,
                u: &u,
                braked,
            };
            let a = e.linear_part(braked);
            let ns = 6;
            for j in 0..ns {
                if braked && (j == 0 || j == 3) {
                    continue;
                }
                let d = 1e-6;
                let (mut xp, mut xm) = ([0.0; 6], [0.0; 6]);
                xp[j] = d;
                xm[j] = -d;
                let (mut fp, mut fm) = ([0.0; 6], [0.0; 6]);
                rhs.eval(0.0, &xp, &mut fp);
                rhs.eval(0.0, &xm, &mut fm);
                for i in 0..ns {
                    let fd = (fp[i] - fm[i]) / (2.0 * d);
                    let scale = a[i * ns + j].abs().max(1.0);
                    assert!(
                        (fd - a[i * ns + j]).abs() < 1e-6 * scale,
                        "{i},{j} {braked}"
                    );
                }
            }
        }
    }

    #[test]
    fn phi_functions_satisfy_their_identities_works() {
        // Independent identities of the stored coefficients: (i) the semigroup
        // e^{Z/2} e^{Z/2} = e^Z; (ii) the weights are consistent, F1 + 2 F2 + F3 = h φ_1
        // (exactness for constant N), and Z φ_1(Z) = e^Z − I, so
        // A (F1 + 2 F2 + F3) = e^Z − I on the rates columns; (iii) likewise
        // A P = e^{Z/2} − I. Round-off level: entries of size ≤ 1e2, 1e-12 relative.
        let m = model();
        let mut e = Etdrk4::new();
        e.load(&m, 0);
        let h = 5e-4;
        let ns = 6;
        let nh = ns / 2;
        for braked in [false, true] {
            e.prepare(h, braked);
            let c = &e.cache[e.find(h, braked).unwrap()];
            let a = e.linear_part(braked);
            // Column-major storage: (i, j) at j ns + i, the rates columns at jj ns + i;
            // e, e2 on the flexible columns, the θ and θ' columns in closed form.
            let full = |m: &[f64], rate: f64, i: usize, j: usize| {
                let n = nh - 1;
                match j {
                    0 => f64::from(u8::from(i == 0)),
                    j if j == n + 1 => {
                        f64::from(u8::from(i == n + 1)) + if i == 0 { rate } else { 0.0 }
                    }
                    j => {
                        let col = flexible_columns(n).position(|c| c == j).unwrap();
                        m[col * ns + i]
                    }
                }
            };
            let e = |i: usize, j: usize| full(&c.e, c.e_rate, i, j);
            let e2 = |i: usize, j: usize| full(&c.e2, c.e2_rate, i, j);
            for i in 0..ns {
                for j in 0..ns {
                    let id = f64::from(u8::from(i == j));
                    let scale = e(i, j).abs().max(1.0);
                    let ee: f64 = (0..ns).map(|k| e2(i, k) * e2(k, j)).sum();
                    assert!((ee - e(i, j)).abs() < 1e-12 * scale, "{i},{j}");
                    if j < nh {
                        continue;
                    }
                    let jj = j - nh;
                    let za: f64 = (0..ns)
                        .map(|k| {
                            let w = c.f1[jj * ns + k] + 2.0 * c.f2[jj * ns + k] + c.f3[jj * ns + k];
                            a[i * ns + k] * w
                        })
                        .sum();
                    assert!((za - (e(i, j) - id)).abs() < 1e-12 * scale, "{i},{j}");
                    let zp: f64 = (0..ns).map(|k| a[i * ns + k] * c.p[jj * ns + k]).sum();
                    assert!((zp - (e2(i, j) - id)).abs() < 1e-12 * scale, "{i},{j}");
                }
            }
        }
    }

    /// Integrates the plant from a moving, vibrating state over `t_end` with `steps`
    /// steps of either scheme; returns the final state.
    fn run(etd: bool, steps: usize, braked: bool) -> Vec<f64> {
        let m = model();
        let u = [40.0, -25.0];
        let rhs = PlantRhs {
            model: &m,
            tau: 0.02,
            u: &u,
            braked,
        };
        let mut x = vec![
            0.1,
            0.002,
            -0.0003,
            if braked { 0.0 } else { 2.0 },
            0.05,
            -0.1,
        ];
        let t_end = 0.05;
        let h = t_end / steps as f64;
        let mut e = Etdrk4::new();
        e.load(&m, 0);
        let mut rk = Rk4::new(6);
        for k in 0..steps {
            if etd {
                e.step(&rhs, k as f64 * h, &mut x, h, braked);
            } else {
                rk.step(&rhs, k as f64 * h, &mut x, h);
            }
        }
        x
    }

    fn dist(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn etdrk4_fourth_order_works() {
        // Reference: RK4 with 20 000 steps (error ~1e-15 here). Halving h (2e-3 → 1e-3 s)
        // divides the ETDRK4 error by at least 16 (order four; measured ≈ 160 at these
        // still pre-asymptotic steps); the hub moves at 2 rad/s, so N is not small.
        let reference = run(false, 20_000, false);
        let err = |s| dist(&run(true, s, false), &reference);
        let (e1, e2) = (err(25), err(50));
        let ratio = e1 / e2;
        assert!(ratio > 12.0, "ratio {ratio} ({e1:e}, {e2:e})");
    }

    #[test]
    fn etdrk4_exact_when_braked_works() {
        // Hub locked: the plant is linear with constant input, so a single step over
        // 0.05 s (ω_2 h = 14) is exact up to round-off.
        let reference = run(false, 20_000, true);
        let one = run(true, 1, true);
        let d = dist(&one, &reference);
        assert!(d < 1e-12, "{d:e}");
        assert!(one[3].abs() < 1e-300 && (one[0] - 0.1).abs() < 1e-300);
    }
}
