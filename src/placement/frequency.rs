//! The frequency evaluator of the sweep: natural frequencies of the arm and the
//! `max_freq` criterion.
//!
//! Columns `f1_hz … fm_hz` (the m lowest natural frequencies of the study's arm with the
//! candidate layout and boundary of the study), then `max_freq`:
//!
//! ```text
//! max_freq = Σ_k w_k f_k / f_k⁰,   k = 1 … m
//! ```
//!
//! with f_k⁰ the frequencies of the bare beam (no pairs) by the same method and
//! equal weights `w_k = 1/m` by default, so the bare beam scores 1.
//!
//! Two methods ([`FrequencySolver`]): the exact stepped-beam frequencies of the transfer
//! solver ([`crate::fe::TransferSolver`]: certified mode count, Newton from the
//! worker's previous candidates; the default), or the FE model with the study's mesh
//! (`mesh.elements`, the cross-check). Sweep neighbours differ by one grid step; the
//! exact method warm-starts ([`Evaluator::warm_starts`]), so the sweep driver evaluates
//! it in chains of [`crate::placement::CHAIN`] ranks, each started by
//! [`Evaluator::restart`] (a cold solve, independent of the start): a row is then a
//! function of its rank alone, whatever the thread count, shards or resumption. Outside
//! a sweep (a fresh workspace per call, as the optimisers use it) every solve is cold.
//!
//! Mode shapes for the MAC are the deflections w(x) of the mass-normalised modes at
//! `x_j = (j + ½) L / n_s`, j = 0 … n_s − 1 (n_s = 20 by default), from the same method.

use super::evaluator::Evaluator;
use crate::error::{Error, Param, Result};
use crate::fe::ModalSolver;
use crate::model::{Arm, Boundary, Layout, Study};

/// How [`FrequencyEvaluator`] computes the frequencies and shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrequencySolver {
    /// Exact stepped-beam solution by the transfer solver ([`crate::fe::TransferSolver`]);
    /// the default: along a sweep it is several times faster than the FE model and
    /// exact (the FE model's discretisation error at 100 elements is ~1e-8 relative on
    /// the first two modes).
    #[default]
    Exact,
    /// The FE model with the study's `mesh.elements` ([`ModalSolver`]), the cross-check.
    Fe,
}

/// Natural frequencies and `max_freq` of a layout (see the module docs).
#[derive(Debug, Clone)]
pub struct FrequencyEvaluator {
    arm: Arm,
    boundary: Boundary,
    elements: usize,
    method: FrequencySolver,
    bare_hz: Vec<f64>,
    weights: Option<Vec<f64>>,
    shape_x: Vec<f64>,
}

impl FrequencyEvaluator {
    /// The `modes` lowest frequencies of the study's arm (boundary of the study; exact
    /// method, see [`FrequencyEvaluator::with_solver`]), with the `max_freq` column at equal
    /// weights. Computes the bare-beam f_k⁰.
    pub fn new(study: &Study, modes: usize) -> Result<Self> {
        if modes == 0 {
            return Err(Error::invalid("modes.count", "at least one mode is needed"));
        }
        let l = study.arm.beam.length;
        let n_s = 20;
        let mut e = FrequencyEvaluator {
            arm: study.arm,
            boundary: study.mesh.boundary,
            elements: study.mesh.elements,
            method: FrequencySolver::default(),
            bare_hz: vec![0.0; modes],
            weights: Some(vec![1.0 / modes as f64; modes]),
            shape_x: (0..n_s)
                .map(|j| (j as f64 + 0.5) * l / n_s as f64)
                .collect(),
        };
        e.compute_bare()?;
        Ok(e)
    }

    /// The frequency method (recomputes the bare-beam f_k⁰ with it). Defaults to
    /// [`FrequencySolver::Exact`].
    ///
    /// Errors: the FE bare-beam solve fails (bad `mesh.elements`, more modes than the mesh
    /// has), or the exact search fails.
    pub fn with_solver(mut self, method: FrequencySolver) -> Result<Self> {
        self.method = method;
        self.compute_bare()?;
        Ok(self)
    }

    /// The frequency method in use.
    pub fn solver(&self) -> FrequencySolver {
        self.method
    }

    fn compute_bare(&mut self) -> Result<()> {
        let bare = Layout::bare();
        let mut solver = ModalSolver::new();
        match self.method {
            FrequencySolver::Fe => solver.frequencies(
                &self.arm,
                &bare,
                self.boundary,
                self.elements,
                &mut self.bare_hz,
            ),
            FrequencySolver::Exact => {
                solver
                    .transfer()
                    .frequencies(&self.arm, &bare, self.boundary, &mut self.bare_hz)
            }
        }
    }

