//! Modal solution: natural frequencies and mass-normalised mode shapes (docs/model.md#modal-solution).

use super::assembly::Assembled;
use super::eigen::{dot, Lanczos};
use super::element;
use super::flexibility::Flexibility;
use super::mesh::Mesh;
use crate::error::{Error, Result};
use crate::model::{Arm, Boundary, Layout};

/// Relative Ritz residual `‖Op y − θ y‖_M / θ` at which Lanczos stops (the floor is about
/// `ε θ₁/θ_k`). The Rayleigh-quotient eigenvalue error is of the order of the squared vector
/// error, and the backward error of the returned pairs is ~1e-14.
const LANCZOS_TOL: f64 = 1e-12;
/// Accepted backward error `‖Kφ − λMφ‖ / ((‖K‖ + |λ| ‖M‖) ‖φ‖)` and M-orthonormality
/// defect `max |φ_iᵀ M φ_j − δ_ij|` of the returned modes (machine level is ~1e-16·√N).
const ACCEPT: f64 = 1e-10;
/// Accepted relative deviation between the Ritz value `1/θ` and the Rayleigh quotient
/// `∫ EI φ''² dx` of the mass-normalised Ritz vector.
const CONSISTENCY: f64 = 1e-8;

/// Largest number of modes [`ModalSolver`] computes in one solve: far more than a
/// controller or a plant model uses. Bounds memory and time (the Lanczos basis holds about
/// `3 n + 30` vectors). Measured with the flexibility solver and the reference arm (pairs
/// at 0 and 0.255 m): 30 modes meet the 1e-10 residual and M-orthonormality acceptance at
/// 1000 and 10000 elements, clamped and hub (backward error ≤ 1.5e-12). With an extreme
/// tip rotary inertia of 0.1 kg m² (the value that limited the former solver) the hub
/// boundary passes at 1000 and 2000 elements, but the clamped one misses the acceptance
/// at 1000 (1.2e-10) and both miss it at 10000; such a solve returns
/// [`Error::EigenNoConvergence`], never unchecked modes.
pub const MAX_MODES: usize = 30;

/// Value of a mode shape and its derivatives at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeValue {
    /// Deflection φ (m per unit modal coordinate), relative to the frame clamped at the hub.
    pub w: f64,
    /// Slope φ' (rad per unit modal coordinate).
    pub slope: f64,
    /// Curvature φ'' (1/m per unit modal coordinate); piecewise in the FE model.
    pub curvature: f64,
}

/// Modes of the arm: frequencies and mass-normalised shapes.
///
/// Shapes are normalised as `φ_kᵀ M φ_l = δ_kl` with the full M (including θ and the
/// `M_θw` coupling for the hub boundary) and signed so that the tip deflection is positive.
#[derive(Debug, Clone)]
pub struct Modes {
    /// Root boundary condition of the solve.
    pub boundary: Boundary,
    /// The mesh.
    pub mesh: Mesh,
    /// Circular frequencies ω_k (rad/s), ascending; vibration modes only (the hub's rigid
    /// mode is not included).
    pub omega: Vec<f64>,
    /// DOF vectors `[w_0, w'_0, …, w_n, w'_n]` per mode (node 0 zero), row-major.
    dofs: Vec<f64>,
    /// Hub-angle component θ per mode (0 for clamped).
    theta: Vec<f64>,
}

impl Modes {
    /// Number of modes.
    pub fn count(&self) -> usize {
        self.omega.len()
    }

