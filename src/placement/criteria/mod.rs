//! Placement criteria (docs/simulation.md#placement-criteria) as functions of a candidate
//! layout, one file per criterion, collected in one registry.
//!
//! Each file (`max_freq.rs`, `controllability.rs`, `vibration_energy.rs`,
//! `residual_vibration.rs`) holds its criterion's [`Descriptor`] (command-line name,
//! result column, sense, what it needs computed) and its computation. One line of the
//! `criteria!` list in this file registers it: the line generates the `mod`, the
//! [`Criterion`] variant and the [`REGISTRY`] entry, in the column order of a sweep.
//! Names, columns, senses and the closed-loop property are read from the registry only
//! ([`Criterion::descriptor`]).
//!
//! Loop health ([`check_loop`]): a closed-loop candidate whose linearised sampled loop is
//! unstable is not ranked: its evaluation is an error ("sampled closed loop unstable",
//! with the radii), recorded in the sweep's `status` column (its values left empty, so
//! `sweep.json`'s `best` never picks it) and treated as +∞ by the optimisers. Unstable
//! means a spectral radius ≥ 1 before the stop (the hub loop is closed, so a healthy loop
//! is strictly inside the unit circle), or > 1 + [`MARGINAL_RADIUS_TOL`] after a braked
//! stop: after the lock the arm is the plant's own modes plus whatever the pairs do, and a
//! mode that no pair acts on (always, under `smc`, with ζ = 0) is undamped, radius 1 up to
//! round-off and RK4's tiny dissipation. Such a marginal loop does not grow: its J_res is
//! the energy left at the lock times the remaining time, a real value, not luck. A radius
//! even slightly above that (a gain that pumps energy into a mode the pair hardly reaches)
//! is a real instability and is rejected.
//! Every valid closed-loop row carries its radii in the extra columns `loop_radius`
//! (before the stop) and, when the study brakes, `loop_radius_after_stop`.
//!
//! [`CriteriaEvaluator`] is the sweep's [`Evaluator`]; [`CriteriaEvaluator::value`] is the
//! optimisers' objective.

use super::evaluator::{lane_strides, Evaluator, Sense};
use super::frequency::{FrequencyEvaluator, FrequencySolver};
use crate::error::{Error, Param, Result};
use crate::fe::ModalSolver;
use crate::model::{ControllerKind, Layout, Study};
use crate::sim::{
    evaluate_checked, evaluate_checked_many, EvalWorkspace, Metrics, Validity, LOCKSTEP_LANES,
};

/// What a criterion needs computed.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Kind {
    /// The frequency columns (the criterion is computed with them).
    Frequencies,
    /// The controllability Gramian of the clamped modal model.
    Gramian,
    /// A closed-loop run; the value is read from its metrics.
    ClosedLoop(fn(&Metrics) -> f64),
}

/// A criterion's entry in the registry.
#[derive(Debug, Clone, Copy)]
pub struct Descriptor {
    /// The criterion.
    pub criterion: Criterion,
    /// Command-line name (`max-freq`).
    pub name: &'static str,
    /// Result column (`max_freq`).
    pub column: &'static str,
    /// Whether larger or smaller is better.
    pub sense: Sense,
    /// One-line description (the command line's help).
    pub help: &'static str,
    /// Axis label of the criterion's value in plots.
    pub value_label: &'static str,
    kind: Kind,
}