    /// Weights w_k of `max_freq` (m values, ≥ 0, not all 0), or `None` to drop the
    /// column. Defaults to equal weights 1/m.
    pub fn with_max_freq(mut self, weights: Option<Vec<f64>>) -> Result<Self> {
        if let Some(w) = &weights {
            if w.len() != self.bare_hz.len()
                || w.iter().any(|v| !(v.is_finite() && *v >= 0.0))
                || w.iter().sum::<f64>() <= 0.0
            {
                return Err(Error::param(
                    Param::Weights,
                    format!(
                        "need {} finite weights ≥ 0, not all zero; got {w:?}",
                        self.bare_hz.len()
                    ),
                ));
            }
        }
        self.weights = weights;
        Ok(self)
    }

    /// Number of shape sample points for the MAC (≥ 2). Defaults to 20.
    pub fn with_shape_points(mut self, points: usize) -> Result<Self> {
        if points < 2 {
            return Err(Error::param(Param::MacPoints, "need at least 2 points"));
        }
        let l = self.arm.beam.length;
        self.shape_x = (0..points)
            .map(|j| (j as f64 + 0.5) * l / points as f64)
            .collect();
        Ok(self)
    }

    /// Bare-beam frequencies f_k⁰ (Hz).
    pub fn bare_frequencies(&self) -> &[f64] {
        &self.bare_hz
    }

    /// Number of value columns, `columns().len()` without building the names (called
    /// once per evaluated layout).
    pub fn column_count(&self) -> usize {
        self.bare_hz.len() + usize::from(self.weights.is_some())
    }
}

impl Evaluator for FrequencyEvaluator {
    type Workspace = ModalSolver;

    fn workspace(&self) -> ModalSolver {
        ModalSolver::new()
    }

    fn warm_starts(&self) -> bool {
        self.method == FrequencySolver::Exact
    }

    fn restart(&self, ws: &mut ModalSolver) {
        ws.transfer().reset();
    }

    fn columns(&self) -> Vec<String> {
        let mut c: Vec<String> = (1..=self.bare_hz.len())
            .map(|k| format!("f{k}_hz"))
            .collect();
        if self.weights.is_some() {
            c.push("max_freq".into());
        }
        c
    }

    fn baseline(&self) -> Vec<Option<f64>> {
        let mut b: Vec<Option<f64>> = self.bare_hz.iter().copied().map(Some).collect();
        if let Some(w) = &self.weights {
            b.push(Some(w.iter().sum()));
        }
        b
    }

    fn shape_modes(&self) -> usize {
        self.bare_hz.len()
    }

    fn shape_points(&self) -> usize {
        self.shape_x.len()
    }

    fn evaluate(
        &self,
        solver: &mut ModalSolver,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        let m = self.bare_hz.len();
        let (f, rest) = values.split_at_mut(m);
        match (self.method, shapes.is_empty()) {
            (FrequencySolver::Fe, true) => {
                solver.frequencies(&self.arm, layout, self.boundary, self.elements, f)?;
            }
            (FrequencySolver::Fe, false) => solver.frequencies_and_shapes(
                &self.arm,
                layout,
                self.boundary,
                self.elements,
                &self.shape_x,
                f,
                shapes,
            )?,
            (FrequencySolver::Exact, true) => {
                solver
                    .transfer()
                    .frequencies(&self.arm, layout, self.boundary, f)?;
            }
            (FrequencySolver::Exact, false) => solver.transfer().frequencies_and_shapes(
                &self.arm,
                layout,
                self.boundary,
                &self.shape_x,
                f,
                shapes,
            )?,
        }
        if let Some(w) = &self.weights {
            rest[0] = f
                .iter()
                .zip(&self.bare_hz)
                .zip(w)
                .map(|((fk, f0), wk)| wk * fk / f0)
                .sum();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_count_works() {
        // The count without names equals the named columns, with and without max_freq.
        let study = Study::default();
        let e = FrequencyEvaluator::new(&study, 3).unwrap();
        assert_eq!(e.column_count(), e.columns().len());
        assert_eq!(e.column_count(), 4);
        let e = e.with_max_freq(None).unwrap();
        assert_eq!(e.column_count(), e.columns().len());
        assert_eq!(e.column_count(), 3);
    }
}