    /// Frequencies `f_k = ω_k / 2π` (Hz).
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.omega
            .iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect()
    }

    /// φ_k, φ_k', φ_k'' at `x` (m), from the Hermite interpolation of the element containing
    /// x (the right element at an interior node, the last at x = L).
    pub fn shape_at(&self, k: usize, x: f64) -> ShapeValue {
        assert!(k < self.count(), "mode {k} of {}", self.count());
        let e = self.mesh.element_at(x);
        let (xa, xb) = (self.mesh.nodes[e], self.mesh.nodes[e + 1]);
        let l = xb - xa;
        let xi = ((x - xa) / l).clamp(0.0, 1.0);
        let (n, d, dd) = element::shape(l, xi);
        let ndof = 2 * self.mesh.nodes.len();
        let v = &self.dofs[k * ndof + 2 * e..k * ndof + 2 * e + 4];
        ShapeValue {
            w: dot(&n, v),
            slope: dot(&d, v),
            curvature: dot(&dd, v),
        }
    }

    /// Hub-angle component θ of mode k (rad per unit modal coordinate; 0 for clamped).
    pub fn hub_angle(&self, k: usize) -> f64 {
        self.theta[k]
    }

    /// Nodal DOFs `[w_j, w'_j]` of mode k over all nodes (node 0 included, zero).
    pub fn nodal(&self, k: usize) -> &[f64] {
        let ndof = 2 * self.mesh.nodes.len();
        &self.dofs[k * ndof..(k + 1) * ndof]
    }
}

/// Reusable modal solver: mesh, assembled matrices, the flexibility data and the Lanczos
/// basis live here, so a sweep re-solves without allocating. It also carries a
/// [`crate::fe::TransferSolver`] ([`ModalSolver::transfer`]), so one per-worker workspace
/// serves both frequency methods.
///
/// Method: shift-invert Lanczos with σ = 0 ([`crate::fe`] module docs) on
/// `Op = K⁻¹ M̃` over the beam DOFs, `K⁻¹` by the flexibility sweeps (equilibrium from the
/// tip, compatibility from the root; K is neither formed nor factored, which keeps the
/// lowest eigenvalues free of the `ε κ(K) ∝ ε N⁴` rounding of an assembled K). Clamped:
/// `M̃ = M`. Hub: θ is condensed out, `M̃ = M_ww − M_wθ M_θw / M_θθ` (exact for every
/// λ ≠ 0, so the rigid mode never appears), and `θ = −M_θw w / M_θθ` restores the full
/// mode.
#[derive(Debug, Clone, Default)]
pub struct ModalSolver {
    mesh: Mesh,
    breaks: Vec<f64>,
    sys: Assembled,
    flex: Flexibility,
    lanczos: Lanczos,
    vecs: Vec<f64>,
    lambda: Vec<f64>,
    tmp: Vec<f64>,
    tmp2: Vec<f64>,
    /// Lanczos steps of the last solve.
    last_steps: usize,
    /// Transfer-matrix solver of the same worker (exact frequencies, warm-started).
    transfer: super::transfer::TransferSolver,
}

impl ModalSolver {
    /// An empty solver; buffers grow on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// The exact transfer-matrix solver kept with this workspace ([`crate::fe::TransferSolver`]:
    /// its buffers and warm-start history follow the worker that owns the `ModalSolver`).
    pub fn transfer(&mut self) -> &mut super::transfer::TransferSolver {
        &mut self.transfer
    }

    /// Lanczos steps taken by the last solve (for tests and benchmarks).
    pub fn last_steps(&self) -> usize {
        self.last_steps
    }

    /// The `n_modes` lowest vibration modes of `arm` with `layout`, meshed with
    /// `elements` target elements.
    ///
    /// Errors: bad layout or element count, too many modes for the mesh or more than
    /// [`MAX_MODES`], or an eigensolve that misses the accuracy
    /// ([`Error::EigenNoConvergence`]).
    pub fn solve(
        &mut self,
        arm: &Arm,
        layout: &Layout,
        boundary: Boundary,
        elements: usize,
        n_modes: usize,
    ) -> Result<Modes> {
        self.run(arm, layout, boundary, elements, n_modes, true)?;
        let dim = self.sys.dim();
        let o = usize::from(self.sys.hub);
        let nodes = self.mesh.nodes.len();
        let ndof = 2 * nodes;
        let mut dofs = vec![0.0; n_modes * ndof];
        let mut theta = vec![0.0; n_modes];
        for k in 0..n_modes {
            let v = &self.vecs[k * dim..(k + 1) * dim];
            dofs[k * ndof + 2..(k + 1) * ndof].copy_from_slice(&v[o..]);
            if o == 1 {
                theta[k] = v[0];
            }
        }
        Ok(Modes {
            boundary,
            mesh: self.mesh.clone(),
            omega: self.lambda.iter().map(|l| l.sqrt()).collect(),
            dofs,
            theta,
        })
    }