/// Declares the criteria once, in the column order of a sweep: `module => Variant: "doc"`
/// generates the file's `mod module;`, the [`Criterion`] variant `Variant` (with that doc)
/// and its entry `&module::DESCRIPTOR` in [`REGISTRY`].
macro_rules! criteria {
    ($($module:ident => $variant:ident: $doc:literal),+ $(,)?) => {
        $(mod $module;)+

        /// A placement criterion (docs/simulation.md#placement-criteria); its properties
        /// are in its [`Descriptor`].
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Criterion {
            $(#[doc = $doc] $variant,)+
        }

        /// Every criterion, in the column order of a sweep.
        pub const REGISTRY: [&Descriptor; [$(stringify!($variant)),+].len()] =
            [$(&$module::DESCRIPTOR),+];
    };
}

// The one list to extend: one line per criterion.
criteria! {
    max_freq => MaxFreq: "Weighted, normalised frequencies (maximise).",
    controllability => Controllability: "Hac–Liu controllability index (maximise; needs damping).",
    vibration_energy => VibrationEnergy: "Closed-loop vibration energy J_vib (minimise).",
    residual_vibration => ResidualVibration: "Closed-loop residual vibration energy J_res after the move (minimise).",
}

impl Criterion {
    /// Every criterion, in the column order of a sweep (from [`REGISTRY`]).
    pub const ALL: [Criterion; REGISTRY.len()] = {
        let mut all = [Criterion::MaxFreq; REGISTRY.len()];
        let mut i = 0;
        while i < REGISTRY.len() {
            all[i] = REGISTRY[i].criterion;
            i += 1;
        }
        all
    };

    /// The registry entry of this criterion.
    pub fn descriptor(self) -> &'static Descriptor {
        REGISTRY
            .iter()
            .copied()
            .find(|d| d.criterion == self)
            .unwrap_or_else(|| panic!("criterion {self:?} is not in the registry"))
    }

    /// The command-line name (`max-freq`, `controllability`, `vibration-energy`,
    /// `residual-vibration`).
    pub fn name(self) -> &'static str {
        self.descriptor().name
    }

    /// The result column (`max_freq`, `controllability`, `j_vib`, `j_res`).
    pub fn column(self) -> &'static str {
        self.descriptor().column
    }

    /// Whether larger or smaller is better.
    pub fn sense(self) -> Sense {
        self.descriptor().sense
    }

    /// Axis label of the criterion's value in plots.
    pub fn value_label(self) -> &'static str {
        self.descriptor().value_label
    }

    /// True for the criteria that need a closed-loop simulation.
    pub fn is_closed_loop(self) -> bool {
        matches!(self.descriptor().kind, Kind::ClosedLoop(_))
    }

    /// The criterion whose result column is `column`, if any.
    pub fn from_column(column: &str) -> Option<Criterion> {
        REGISTRY
            .iter()
            .find(|d| d.column == column)
            .map(|d| d.criterion)
    }
}

impl std::fmt::Display for Criterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Criterion {
    type Err = Error;

    /// Parses a command-line name or a column name.
    fn from_str(s: &str) -> Result<Self> {
        REGISTRY
            .iter()
            .find(|d| d.name == s || d.column == s)
            .map(|d| d.criterion)
            .ok_or_else(|| {
                let names: Vec<&str> = REGISTRY.iter().map(|d| d.name).collect();
                Error::param(
                    Param::Criteria,
                    format!(
                        "unknown criterion `{s}`; expected one of {}",
                        names.join(", ")
                    ),
                )
            })
    }
}

/// Per-thread buffers of [`CriteriaEvaluator`].
#[derive(Debug, Clone, Default)]
pub struct CriteriaWorkspace {
    /// Modal solver of the frequency columns.
    pub solver: ModalSolver,
    /// FE solver and simulator of the closed-loop and controllability criteria.
    pub eval: EvalWorkspace,
    /// Status of the last row when it is kept but not `ok` (closed loop failed, invalid).
    pub note: Option<String>,
}

/// Status prefix of a row whose closed-loop evaluation failed (its frequency,
/// `max_freq` and controllability columns are kept, the closed-loop columns are empty).
pub const CLOSED_LOOP_FAILED_PREFIX: &str = "closed loop failed: ";

/// Status prefix of a row whose closed-loop run is outside the physical limits (its
/// numbers are kept but never ranked as best).
pub const INVALID_PREFIX: &str = "invalid: ";

/// Frequencies plus any set of criteria of a layout (see the module docs).
#[derive(Debug, Clone)]
pub struct CriteriaEvaluator {
    study: Study,
    freq: FrequencyEvaluator,
    modes: usize,
    criteria: Vec<Criterion>,
    controller: ControllerKind,
    gramian: Option<ModalGramianSetup>,
}

/// The Gramian's damping ratios, checked once.
#[derive(Debug, Clone)]
struct ModalGramianSetup {
    zeta: Vec<f64>,
}

impl CriteriaEvaluator {
    /// The method of the frequency columns (see [`FrequencyEvaluator::with_solver`]).
    /// Defaults to [`FrequencySolver::Exact`].
    ///
    /// Errors: as [`FrequencyEvaluator::with_solver`].
    pub fn with_frequency_solver(mut self, method: FrequencySolver) -> Result<Self> {
        self.freq = self.freq.with_solver(method)?;
        Ok(self)
    }

