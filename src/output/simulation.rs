//! The data of a `simulate` run (the runs, the design, the strain shapes): filled by
//! `workflow`'s simulate stage, written to files there and drawn by `plot`, so the types
//! live here, below both.

use nalgebra::{DMatrix, DVector};

use crate::control::CompositeDesign;
use crate::model::{ControllerKind, LqrKind};
use crate::sim::{Metrics, ObserverRun, TimeHistory, Validity};

/// One recorded closed-loop run.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// The controller.
    pub controller: ControllerKind,
    /// Metrics of the run (docs/simulation.md#metrics).
    pub metrics: Metrics,
    /// Decimated time history.
    pub history: TimeHistory,
    /// The observer of an output-feedback run.
    pub observer: Option<ObserverRun>,
    /// Physical validity of the run (`simulation.json` `validity`).
    pub validity: Validity,
}

/// Everything `simulate` writes and prints.
#[derive(Debug, Clone)]
pub struct SimulationReport {
    /// Study name.
    pub study: String,
    /// Pair starts a_i (m).
    pub placement: Vec<f64>,
    /// Pair length L_p (m).
    pub pair_length: f64,
    /// Beam length L (m).
    pub beam_length: f64,
    /// Plant modes N (simulated).
    pub plant_modes: usize,
    /// Controller modes n.
    pub controller_modes: usize,
    /// ε = 1/ω_1 (s) of the controller model.
    pub epsilon: f64,
    /// κ (N m/V).
    pub kappa: f64,
    /// `g_q` of the plant (N × p).
    pub g_q: DMatrix<f64>,
    /// `g_θ` (p).
    pub g_theta: DVector<f64>,
    /// Continuous design model A (Â of docs/model.md#fast-subsystem unless the coupled design is used).
    pub a_f: DMatrix<f64>,
    /// Continuous design input matrix B (inputs `[τ_f, U_f]`).
    pub b_f: DMatrix<f64>,
    /// The fast design (when the main or the comparison run is composite).
    pub design: Option<CompositeDesign>,
    /// Riccati equation of the fast design.
    pub lqr: LqrKind,
    /// Weight preset of the fast design (`paper` | `bryson`).
    pub preset: &'static str,
    /// Model of the fast design (`decoupled` | `coupled`).
    pub fast_design: &'static str,
    /// Control rate (Hz).
    pub control_rate_hz: f64,
    /// Separation ratio λ ε.
    pub separation_ratio: f64,
    /// Torque limit (N m) and voltage limit (V), for the plot.
    pub limits: (f64, f64),
    /// Move time t_e (s).
    pub t_end: f64,
    /// The hub locks at t_e (braked stop).
    pub brake: bool,
    /// Warnings (design, loop health).
    pub warnings: Vec<String>,
    /// Recorded rows between two rows of the CSV files.
    pub csv_every: usize,
    /// The run.
    pub main: SimRun,
    /// The comparison run (`--compare`).
    pub compare: Option<SimRun>,
    /// x grid of the strain map (m).
    pub strain_x: Vec<f64>,
    /// `(h_b/2) φ_k''(x)` per plant mode on `strain_x` (strain per unit modal coordinate).
    pub strain_shapes: Vec<Vec<f64>>,
}