    /// Fast path for sweeps: the `out.len()` lowest frequencies (Hz) into `out`. No heap
    /// allocation once warm for the same sizes.
    ///
    /// Checks (all free by-products of the solve): the Lanczos Ritz residual
    /// `‖Op y − θ y‖_M / θ ≤ 1e-12` from the recurrence (`|β_m s_{m,i}|`), the M-norm of
    /// each Ritz vector `y = Q s` (`|yᵀ M y − 1| ≤ 1e-10`, which catches a basis that lost
    /// M-orthonormality), and the agreement of the Rayleigh quotient with the Ritz value.
    /// [`ModalSolver::solve`] also checks the backward error `‖Kφ − λMφ‖` and the
    /// M-orthonormality of the modes explicitly. The frequencies are identical to
    /// those of [`ModalSolver::solve`].
    pub fn frequencies(
        &mut self,
        arm: &Arm,
        layout: &Layout,
        boundary: Boundary,
        elements: usize,
        out: &mut [f64],
    ) -> Result<()> {
        self.run(arm, layout, boundary, elements, out.len(), false)?;
        for (o, l) in out.iter_mut().zip(&self.lambda) {
            *o = l.sqrt() / (2.0 * std::f64::consts::PI);
        }
        Ok(())
    }

    /// [`ModalSolver::frequencies`] plus the deflections of the mass-normalised mode shapes
    /// (tip deflection positive) at the points `xs` (m): `out_shapes[k·xs.len() + j] =
    /// φ_k(xs[j])` (m per unit modal coordinate), k = 0 … `out_hz.len()` − 1. No heap
    /// allocation once warm for the same sizes.
    ///
    /// Panics if `out_shapes.len() != out_hz.len() · xs.len()`.
    #[track_caller]
    #[allow(clippy::too_many_arguments)]
    pub fn frequencies_and_shapes(
        &mut self,
        arm: &Arm,
        layout: &Layout,
        boundary: Boundary,
        elements: usize,
        xs: &[f64],
        out_hz: &mut [f64],
        out_shapes: &mut [f64],
    ) -> Result<()> {
        assert!(
            out_shapes.len() == out_hz.len() * xs.len(),
            "shape buffer of {} for {} modes at {} points",
            out_shapes.len(),
            out_hz.len(),
            xs.len()
        );
        self.frequencies(arm, layout, boundary, elements, out_hz)?;
        let dim = self.sys.dim();
        let o = usize::from(self.sys.hub);
        let n_modes = out_hz.len();
        for (j, &x) in xs.iter().enumerate() {
            let e = self.mesh.element_at(x);
            let (xa, xb) = (self.mesh.nodes[e], self.mesh.nodes[e + 1]);
            let l = xb - xa;
            let xi = ((x - xa) / l).clamp(0.0, 1.0);
            let (n, _, _) = element::shape(l, xi);
            for k in 0..n_modes {
                let v = &self.vecs[k * dim + o..(k + 1) * dim];
                // Element e's DOFs are banded 2e − 2 … 2e + 1 (node 0 clamped).
                let w = if e == 0 {
                    n[2] * v[0] + n[3] * v[1]
                } else {
                    dot(&n, &v[2 * e - 2..2 * e + 2])
                };
                out_shapes[k * xs.len() + j] = w;
            }
        }
        Ok(())
    }

