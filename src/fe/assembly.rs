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
    pub(crate) m_tt: f64,
    pub(crate) m_tw: Vec<f64>,
}

impl Assembled {
    /// Assembles K, M for `mesh` (allocating).
    pub fn new(arm: &Arm, mesh: &Mesh, boundary: Boundary) -> Self {
        let mut a = Assembled::default();
        a.assemble(arm, mesh, boundary);
        a
    }

    /// Total number of DOFs (including θ for the hub boundary).
    pub fn dim(&self) -> usize {
        self.nb + usize::from(self.hub)
    }

    /// Re-assembles in place, reusing capacity.
    pub(crate) fn assemble(&mut self, arm: &Arm, mesh: &Mesh, boundary: Boundary) {
        let n = mesh.elements();
        let nb = 2 * n;
        self.nb = nb;
        self.hub = boundary == Boundary::Hub;
        self.kb.clear();
        self.kb.resize(4 * nb, 0.0);
        self.mb.clear();
        self.mb.resize(4 * nb, 0.0);
        self.m_tw.clear();
        self.m_tw.resize(nb, 0.0);
        let r = arm.hub.radius;
        let mut m_tt = arm.hub.inertia;
        for e in 0..n {
            let (xa, xb) = (mesh.nodes[e], mesh.nodes[e + 1]);
            let l = xb - xa;
            let s = mesh.sections[e];
            let ke = element::stiffness(s, l);
            let me = element::mass(s, l);
            let (ce, jj) = element::hub_coupling(s, l, r + xa);
            m_tt += jj;
            // Global index of local DOF a (None when clamped at node 0).
            let g = |a: usize| -> Option<usize> { (2 * e + a).checked_sub(2) };
            for a in 0..4 {
                let Some(ga) = g(a) else { continue };
                self.m_tw[ga] += ce[a];
                for b in 0..4 {
                    let Some(gb) = g(b) else { continue };
                    if gb <= ga && ga - gb <= BAND {
                        self.kb[4 * ga + (ga - gb)] += ke[a][b];
                        self.mb[4 * ga + (ga - gb)] += me[a][b];
                    }
                }
            }
        }
        let (ml, jl, l) = (arm.tip.mass, arm.tip.rotary_inertia, arm.beam.length);
        self.mb[4 * (nb - 2)] += ml;
        self.mb[4 * (nb - 1)] += jl;
        self.m_tw[nb - 2] += ml * (r + l);
        self.m_tw[nb - 1] += jl;
        self.m_tt = m_tt + ml * (r + l) * (r + l) + jl;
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

/// `y = A x` for symmetric banded `A` (lower storage, half-bandwidth 3).
pub(crate) fn band_mul(a: &[f64], x: &[f64], y: &mut [f64]) {
    let n = x.len();
    assert!(
        a.len() == 4 * n && y.len() == n,
        "band_mul dimension mismatch"
    );
    for i in 0..n {
        let mut s = a[4 * i] * x[i];
        for d in 1..=BAND.min(i) {
            s += a[4 * i + d] * x[i - d];
        }
        for d in 1..=BAND {
            if i + d < n {
                s += a[4 * (i + d) + d] * x[i + d];
            }
        }
        y[i] = s;
    }
}
