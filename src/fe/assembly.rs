//! Assembly of the banded stiffness and mass matrices (half-bandwidth 3), with the hub's
//! dense border row for the `hub` boundary.
//!
//! Free DOFs: `w_j, w'_j` of nodes `j = 1 … n` (node 0 is clamped to the rotating frame),
//! banded index `2(j−1)` and `2(j−1)+1`. For [`Boundary::Hub`] the hub angle θ adds the
//! border `M_θθ = J_h + ∫ m (r+x)² dx + m_L (r+L)² + J_L`,
//! `M_θw = ∫ m (r+x) N dx + m_L (r+L) N(L) + J_L N'(L)` and no stiffness. The tip mass adds
//! `m_L` to the `w_n` diagonal and `J_L` to the `w'_n` diagonal of M.

use super::element;
use super::mesh::Mesh;
use crate::model::{Arm, Boundary};

/// Half-bandwidth of the banded matrices.
pub const BAND: usize = 3;

/// Assembled K and M: symmetric banded storage (`4` entries per row, `a[4i + d] = A[i][i−d]`)
/// over the `2n` beam DOFs, plus the hub border (θ) for the hub boundary.
///
/// Dense DOF order (see [`Assembled::stiffness_dense`]): `[θ, w_1, w'_1, …, w_n, w'_n]` for
/// the hub boundary, `[w_1, w'_1, …]` for the clamped one.
#[derive(Debug, Clone, Default)]
pub struct Assembled {
    pub(crate) nb: usize,
    pub(crate) hub: bool,
    pub(crate) kb: Vec<f64>,
    pub(crate) mb: Vec<f64>,
    /// `M_θθ` (hub boundary only, else 0).
    pub(crate) m_tt: f64,
    /// `M_θw` over the banded DOFs (hub boundary only, else empty).
    pub(crate) m_tw: Vec<f64>,
}

impl Assembled {
    /// Assembles K, M for `mesh` (allocating).
    pub fn new(arm: &Arm, mesh: &Mesh, boundary: Boundary) -> Self {
        let mut a = Assembled::default();
        a.assemble(arm, mesh, boundary, true);
        a
    }

    /// Total number of DOFs (including θ for the hub boundary).
    pub fn dim(&self) -> usize {
        self.nb + usize::from(self.hub)
    }

    /// Re-assembles in place, reusing capacity.
    /// Without `stiffness` only M (and the hub coupling) is assembled and K is left empty
    /// (the modal solver applies `K⁻¹` from the mesh and needs K only for its explicit
    /// residual check); [`Assembled::mul_k`] then panics.
    #[allow(clippy::needless_range_loop)] // element-matrix indices map to global DOFs
    pub(crate) fn assemble(&mut self, arm: &Arm, mesh: &Mesh, boundary: Boundary, stiffness: bool) {
        let n = mesh.elements();
        let nb = 2 * n;
        self.nb = nb;
        self.hub = boundary == Boundary::Hub;
        self.kb.clear();
        if stiffness {
            self.kb.resize(4 * nb, 0.0);
        }
        self.mb.clear();
        self.mb.resize(4 * nb, 0.0);
        self.m_tw.clear();
        if self.hub {
            self.m_tw.resize(nb, 0.0);
        }
        let r = arm.hub.radius;
        let mut m_tt = arm.hub.inertia;
        for e in 0..n {
            let (xa, xb) = (mesh.nodes[e], mesh.nodes[e + 1]);
            let l = xb - xa;
            let s = mesh.sections[e];
            let me = element::mass(s, l);
            // Local DOF a of element e is global 2e + a − 2 (DOFs 0, 1 of element 0 are
            // clamped); every pair of an element's DOFs lies within the band (|a − b| ≤ 3).
            let first = if e == 0 { 2 } else { 0 };
            let g0 = 2 * e;
            for a in first..4 {
                let ga = g0 + a - 2;
                for b in first..=a {
                    self.mb[4 * ga + (a - b)] += me[a][b];
                }
            }
            if stiffness {
                let ke = element::stiffness(s, l);
                for a in first..4 {
                    let ga = g0 + a - 2;
                    for b in first..=a {
                        self.kb[4 * ga + (a - b)] += ke[a][b];
                    }
                }
            }
            if self.hub {
                let (ce, jj) = element::hub_coupling(s, l, r + xa);
                m_tt += jj;
                for (a, c) in ce.iter().enumerate().skip(first) {
                    self.m_tw[g0 + a - 2] += c;
                }
            }
        }
        let (ml, jl, l) = (arm.tip.mass, arm.tip.rotary_inertia, arm.beam.length);
        self.mb[4 * (nb - 2)] += ml;
        self.mb[4 * (nb - 1)] += jl;
        if self.hub {
            self.m_tw[nb - 2] += ml * (r + l);
            self.m_tw[nb - 1] += jl;
            self.m_tt = m_tt + ml * (r + l) * (r + l) + jl;
        } else {
            self.m_tt = 0.0;
        }
    }

    /// `y = K x` (full DOF vector, θ first for the hub boundary).
    pub(crate) fn mul_k(&self, x: &[f64], y: &mut [f64]) {
        let o = usize::from(self.hub);
        if self.hub {
            y[0] = 0.0;
        }
        band_mul(&self.kb, &x[o..], &mut y[o..]);
    }