    /// Mesh, assemble, factor, Lanczos, Ritz vectors, checks; leaves λ (ascending) and the
    /// mass-normalised vectors in `self.lambda`, `self.vecs`. `full_checks` adds the
    /// explicit backward error and M-orthonormality (see [`ModalSolver::frequencies`]).
    fn run(
        &mut self,
        arm: &Arm,
        layout: &Layout,
        boundary: Boundary,
        elements: usize,
        n_modes: usize,
        full_checks: bool,
    ) -> Result<()> {
        if n_modes == 0 {
            return Err(Error::invalid("modes.count", "at least one mode is needed"));
        }
        if n_modes > MAX_MODES {
            return Err(Error::invalid(
                "modes.count",
                format!("at most {MAX_MODES} modes can be computed (asked {n_modes})"),
            ));
        }
        self.mesh.rebuild(arm, layout, elements, &mut self.breaks)?;
        self.sys.assemble(arm, &self.mesh, boundary, full_checks);
        let hub = boundary == Boundary::Hub;
        let dim = self.sys.dim();
        let nb = self.sys.nb;
        if n_modes > nb {
            return Err(Error::invalid(
                "modes.count",
                format!("{n_modes} modes asked of a mesh with {nb} free DOFs"),
            ));
        }
        // Op = K⁻¹ M̃ on the banded DOFs (θ condensed out for the hub boundary, which
        // leaves exactly the nonzero eigenvalues), K⁻¹ by the flexibility sweeps.
        self.flex.setup(&self.mesh);
        let (sys, flex) = (&self.sys, &self.flex);
        self.lanczos.run(
            nb,
            n_modes,
            LANCZOS_TOL,
            |x| flex.solve(x),
            |x, y| sys.mul_m_condensed(x, y),
        )?;
        self.last_steps = self.lanczos.steps;
        self.lambda.clear();
        self.vecs.resize(n_modes * dim, 0.0);
        self.tmp.resize(dim, 0.0);
        self.tmp2.resize(dim, 0.0);
        let tip_w = dim - 2;
        let o = usize::from(hub);
        for k in 0..n_modes {
            // λ = 1/θ, ascending since θ is descending.
            let lam_ritz = 1.0 / self.lanczos.theta[k];
            let v = &mut self.vecs[k * dim..(k + 1) * dim];
            self.lanczos.ritz_vector(k, &mut v[o..]);
            if hub {
                v[0] = self.sys.condensed_theta(&v[1..]);
            }
            self.sys.mul_m(v, &mut self.tmp);
            let vmv = dot(v, &self.tmp);
            // y = Q s with ‖s‖ = 1: yᵀ M y = yᵀ M̃ y = 1 unless Q lost M-orthonormality.
            let defect = (vmv - 1.0).abs();
            if defect.is_nan() || defect > ACCEPT {
                return Err(Error::EigenNoConvergence {
                    converged: k,
                    wanted: n_modes,
                    iterations: self.lanczos.steps,
                    residual: defect,
                });
            }
            let mut s = 1.0 / vmv.sqrt();
            if v[tip_w] < 0.0 {
                s = -s;
            }
            v.iter_mut().for_each(|x| *x *= s);
            // λ from the Rayleigh quotient with the curvature form of the strain energy
            // (error quadratic in the vector's, and free of the cancellation in K x).
            let lam = strain_energy(&self.mesh, &v[o..]);
            // Both λ are accurate (rounding ~ ε N² for the curvatures), so they agree far
            // better than this; a larger deviation means a wrong Ritz pair.
            let dev = (lam - lam_ritz).abs();
            if dev.is_nan() || dev > CONSISTENCY * lam_ritz.abs() {
                return Err(Error::EigenNoConvergence {
                    converged: k,
                    wanted: n_modes,
                    iterations: self.lanczos.steps,
                    residual: dev / lam_ritz.abs(),
                });
            }
            self.lambda.push(lam);
        }
        if full_checks {
            self.full_checks(n_modes)?;
        }
        Ok(())
    }

