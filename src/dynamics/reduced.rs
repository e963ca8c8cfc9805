//! The reduced rigid–flexible model of docs/model.md#reduced-rigid-flexible-model as plain data.
//!
//! With the first n clamped modes φ_k of the patched beam as assumed modes,
//! `w(x,t) = Σ φ_k(x) q_k(t)`, the equations of motion are
//!
//! ```text
//! [ J_0 + qᵀq   m_θq ] [θ'']   [ 2 θ' qᵀ q'              ]   [ τ + g_θ U ]
//! [ m_θqᵀ       I    ] [q'' ] + [ −θ'² q + D q' + K q     ] = [ g_q U     ]
//! ```
//!
//! with `M_qq = I` (mass-normalised modes), `K = diag(ω_k²)`, `D = diag(2 ζ_k ω_k)`.

use nalgebra::{DMatrix, DVector};

/// Data of the reduced model (docs/model.md#assumed-modes). Vectors indexed by mode k have length n, by pair i
/// length p.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedModel {
    /// Rigid inertia `J_0 = M_θθ` about the hub axis (kg m²), hub, beam, patches and tip.
    pub j0: f64,
    /// Coupling `m_θq = M_θw Φ` (n) (kg m per unit modal coordinate).
    pub m_theta_q: DVector<f64>,
    /// Clamped natural frequencies ω_k (rad/s), ascending (n).
    pub omega: DVector<f64>,
    /// Modal damping ratios ζ_k (n).
    pub zeta: DVector<f64>,
    /// Modal input of the pairs `g_q[k,i] = κ (φ_k'(a_i + L_p) − φ_k'(a_i))` (n × p).
    pub g_q: DMatrix<f64>,
    /// Input of the pairs on the hub equation `g_θ` (p): 0 (consistent) or κ (paper).
    pub g_theta: DVector<f64>,
    /// Bending moment per volt κ of one pair (N m/V).
    pub kappa: f64,
    /// Tip deflection of each mode φ_k(L) (m per unit modal coordinate) (n).
    pub phi_tip: DVector<f64>,
    /// Distance from the hub axis to the tip, r + L (m).
    pub tip_radius: f64,
    /// Half the beam thickness h_b/2 (m): surface strain ε(x) = (h_b/2) φ''(x) q.
    pub half_thickness: f64,
}

impl ReducedModel {
    /// Number of modes n.
    pub fn modes(&self) -> usize {
        self.omega.len()
    }

    /// Number of pairs p.
    pub fn pairs(&self) -> usize {
        self.g_theta.len()
    }

    /// Asserts that the array sizes agree (a mismatch is a bug).
    #[track_caller]
    pub fn assert_consistent(&self) {
        let n = self.omega.len();
        let p = self.g_theta.len();
        assert_eq!(self.m_theta_q.len(), n, "m_theta_q length");
        assert_eq!(self.zeta.len(), n, "zeta length");
        assert_eq!(self.phi_tip.len(), n, "phi_tip length");
        assert_eq!(self.g_q.shape(), (n, p), "g_q shape");
    }

    /// The model restricted to its first `n` modes (the controller's model when the plant
    /// carries more modes).
    #[track_caller]
    pub fn truncated(&self, n: usize) -> ReducedModel {
        assert!(
            n <= self.modes(),
            "cannot truncate {} modes to {n}",
            self.modes()
        );
        ReducedModel {
            j0: self.j0,
            m_theta_q: self.m_theta_q.rows(0, n).into_owned(),
            omega: self.omega.rows(0, n).into_owned(),
            zeta: self.zeta.rows(0, n).into_owned(),
            g_q: self.g_q.rows(0, n).into_owned(),
            g_theta: self.g_theta.clone(),
            kappa: self.kappa,
            phi_tip: self.phi_tip.rows(0, n).into_owned(),
            tip_radius: self.tip_radius,
            half_thickness: self.half_thickness,
        }
    }

    /// A hand-made two-mode, two-pair model with plausible numbers for the reference arm,
    /// for tests and examples: J_0 = 0.0101 kg m², m_θq = [0.0975, −0.012],
    /// ω = [42, 280] rad/s (f_1 ≈ 6.7 Hz, f_2 ≈ 45 Hz), ζ = 0, g_θ = 0, κ = 2.5e-4 N m/V,
    /// φ(L) = [3.5, −3.0], r + L = 0.4175 m, h_b/2 = 1.35 mm. `J_0 − |m_θq|² > 0` is small,
    /// as in the real arm. Not derived from a beam (the workflow's `plant_model` builds the model of a study).
    ///
    /// # Examples
    /// ```
    /// # use sfm_place::dynamics::ReducedModel;
    /// let m = ReducedModel::hand_made();
    /// assert_eq!((m.modes(), m.pairs()), (2, 2));
    /// assert!(m.validate().is_ok());
    /// ```
    pub fn hand_made() -> ReducedModel {
        ReducedModel {
            j0: 0.0101,
            m_theta_q: DVector::from_vec(vec![0.0975, -0.012]),
            omega: DVector::from_vec(vec![42.0, 280.0]),
            zeta: DVector::from_vec(vec![0.0, 0.0]),
            g_q: DMatrix::from_row_slice(2, 2, &[2.0e-4, 1.0e-4, -5.0e-4, 3.0e-4]),
            g_theta: DVector::from_vec(vec![0.0, 0.0]),
            kappa: 2.5e-4,
            phi_tip: DVector::from_vec(vec![3.5, -3.0]),
            tip_radius: 0.4175,
            half_thickness: 0.00135,
        }
    }

    /// Mass matrix at rest `M(q = 0) = [[J_0, m_θq], [m_θqᵀ, I]]` ((n+1) × (n+1)).
    pub fn mass_at_rest(&self) -> DMatrix<f64> {
        let n = self.modes();
        let mut m = DMatrix::identity(n + 1, n + 1);
        m[(0, 0)] = self.j0;
        for k in 0..n {
            m[(0, k + 1)] = self.m_theta_q[k];
            m[(k + 1, 0)] = self.m_theta_q[k];
        }
        m
    }
}