    /// Frequencies of the `modes` lowest modes of `study`'s arm and the `criteria` (each
    /// once, in the given order), closed-loop ones with `controller`.
    ///
    /// Errors (bad input): no mode; `controllability` with ζ = 0 (key `damping.ratio`).
    /// The frequency columns follow `mesh.boundary`; the reduced model of the closed-loop
    /// and controllability criteria is always built on the clamped modes (docs/model.md#assumed-modes).
    pub fn new(
        study: &Study,
        modes: usize,
        criteria: &[Criterion],
        controller: ControllerKind,
    ) -> Result<Self> {
        let mut unique: Vec<Criterion> = Vec::new();
        for &c in criteria {
            if !unique.contains(&c) {
                unique.push(c);
            }
        }
        let needs = |kind: fn(&Kind) -> bool| unique.iter().any(|c| kind(&c.descriptor().kind));
        let with_max_freq = needs(|k| matches!(k, Kind::Frequencies));
        let freq = FrequencyEvaluator::new(study, modes)?.with_max_freq(if with_max_freq {
            Some(max_freq::equal_weights(modes))
        } else {
            None
        })?;
        let gramian = if needs(|k| matches!(k, Kind::Gramian)) {
            Some(ModalGramianSetup {
                zeta: controllability::damping(study)?,
            })
        } else {
            None
        };
        Ok(CriteriaEvaluator {
            study: study.clone(),
            freq,
            modes,
            criteria: unique,
            controller,
            gramian,
        })
    }

    /// Weights of `max_freq` (m values ≥ 0, not all 0). Defaults to equal weights.
    pub fn with_weights(mut self, weights: Vec<f64>) -> Result<Self> {
        if self.criteria.contains(&Criterion::MaxFreq) {
            self.freq = self.freq.with_max_freq(Some(weights))?;
        }
        Ok(self)
    }

    /// The criteria evaluated, in column order.
    pub fn criteria(&self) -> &[Criterion] {
        &self.criteria
    }

    /// The controller of the closed-loop criteria.
    pub fn controller(&self) -> ControllerKind {
        self.controller
    }

    /// Bare-beam frequencies f_k⁰ (Hz).
    pub fn bare_frequencies(&self) -> &[f64] {
        self.freq.bare_frequencies()
    }

    fn closed_loop(&self) -> bool {
        self.criteria.iter().any(|c| c.is_closed_loop())
    }

    /// The closed-loop metrics of `layout` with this evaluator's controller, or an error
    /// when the sampled loop is unstable (see the module docs) or the run is physically
    /// invalid (`invalid: …`, see `sim::Validity`): such a layout is never ranked.
    pub fn metrics(&self, ws: &mut EvalWorkspace, layout: &Layout) -> Result<Metrics> {
        let (m, v) = self.checked_metrics(ws, layout)?;
        if !v.valid {
            return Err(Error::Numerical(format!("{INVALID_PREFIX}{}", v.summary())));
        }
        Ok(m)
    }

    /// The closed-loop metrics of `layout` and the run's physical validity, or an error
    /// when the run fails or its sampled loop is unstable.
    pub fn checked_metrics(
        &self,
        ws: &mut EvalWorkspace,
        layout: &Layout,
    ) -> Result<(Metrics, Validity)> {
        evaluate_checked(&self.study, layout, self.controller, ws).and_then(loop_checked)
    }

    /// [`CriteriaEvaluator::checked_metrics`] of every layout of `layouts` (at most
    /// [`LOCKSTEP_LANES`]) through one [`evaluate_checked_many`], in order: the results of
    /// the runs one after another with `ws`.
    pub fn checked_metrics_many(
        &self,
        ws: &mut EvalWorkspace,
        layouts: &[Layout],
    ) -> Vec<Result<(Metrics, Validity)>> {
        evaluate_checked_many(&self.study, layouts, self.controller, ws)
            .into_iter()
            .map(|r| r.and_then(loop_checked))
            .collect()
    }