    /// Backward error `‖Kφ − λMφ‖ / ((‖K‖ + |λ| ‖M‖) ‖φ‖)` and M-orthonormality of the
    /// modes in `self.vecs`, both to [`ACCEPT`].
    fn full_checks(&mut self, n_modes: usize) -> Result<()> {
        let dim = self.sys.dim();
        let (nk, nm) = self.sys.norms();
        let mut worst_res: f64 = 0.0;
        for k in 0..n_modes {
            let lam = self.lambda[k];
            let v = &self.vecs[k * dim..(k + 1) * dim];
            self.sys.mul_k(v, &mut self.tmp);
            self.sys.mul_m(v, &mut self.tmp2);
            let res = self
                .tmp
                .iter()
                .zip(&self.tmp2)
                .map(|(a, b)| (a - lam * b).powi(2))
                .sum::<f64>()
                .sqrt();
            let vn = dot(v, v).sqrt();
            worst_res = worst_res.max(res / ((nk + lam.abs() * nm) * vn));
        }
        let mut worst_orth: f64 = 0.0;
        for i in 0..n_modes {
            self.sys
                .mul_m(&self.vecs[i * dim..(i + 1) * dim], &mut self.tmp);
            for j in 0..=i {
                let g = dot(&self.tmp, &self.vecs[j * dim..(j + 1) * dim]);
                let target = if i == j { 1.0 } else { 0.0 };
                worst_orth = worst_orth.max((g - target).abs());
            }
        }
        let worst = worst_res.max(worst_orth);
        if worst.is_nan() || worst > ACCEPT {
            return Err(Error::EigenNoConvergence {
                converged: 0,
                wanted: n_modes,
                iterations: self.lanczos.steps,
                residual: worst,
            });
        }
        Ok(())
    }
}

/// `∫ EI φ''² dx` of the banded DOF vector `v` (`[w_1, w'_1, …]`, node 0 clamped).
fn strain_energy(mesh: &Mesh, v: &[f64]) -> f64 {
    let mut u = 0.0;
    for e in 0..mesh.elements() {
        let l = mesh.nodes[e + 1] - mesh.nodes[e];
        let ve = if e == 0 {
            [0.0, 0.0, v[0], v[1]]
        } else {
            [v[2 * e - 2], v[2 * e - 1], v[2 * e], v[2 * e + 1]]
        };
        u += element::strain_energy(mesh.sections[e], l, ve);
    }
    u
}

/// Last residual measures, exposed for tests: see [`modal_checks`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalChecks {
    /// Worst backward error `‖Kφ − λMφ‖ / ((‖K‖∞ + |λ| ‖M‖∞) ‖φ‖)`.
    pub residual: f64,
    /// Worst `|φ_iᵀ M φ_j − δ_ij|`.
    pub orthonormality: f64,
}

/// Residual and M-orthonormality of `modes` against freshly assembled K and M (an
/// independent check of a solve; allocates).
pub fn modal_checks(arm: &Arm, modes: &Modes) -> ModalChecks {
    let sys = Assembled::new(arm, &modes.mesh, modes.boundary);
    let dim = sys.dim();
    let o = usize::from(sys.hub);
    let (nk, nm) = sys.norms();
    let vec_of = |k: usize| -> Vec<f64> {
        let mut v = vec![0.0; dim];
        v[o..].copy_from_slice(&modes.nodal(k)[2..]);
        if o == 1 {
            v[0] = modes.hub_angle(k);
        }
        v
    };
    let vs: Vec<Vec<f64>> = (0..modes.count()).map(vec_of).collect();
    let mut kv = vec![0.0; dim];
    let mut mv = vec![0.0; dim];
    let mut residual: f64 = 0.0;
    let mut orthonormality: f64 = 0.0;
    for (i, v) in vs.iter().enumerate() {
        let lam = modes.omega[i] * modes.omega[i];
        sys.mul_k(v, &mut kv);
        sys.mul_m(v, &mut mv);
        let r = kv
            .iter()
            .zip(&mv)
            .map(|(a, b)| (a - lam * b).powi(2))
            .sum::<f64>()
            .sqrt();
        residual = residual.max(r / ((nk + lam * nm) * dot(v, v).sqrt()));
        for (j, u) in vs.iter().enumerate().take(i + 1) {
            let target = if i == j { 1.0 } else { 0.0 };
            orthonormality = orthonormality.max((dot(&mv, u) - target).abs());
        }
    }
    ModalChecks {
        residual,
        orthonormality,
    }
}
