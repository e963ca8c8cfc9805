//! Evaluator decorators of the study: progress counting, and the damped controllability
//! column added to an undamped study's two-pair sweep.

use super::StudyProgress;
use crate::error::Result;
use crate::model::{Layout, Study};
use crate::placement::{CriteriaEvaluator, CriteriaWorkspace, Criterion, Evaluator};

/// Counts evaluations for a [`StudyProgress`] around another evaluator.
pub(crate) struct Counted<'a, E> {
    pub(crate) inner: &'a E,
    pub(crate) progress: &'a dyn StudyProgress,
}

impl<E: Evaluator> Evaluator for Counted<'_, E> {
    type Workspace = E::Workspace;

    fn workspace(&self) -> E::Workspace {
        self.inner.workspace()
    }
    fn columns(&self) -> Vec<String> {
        self.inner.columns()
    }
    fn baseline(&self) -> Vec<Option<f64>> {
        self.inner.baseline()
    }
    fn shape_modes(&self) -> usize {
        self.inner.shape_modes()
    }
    fn shape_points(&self) -> usize {
        self.inner.shape_points()
    }
    fn note(&self, ws: &mut E::Workspace) -> Option<String> {
        self.inner.note(ws)
    }
    fn warm_starts(&self) -> bool {
        self.inner.warm_starts()
    }
    fn restart(&self, ws: &mut E::Workspace) {
        self.inner.restart(ws)
    }
    fn evaluate(
        &self,
        ws: &mut E::Workspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        let r = self.inner.evaluate(ws, layout, values, shapes);
        self.progress.advance(1);
        r
    }
    fn lanes(&self) -> usize {
        self.inner.lanes()
    }
    fn evaluate_many(
        &self,
        ws: &mut E::Workspace,
        layouts: &[Layout],
        values: &mut [f64],
        shapes: &mut [f64],
        out: &mut [Result<Option<String>>],
    ) {
        self.inner.evaluate_many(ws, layouts, values, shapes, out);
        self.progress.advance(layouts.len() as u64);
    }
}

/// Frequencies, `max_freq` and the closed-loop criteria of the study, plus the
/// controllability index of the study damped to ζ_c (one extra column).
pub(super) struct WithControllability {
    pub(super) main: CriteriaEvaluator,
    pub(super) damped: CriteriaEvaluator,
}

impl Evaluator for WithControllability {
    type Workspace = CriteriaWorkspace;

    fn workspace(&self) -> CriteriaWorkspace {
        self.main.workspace()
    }
    fn columns(&self) -> Vec<String> {
        let mut c = self.main.columns();
        c.push(Criterion::Controllability.column().to_string());
        c
    }
    fn baseline(&self) -> Vec<Option<f64>> {
        let mut b = self.main.baseline();
        b.push(None);
        b
    }
    fn shape_modes(&self) -> usize {
        self.main.shape_modes()
    }
    fn shape_points(&self) -> usize {
        self.main.shape_points()
    }
    fn note(&self, ws: &mut CriteriaWorkspace) -> Option<String> {
        self.main.note(ws)
    }
    fn warm_starts(&self) -> bool {
        self.main.warm_starts()
    }
    fn restart(&self, ws: &mut CriteriaWorkspace) {
        self.main.restart(ws)
    }
    fn evaluate(
        &self,
        ws: &mut CriteriaWorkspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        let n = values.len() - 1;
        let c = self.damped.controllability(&mut ws.solver, layout)?;
        values[n] = c;
        self.main.evaluate(ws, layout, &mut values[..n], shapes)
    }
}

/// The study with every mode damped to ζ (for the controllability criterion).
pub(crate) fn damped(study: &Study, zeta: f64) -> Study {
    Study {
        damping_ratio: zeta,
        ..study.clone()
    }
}