    /// The part of a row before its closed-loop run: the frequency columns (and `shapes`)
    /// and the Gramian column, with `solver` (the frequencies' warm start).
    fn evaluate_open_loop(
        &self,
        solver: &mut ModalSolver,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        let nf = self.freq.column_count();
        self.freq
            .evaluate(solver, layout, &mut values[..nf], shapes)?;
        let mut col = nf;
        for crit in &self.criteria {
            match crit.descriptor().kind {
                Kind::Frequencies => continue,
                Kind::Gramian => values[col] = self.controllability(solver, layout)?,
                Kind::ClosedLoop(_) => {}
            }
            col += 1;
        }
        Ok(())
    }

    /// Fills the closed-loop columns and the radii of a row (a closed-loop criterion is
    /// requested) from its checked run and returns the row's note: a failed run leaves
    /// those columns NaN (`closed loop failed: …`, the other columns stay); an invalid one
    /// keeps its numbers (`invalid: …`).
    fn fill_closed_loop(
        &self,
        values: &mut [f64],
        run: Result<(Metrics, Validity)>,
    ) -> Option<String> {
        let nv = values.len();
        let (metrics, note) = match run {
            Ok((m, validity)) => {
                match m.loop_spectral_radius_after_stop {
                    Some(after) if self.study.simulation.brake => {
                        values[nv - 2] = m.loop_spectral_radius;
                        values[nv - 1] = after;
                    }
                    _ => values[nv - 1] = m.loop_spectral_radius,
                }
                let note =
                    (!validity.valid).then(|| format!("{INVALID_PREFIX}{}", validity.summary()));
                (Some(m), note)
            }
            Err(e) => {
                let radii = if self.study.simulation.brake { 2 } else { 1 };
                values[nv - radii..].fill(f64::NAN);
                (None, Some(format!("{CLOSED_LOOP_FAILED_PREFIX}{e}")))
            }
        };
        let mut col = self.freq.column_count();
        for crit in &self.criteria {
            match crit.descriptor().kind {
                Kind::Frequencies => continue,
                Kind::Gramian => {}
                Kind::ClosedLoop(read) => values[col] = metrics.as_ref().map_or(f64::NAN, read),
            }
            col += 1;
        }
        note
    }

    /// The Hac–Liu index of `layout` (errors as [`CriteriaEvaluator::new`]).
    pub fn controllability(&self, solver: &mut ModalSolver, layout: &Layout) -> Result<f64> {
        let setup = self
            .gramian
            .as_ref()
            .ok_or_else(|| Error::param(Param::Criteria, "controllability was not requested"))?;
        controllability::hac_liu(&self.study, &setup.zeta, solver, layout)
    }

    /// The value of one criterion at `layout` (a fresh workspace per call: the objective
    /// of the optimisers, `Fn(&Layout) -> Result<f64> + Sync`).
    pub fn value(&self, criterion: Criterion, layout: &Layout) -> Result<f64> {
        match criterion.descriptor().kind {
            Kind::Frequencies => {
                let freq = if self.criteria.contains(&criterion) {
                    self.freq.clone()
                } else {
                    self.freq
                        .clone()
                        .with_max_freq(Some(max_freq::equal_weights(self.modes)))?
                };
                let mut values = vec![0.0; self.modes + 1];
                freq.evaluate(&mut ModalSolver::new(), layout, &mut values, &mut [])?;
                Ok(values[self.modes])
            }
            Kind::Gramian => self.controllability(&mut ModalSolver::new(), layout),
            Kind::ClosedLoop(read) => Ok(read(&self.metrics(&mut EvalWorkspace::new(), layout)?)),
        }
    }
}

// The loop-health rule lives below placement (the `simulate` command uses it too).
pub use crate::sim::{check_loop, MARGINAL_RADIUS_TOL};

/// A checked run kept when its sampled loop is healthy ([`check_loop`]).
fn loop_checked((m, v): (Metrics, Validity)) -> Result<(Metrics, Validity)> {
    check_loop(&m)?;
    Ok((m, v))
}

impl Evaluator for CriteriaEvaluator {
    type Workspace = CriteriaWorkspace;

    fn workspace(&self) -> CriteriaWorkspace {
        CriteriaWorkspace::default()
    }

    fn columns(&self) -> Vec<String> {
        let mut c = self.freq.columns();
        for crit in &self.criteria {
            if !matches!(crit.descriptor().kind, Kind::Frequencies) {
                c.push(crit.column().to_string());
            }
        }
        if self.closed_loop() {
            c.push("loop_radius".to_string());
            if self.study.simulation.brake {
                c.push("loop_radius_after_stop".to_string());
            }
        }
        c
    }