    /// `y = M x` (full DOF vector, θ first for the hub boundary).
    pub(crate) fn mul_m(&self, x: &[f64], y: &mut [f64]) {
        if self.hub {
            band_mul(&self.mb, &x[1..], &mut y[1..]);
            let t = x[0];
            let mut yt = self.m_tt * t;
            for ((yi, xi), c) in y[1..].iter_mut().zip(&x[1..]).zip(&self.m_tw) {
                *yi += c * t;
                yt += c * xi;
            }
            y[0] = yt;
        } else {
            band_mul(&self.mb, x, y);
        }
    }

    /// `y = M̃ x` on the banded DOFs: `M̃ = M_ww − M_wθ M_θw / M_θθ` for the hub boundary
    /// (the mass with θ condensed out: for λ ≠ 0 the θ row of `K φ = λ M φ` gives
    /// `θ = −M_θw w / M_θθ`, so `K_ww w = λ M̃ w`), `M_ww` for clamped.
    pub(crate) fn mul_m_condensed(&self, x: &[f64], y: &mut [f64]) {
        band_mul(&self.mb, x, y);
        if self.hub {
            let t = super::eigen::dot(&self.m_tw, x) / self.m_tt;
            super::eigen::axpy(-t, &self.m_tw, y);
        }
    }

    /// `θ = −M_θw w / M_θθ` of the hub boundary for the banded DOFs `w` (0 for clamped).
    pub(crate) fn condensed_theta(&self, w: &[f64]) -> f64 {
        if self.hub {
            -super::eigen::dot(&self.m_tw, w) / self.m_tt
        } else {
            0.0
        }
    }

    /// Row sums of |K| and |M| maxima (∞-norms), for relative residuals.
    pub(crate) fn norms(&self) -> (f64, f64) {
        let row_norm = |b: &[f64], i: usize| -> f64 {
            let mut s = b[4 * i].abs();
            for d in 1..=BAND {
                if i >= d {
                    s += b[4 * i + d].abs();
                }
                if i + d < self.nb {
                    s += b[4 * (i + d) + d].abs();
                }
            }
            s
        };
        let mut nk: f64 = 0.0;
        let mut nm: f64 = 0.0;
        for i in 0..self.nb {
            nk = nk.max(row_norm(&self.kb, i));
            let extra = if self.hub { self.m_tw[i].abs() } else { 0.0 };
            nm = nm.max(row_norm(&self.mb, i) + extra);
        }
        if self.hub {
            nm = nm.max(self.m_tt.abs() + self.m_tw.iter().map(|c| c.abs()).sum::<f64>());
        }
        (nk, nm)
    }

    fn dense(&self, band: &[f64], border: bool) -> Vec<f64> {
        let n = self.dim();
        let o = usize::from(self.hub);
        let mut a = vec![0.0; n * n];
        for i in 0..self.nb {
            for d in 0..=BAND.min(i) {
                let v = band[4 * i + d];
                let (r, c) = (i + o, i - d + o);
                a[r * n + c] = v;
                a[c * n + r] = v;
            }
        }
        if self.hub && border {
            a[0] = self.m_tt;
            for (i, &c) in self.m_tw.iter().enumerate() {
                a[(i + 1) * n] = c;
                a[i + 1] = c;
            }
        }
        a
    }

    /// Dense K, row-major `dim × dim` (for tests and the dense cross-check).
    pub fn stiffness_dense(&self) -> Vec<f64> {
        self.dense(&self.kb, false)
    }

    /// Dense M, row-major `dim × dim` (for tests and the dense cross-check).
    pub fn mass_dense(&self) -> Vec<f64> {
        self.dense(&self.mb, true)
    }
}

/// `y = A x` for symmetric banded `A` (lower storage, half-bandwidth 3):
/// `y_i = Σ_{|i−j| ≤ 3} A_ij x_j`. The interior rows run without branches.
#[allow(clippy::needless_range_loop)] // row-indexed banded kernel
pub(crate) fn band_mul(a: &[f64], x: &[f64], y: &mut [f64]) {
    let n = x.len();
    assert!(
        a.len() == 4 * n && y.len() == n,
        "band_mul dimension mismatch"
    );
    if n < 2 * BAND + 1 {
        for i in 0..n {
            y[i] = band_row(a, x, i);
        }
        return;
    }
    for i in 0..BAND {
        y[i] = band_row(a, x, i);
    }
    for i in BAND..n - BAND {
        // Row i's lower entries a[4i..4i+4], the upper ones a[4(i+d) + d].
        let r = &a[4 * i..4 * i + 16];
        let xs = &x[i - BAND..i + BAND + 1];
        let lo = r[3] * xs[0] + r[2] * xs[1] + r[1] * xs[2];
        let hi = r[5] * xs[4] + r[10] * xs[5] + r[15] * xs[6];
        y[i] = r[0] * xs[3] + lo + hi;
    }
    for i in n - BAND..n {
        y[i] = band_row(a, x, i);
    }
}

/// Row i of the banded product (general case, boundary rows).
fn band_row(a: &[f64], x: &[f64], i: usize) -> f64 {
    let n = x.len();
    let mut s = a[4 * i] * x[i];
    for d in 1..=BAND.min(i) {
        s += a[4 * i + d] * x[i - d];
    }
    for d in 1..=BAND {
        if i + d < n {
            s += a[4 * (i + d) + d] * x[i + d];
        }
    }
    s
}
