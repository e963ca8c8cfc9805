//! Evaluator decorators of the study: progress counting, and the damped controllability
//! column added to an undamped study's two-pair sweep.

use super::StudyProgress;
use crate::error::Result;
use crate::fe::ModalSolver;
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
    fn seed(
        &self,
        ws: &mut E::Workspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        let r = self.inner.seed(ws, layout, values, shapes);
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
    fn seed(
        &self,
        ws: &mut CriteriaWorkspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        let n = values.len() - 1;
        values[n] = self.damped.controllability(&mut ws.solver, layout)?;
        self.main.seed(ws, layout, &mut values[..n], shapes)
    }
    fn lanes(&self) -> usize {
        self.main.lanes()
    }
    fn evaluate_many(
        &self,
        ws: &mut CriteriaWorkspace,
        layouts: &[Layout],
        values: &mut [f64],
        shapes: &mut [f64],
        out: &mut [Result<Option<String>>],
    ) {
        let damped = |solver: &mut ModalSolver, layout: &Layout, last: &mut [f64]| {
            last[0] = self.damped.controllability(solver, layout)?;
            Ok(())
        };
        self.main
            .evaluate_many_with(ws, layouts, values, shapes, out, 1, &damped);
    }
}

/// The study with every mode damped to ζ (for the controllability criterion).
pub(crate) fn damped(study: &Study, zeta: f64) -> Study {
    Study {
        damping_ratio: zeta,
        ..study.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ControllerKind;

    /// The study's two-pair evaluator (damped controllability column) through
    /// `evaluate_many` equals `evaluate` + `note` one after another: a group with a pair past
    /// the beam's end (its row fails) and closed loops that fail (a rate gain far too high
    /// for some layouts).
    #[test]
    fn with_controllability_many_is_one_by_one_works() {
        let mut study = Study::default();
        study.control.pzt.rate_gain = 1e4;
        let criteria = [Criterion::MaxFreq, Criterion::ResidualVibration];
        let kind = ControllerKind::SmcPzt;
        let e = WithControllability {
            main: CriteriaEvaluator::new(&study, 2, &criteria, kind).unwrap(),
            damped: CriteriaEvaluator::new(
                &damped(&study, 0.01),
                2,
                &[Criterion::Controllability],
                kind,
            )
            .unwrap(),
        };
        assert_eq!(e.lanes(), crate::sim::LOCKSTEP_LANES);
        let layouts: Vec<Layout> = [[0.0, 0.1], [0.05, 0.39], [0.1, 0.3], [0.2, 0.32]]
            .iter()
            .map(|a| Layout::new(a.to_vec()))
            .collect();
        let next = Layout::new(vec![0.12, 0.3]);
        let want = crate::placement::assert_many_is_one_by_one(&e, &layouts, &next);
        assert!(want[1].is_err(), "{want:?}");
        assert!(want.iter().any(|w| matches!(w, Ok(Some(_)))), "{want:?}");
        assert!(want.iter().any(|w| matches!(w, Ok(None))), "{want:?}");
    }
}