    fn baseline(&self) -> Vec<Option<f64>> {
        let mut b = self.freq.baseline();
        b.resize(self.columns().len(), None);
        b
    }

    fn shape_modes(&self) -> usize {
        self.freq.shape_modes()
    }

    fn shape_points(&self) -> usize {
        self.freq.shape_points()
    }

    fn note(&self, ws: &mut CriteriaWorkspace) -> Option<String> {
        ws.note.take()
    }

    fn warm_starts(&self) -> bool {
        self.freq.warm_starts()
    }

    fn restart(&self, ws: &mut CriteriaWorkspace) {
        self.freq.restart(&mut ws.solver);
    }

    /// The open-loop part only: the warm start lives in the frequency solver and a
    /// failed closed loop is confined to its columns, so the closed loop is not needed.
    fn seed(
        &self,
        ws: &mut CriteriaWorkspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        ws.note = None;
        self.evaluate_open_loop(&mut ws.solver, layout, values, shapes)
    }

    fn evaluate(
        &self,
        ws: &mut CriteriaWorkspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        ws.note = None;
        self.evaluate_open_loop(&mut ws.solver, layout, values, shapes)?;
        if self.closed_loop() {
            let run = self.checked_metrics(&mut ws.eval, layout);
            ws.note = self.fill_closed_loop(values, run);
        }
        Ok(())
    }

    /// [`LOCKSTEP_LANES`] with a closed-loop criterion, else 1.
    fn lanes(&self) -> usize {
        if self.closed_loop() {
            LOCKSTEP_LANES
        } else {
            1
        }
    }

    /// The open-loop part of every candidate in order (the frequencies' warm start sees
    /// the same sequence as one-by-one evaluation), then the closed-loop runs of the
    /// candidates whose open-loop part succeeded through one
    /// [`CriteriaEvaluator::checked_metrics_many`]; an open-loop error fails its row.
    fn evaluate_many(
        &self,
        ws: &mut CriteriaWorkspace,
        layouts: &[Layout],
        values: &mut [f64],
        shapes: &mut [f64],
        out: &mut [Result<Option<String>>],
    ) {
        self.evaluate_many_with(ws, layouts, values, shapes, out, 0, &|_, _, _| Ok(()));
    }
}

/// Fills a decorator's extra columns of a row (its last values) for a layout, with the
/// frequency solver ([`CriteriaEvaluator::evaluate_many_with`]).
pub(crate) type ExtraColumns<'a> = dyn Fn(&mut ModalSolver, &Layout, &mut [f64]) -> Result<()> + 'a;

impl CriteriaEvaluator {
    /// [`Evaluator::evaluate_many`] of a decorator that appends `extra` columns to each
    /// row, computed by `before` (with the frequency solver, into the candidate's last
    /// `extra` values) before the candidate's own evaluation, as the decorator's
    /// `evaluate` does; an error of `before` fails the row without evaluating the rest.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn evaluate_many_with(
        &self,
        ws: &mut CriteriaWorkspace,
        layouts: &[Layout],
        values: &mut [f64],
        shapes: &mut [f64],
        out: &mut [Result<Option<String>>],
        extra: usize,
        before: &ExtraColumns<'_>,
    ) {
        let (cols, len) = lane_strides(layouts.len(), values, shapes, out);
        let own = cols - extra;
        ws.note = None;
        for (i, layout) in layouts.iter().enumerate() {
            let (vals, more) = values[i * cols..(i + 1) * cols].split_at_mut(own);
            let shape = &mut shapes[i * len..(i + 1) * len];
            out[i] = before(&mut ws.solver, layout, more)
                .and_then(|()| self.evaluate_open_loop(&mut ws.solver, layout, vals, shape))
                .map(|()| None);
        }
        if !self.closed_loop() {
            return;
        }
        let runs = if out.iter().all(|r| r.is_ok()) {
            self.checked_metrics_many(&mut ws.eval, layouts)
        } else {
            // Rare (an open-loop failure): the succeeded layouts, copied.
            let kept: Vec<Layout> = layouts
                .iter()
                .zip(out.iter())
                .filter(|(_, r)| r.is_ok())
                .map(|(l, _)| l.clone())
                .collect();
            if kept.is_empty() {
                return;
            }
            self.checked_metrics_many(&mut ws.eval, &kept)
        };
        let mut runs = runs.into_iter();
        for (i, r) in out.iter_mut().enumerate().filter(|(_, r)| r.is_ok()) {
            let run = runs.next().expect("one run per open-loop success");
            *r = Ok(self.fill_closed_loop(&mut values[i * cols..i * cols + own], run));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Boundary;

    /// The registry lists every criterion once, with distinct names and columns.
    #[test]
    fn registry_is_consistent_works() {
        use std::collections::HashSet;
        assert_eq!(
            Criterion::ALL,
            [
                Criterion::MaxFreq,
                Criterion::Controllability,
                Criterion::VibrationEnergy,
                Criterion::ResidualVibration
            ]
        );
        let names: HashSet<_> = REGISTRY.iter().map(|d| d.name).collect();
        let columns: HashSet<_> = REGISTRY.iter().map(|d| d.column).collect();
        assert_eq!(names.len(), REGISTRY.len());
        assert_eq!(columns.len(), REGISTRY.len());
        for c in Criterion::ALL {
            assert_eq!(c.descriptor().criterion, c);
            assert_eq!(Criterion::from_column(c.column()), Some(c));
        }
        assert_eq!(Criterion::VibrationEnergy.column(), "j_vib");
        assert_eq!(Criterion::ResidualVibration.sense(), Sense::Min);
        assert!(Criterion::ResidualVibration.is_closed_loop());
        assert!(!Criterion::Controllability.is_closed_loop());
    }
    use crate::sim::evaluate;

    #[test]
    fn criterion_names_work() {
        for c in Criterion::ALL {
            assert_eq!(c.name().parse::<Criterion>().unwrap(), c);
            assert_eq!(c.column().parse::<Criterion>().unwrap(), c);
        }
        assert!("fastest".parse::<Criterion>().is_err());
    }

    #[test]
    fn controllability_needs_damping_captures_errors() {
        let study = Study::default();
        let err = CriteriaEvaluator::new(
            &study,
            2,
            &[Criterion::Controllability],
            ControllerKind::Smc,
        )
        .unwrap_err();
        assert!(err.is_bad_input());
        assert!(err.to_string().contains("damping.ratio"));
    }

    #[test]
    fn columns_work() {
        let study = Study {
            damping_ratio: 0.01,
            ..Study::default()
        };
        let e = CriteriaEvaluator::new(
            &study,
            2,
            &[
                Criterion::ResidualVibration,
                Criterion::MaxFreq,
                Criterion::Controllability,
                Criterion::ResidualVibration,
            ],
            ControllerKind::Smc,
        )
        .unwrap();
        assert_eq!(
            e.columns(),
            [
                "f1_hz",
                "f2_hz",
                "max_freq",
                "j_res",
                "controllability",
                "loop_radius"
            ]
        );
    }

    /// The Hac–Liu index from the evaluator equals the one computed by hand from the FE
    /// modes: for one mode, W = g²/(4ζω³) diag(1, ω²) and the index is
    /// (w11 + w22) √(w11 w22) (a closed form independent of the Gramian code).
    #[test]
    fn controllability_one_mode_works() {
        let mut study = Study {
            damping_ratio: 0.02,
            ..Study::default()
        };
        study.modes.count = 1;
        study.modes.plant = 1;
        study.layout = Layout::new(vec![0.1]);
        let e = CriteriaEvaluator::new(
            &study,
            1,
            &[Criterion::Controllability],
            ControllerKind::Smc,
        )
        .unwrap();
        let idx = e.value(Criterion::Controllability, &study.layout).unwrap();
        let modes = ModalSolver::new()
            .solve(&study.arm, &study.layout, Boundary::Clamped, 100, 1)
            .unwrap();
        let w = modes.omega[0];
        let kappa = study.arm.kappa();
        let g = kappa * (modes.shape_at(0, 0.14).slope - modes.shape_at(0, 0.1).slope);
        let w11 = g * g / (4.0 * 0.02 * w.powi(3));
        let w22 = w11 * w * w;
        let expected = (w11 + w22) * (w11 * w22).sqrt();
        // Both sides use the same FE slopes; the tolerance covers round-off only.
        assert!((idx / expected - 1.0).abs() < 1e-9, "{idx} vs {expected}");
    }

    /// With the brake the row has both radii, and they equal the run's.
    #[test]
    fn braked_row_has_both_radii_works() {
        let mut study = Study::default();
        study.simulation.brake = true;
        let e = CriteriaEvaluator::new(
            &study,
            2,
            &[Criterion::ResidualVibration],
            ControllerKind::SmcPzt,
        )
        .unwrap();
        assert_eq!(
            e.columns(),
            [
                "f1_hz",
                "f2_hz",
                "j_res",
                "loop_radius",
                "loop_radius_after_stop"
            ]
        );
        let mut v = vec![f64::NAN; 5];
        e.evaluate(&mut e.workspace(), &study.layout, &mut v, &mut [])
            .unwrap();
        let m = evaluate(
            &study,
            &study.layout,
            ControllerKind::SmcPzt,
            &mut EvalWorkspace::new(),
        )
        .unwrap();
        assert!((v[2] - m.j_res).abs() <= 1e-15 * m.j_res);
        assert!((v[3] - m.loop_spectral_radius).abs() < 1e-15);
        assert!((v[4] - m.loop_spectral_radius_after_stop.unwrap()).abs() < 1e-15);
        assert!(v[3] < 1.0 && v[4] < 1.0);
    }

    /// `evaluate_many` over a group with failing open-loop parts (a pair past the beam's
    /// end) and failing closed loops (a rate gain far too high for some layouts) equals
    /// `evaluate` + `note` one after another with one workspace: values bit for bit, notes
    /// and errors as strings; and the workspaces end alike (the next row agrees).
    #[test]
    fn evaluate_many_equals_one_by_one_works() {
        let mut study = Study::default();
        study.control.pzt.rate_gain = 1e4;
        let e = CriteriaEvaluator::new(
            &study,
            2,
            &[
                Criterion::ResidualVibration,
                Criterion::MaxFreq,
                Criterion::VibrationEnergy,
            ],
            ControllerKind::SmcPzt,
        )
        .unwrap();
        assert_eq!(e.lanes(), LOCKSTEP_LANES);
        let open =
            CriteriaEvaluator::new(&study, 2, &[Criterion::MaxFreq], ControllerKind::Smc).unwrap();
        assert_eq!(open.lanes(), 1);
        let want = crate::placement::assert_many_is_one_by_one(
            &e,
            &group_layouts(),
            &Layout::new(vec![0.12, 0.3]),
        );
        // The cases covered: an open-loop error, a failed closed loop, an ok row.
        assert!(want[1].is_err(), "{want:?}");
        assert!(want
            .iter()
            .any(|w| matches!(w, Ok(Some(n)) if n.starts_with(CLOSED_LOOP_FAILED_PREFIX))));
        assert!(want.iter().any(|w| matches!(w, Ok(None))));
    }

    /// Four layouts of the reference arm, the second with a pair past the beam's end.
    fn group_layouts() -> Vec<Layout> {
        [[0.0, 0.1], [0.05, 0.39], [0.1, 0.3], [0.2, 0.32]]
            .iter()
            .map(|a| Layout::new(a.to_vec()))
            .collect()
    }

    /// A closed-loop row: frequencies equal the FE's, j_res equals a direct evaluate, the
    /// loop radius is below 1 at the reference layout.
    #[test]
    fn closed_loop_row_works() {
        let study = Study::default();
        let e = CriteriaEvaluator::new(
            &study,
            2,
            &[Criterion::VibrationEnergy, Criterion::ResidualVibration],
            ControllerKind::Smc,
        )
        .unwrap();
        let mut ws = e.workspace();
        let mut v = vec![f64::NAN; e.columns().len()];
        e.evaluate(&mut ws, &study.layout, &mut v, &mut []).unwrap();
        let m = evaluate(
            &study,
            &study.layout,
            ControllerKind::Smc,
            &mut EvalWorkspace::new(),
        )
        .unwrap();
        assert!((v[2] - m.j_vib).abs() <= 1e-15 * m.j_vib.abs());
        assert!((v[3] - m.j_res).abs() <= 1e-15 * m.j_res.abs());
        assert!(v[4] < 1.0);
        assert!(
            (e.value(Criterion::ResidualVibration, &study.layout)
                .unwrap()
                - m.j_res)
                .abs()
                <= 1e-15 * m.j_res
        );
    }
}
