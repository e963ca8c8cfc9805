//! The `optimize` command minus flags and printing: the checked plan of a search
//! ([`OptimizeRequest`] → [`OptimizePlan`]: search space, evaluator, objective, settings and
//! the journal's fingerprint, every input checked before anything is written) and its run
//! ([`OptimizePlan::run`]: the journalled search, the best layout in detail, the parallel
//! scan of the map drawn under a one- or two-pair search, `optimize.json` and the plots),
//! the `optimize.json` schema and the default scan step.
//!
//! Maximised criteria are minimised as −value (`sign` = −1; +1 for minimised ones); the
//! files give the criterion's own value. The fingerprint ties a journal to the settings
//! and the resolved study: the FNV-1a hash (64 bit) of `study.resolved.toml`.

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::config::study_to_toml;
use crate::error::{Error, Param, Result};
use crate::model::{ControllerKind, Layout, Study};
use crate::output::{ClosedLoopSummary, Journal};
use crate::placement::{
    search_observed, CriteriaEvaluator, Criterion, Evaluation, Evaluator, Grid, Method, Observer,
    OptimiseParams, OptimiseResult, PlacementSpace, SearchObserver, Sense,
    CLOSED_LOOP_FAILED_PREFIX, INVALID_PREFIX,
};
use crate::sim::Metrics;

/// The observer of the `optimize` command's search: the journal caches and records every
/// evaluation (for `--resume`), and `progress` counts one unit per evaluation (the same
/// [`Observer`] that sweeps and the study report to).
pub struct JournalObserver<'a> {
    journal: &'a Journal,
    progress: &'a dyn Observer,
}

impl<'a> JournalObserver<'a> {
    /// Records into `journal` and reports to `progress`.
    pub fn new(journal: &'a Journal, progress: &'a dyn Observer) -> Self {
        JournalObserver { journal, progress }
    }
}

impl SearchObserver for JournalObserver<'_> {
    fn cached(&self, layout: &Layout) -> Option<(f64, Option<String>)> {
        self.journal.cached(layout)
    }

    fn evaluated(&self, evaluation: &Evaluation) {
        self.journal.evaluated(evaluation);
        self.progress.advance(1);
    }
}

/// Largest number of pairs searched.
pub const MAX_PAIRS: usize = 4;

/// Settings of the search as written to optimize.json (and, with the study, the
/// journal's fingerprint).
#[derive(Debug, Clone, Serialize)]
pub struct Settings {
    /// Criterion name (`max-freq`, …).
    pub criterion: String,
    /// `"max"` or `"min"`.
    pub sense: &'static str,
    /// Number of pairs.
    pub pairs: usize,
    /// Search method name.
    pub method: &'static str,
    /// Seed of all random choices.
    pub seed: u64,
    /// Independent starts.
    pub starts: usize,
    /// Total evaluation budget.
    pub budget: usize,
    /// Grid step of the grid method (m).
    pub step_m: Option<f64>,
    /// Number of grid layouts of the grid method.
    pub grid_points: Option<usize>,
    /// Weights of max-freq.
    pub weights: Option<Vec<f64>>,
    /// Controller of a closed-loop criterion.
    pub controller: Option<String>,
    /// Convergence tolerance of Nelder–Mead.
    pub nelder_mead_tolerance: f64,
    /// Placement resolution (m).
    pub resolution_m: f64,
    /// Minimum gap between pairs (m).
    pub min_gap_m: f64,
}

/// The best layout in detail.
#[derive(Debug, Serialize)]
pub struct Best {
    /// Pair starts (m).
    pub placement: Vec<f64>,
    /// Value of the criterion (its own sign).
    pub value: f64,
    /// Frequencies at the layout (Hz).
    pub frequencies_hz: Vec<f64>,
    /// Bare-beam frequencies (Hz).
    pub bare_frequencies_hz: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// Closed-loop metrics (closed-loop criteria).
    pub metrics: Option<Metrics>,
}

/// Evaluation counts.
#[derive(Debug, Serialize)]
pub struct Counts {
    /// Evaluations of the search.
    pub evaluations: usize,
    /// Failed evaluations.
    pub failed: usize,
    /// Distinct layouts evaluated.
    pub distinct_layouts: usize,
    /// Evaluations per start.
    pub per_start: Vec<usize>,
    /// Best value per start.
    pub start_best: Vec<Option<f64>>,
    /// Number of grid layouts of the grid method.
    pub grid_points: Option<usize>,
    /// Points of the map scan.
    pub map_points: usize,
}

/// Timing (differs between runs).
#[derive(Debug, Serialize)]
pub struct Timing {
    /// Seconds (whole run, or of this evaluation).
    pub seconds: f64,
    /// Seconds of the search.
    pub search_seconds: f64,
    /// Evaluations computed.
    pub evaluated: usize,
    /// Evaluations replayed from the journal.
    pub replayed: usize,
    /// Journal rows loaded on resume.
    pub journal_rows_loaded: usize,
    /// Worker threads.
    pub threads: usize,
}

/// One evaluation of the search.
#[derive(Debug, Serialize)]
pub struct HistoryEntry {
    /// Index in the search.
    pub index: usize,
    /// Start it belongs to.
    pub start: usize,
    /// Pair starts (m).
    pub placement: Vec<f64>,
    /// Value of the criterion (its own sign).
    pub value: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// Why it failed.
    pub error: Option<String>,
    /// Best value so far.
    pub best_so_far: Option<f64>,
    /// Seconds (whole run, or of this evaluation).
    pub seconds: f64,
    /// Seconds since the search began.
    pub elapsed: f64,
}

/// `optimize.json`.
#[derive(Debug, Serialize)]
pub struct OptimizeReport {
    /// Study name.
    pub study: String,
    /// Search settings.
    pub settings: Settings,
    /// The best layout in detail; absent when no evaluation succeeded (a closed-loop
    /// criterion with no valid run: see `closed_loop`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best: Option<Best>,
    /// Closed-loop criteria: how the evaluations' runs went (the statuses of a sweep
    /// row: `ok`, `closed loop failed: …`, `invalid: …`); `none_valid` means exit
    /// status 3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub closed_loop: Option<ClosedLoopSummary>,
    /// Closed-loop criteria with no valid run: the keys to change (see
    /// [`crate::sim::remedy`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub advice: Option<String>,
    /// Notes on the settings (e.g. the boundary of the closed-loop model).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// Counts.
    pub counts: Counts,
    /// Timing.
    pub timing: Timing,
    /// Every evaluation.
    pub history: Vec<HistoryEntry>,
}

/// The status of one evaluation of a closed-loop criterion, as a sweep row would have
/// it: `ok`, `invalid: …` (the run is outside `[limits]`) or `closed loop failed: …`.
pub fn evaluation_status(error: Option<&str>) -> String {
    match error {
        None => "ok".to_string(),
        Some(e) => match e.find(INVALID_PREFIX) {
            Some(i) => e[i..].to_string(),
            None => format!(
                "{CLOSED_LOOP_FAILED_PREFIX}{}",
                e.trim_start_matches("numerical failure: ")
            ),
        },
    }
}

/// How the closed-loop runs of a search went (every evaluation of `result` counted once
/// per entry of its history).
pub fn closed_loop_summary(result: &OptimiseResult) -> ClosedLoopSummary {
    let status: Vec<String> = result
        .history
        .iter()
        .map(|e| evaluation_status(e.error.as_deref()))
        .collect();
    ClosedLoopSummary::from_statuses(status.iter().map(String::as_str))
}

/// `Some(v)` for a finite value (JSON has no ±∞).
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// FNV-1a hash (64 bit) of a text: a short fingerprint of the resolved study.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The map's data: the grid evaluations of a grid search at its own step, or a scan of
/// the `step` grid (through the journal's cache, in parallel).
#[derive(Debug)]
pub struct MapData {
    /// Step of the scan (m).
    pub step: f64,
    /// Layout starts and criterion value of each scanned layout.
    pub scan: Vec<(Vec<f64>, f64)>,
}

/// The map of a search with `pairs` pairs at scan step `step` (see [`MapData`]);
/// `grid_method`: the search was the grid method. Objective values are `sign ×` the
/// criterion; new evaluations are journalled.
#[allow(clippy::too_many_arguments)]
pub fn scan<F>(
    study: &Study,
    pairs: usize,
    step: f64,
    grid_method: bool,
    result: &OptimiseResult,
    journal: &Journal,
    objective: &F,
    sign: f64,
) -> Result<MapData>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    let grid = Grid::new(&study.arm, step, pairs, study.min_gap)?;
    let layouts = grid.layouts();
    let scan: Vec<(Vec<f64>, f64)> = if grid_method {
        // The grid search's own points (start 0) when they are this grid.
        let pts: Vec<(Vec<f64>, f64)> = result
            .history
            .iter()
            .filter(|e| e.start == 0)
            .map(|e| (e.layout.starts().to_vec(), sign * e.value))
            .collect();
        if pts.len() == layouts.len() {
            pts
        } else {
            evaluate_all(&layouts, journal, objective, sign)
        }
    } else {
        evaluate_all(&layouts, journal, objective, sign)
    };
    Ok(MapData { step, scan })
}

fn evaluate_all<F>(
    layouts: &[Layout],
    journal: &Journal,
    objective: &F,
    sign: f64,
) -> Vec<(Vec<f64>, f64)>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    layouts
        .par_iter()
        .map(|l| {
            let v = match journal.cached(l) {
                Some((v, _)) => v,
                None => {
                    let t = Instant::now();
                    let (v, error) = match objective(l) {
                        Ok(v) if !v.is_nan() => (v, None),
                        Ok(_) => (f64::INFINITY, Some("objective returned NaN".to_string())),
                        Err(e) => (f64::INFINITY, Some(e.to_string())),
                    };
                    journal.evaluated(&Evaluation {
                        index: 0,
                        start: 0,
                        layout: l.clone(),
                        value: v,
                        error,
                        seconds: t.elapsed().as_secs_f64(),
                        elapsed: 0.0,
                        best_so_far: f64::INFINITY,
                        replayed: false,
                    });
                    v
                }
            };
            (l.starts().to_vec(), sign * v)
        })
        .collect()
}

#[cfg(feature = "plot")]
/// Draws `optimize.png` (convergence per start) and, with a map, `optimize_map.png`.
pub fn write_plots(
    out: &std::path::Path,
    study: &Study,
    settings: &Settings,
    result: &OptimiseResult,
    sign: f64,
    map: Option<&MapData>,
) -> Result<()> {
    use crate::plot::optimize::{plot_convergence, plot_map, ConvergenceLine, SearchMap};
    let label = criterion_of(settings).value_label().to_string();
    let mut lines = Vec::new();
    for k in 0..result.start_best.len() {
        let mut best = f64::INFINITY;
        let points = result
            .history
            .iter()
            .filter(|e| e.start == k)
            .enumerate()
            .map(|(n, e)| {
                best = best.min(e.value);
                ((n + 1) as f64, sign * best)
            })
            .collect();
        let name = if settings.method == "grid" {
            if k == 0 {
                "grid points".to_string()
            } else {
                "Nelder–Mead refinement".to_string()
            }
        } else {
            format!("start {k}")
        };
        lines.push(ConvergenceLine {
            label: name,
            points,
        });
    }
    let title = format!(
        "{}: {} of {} pair(s), {} (seed {}), {} evaluations",
        study.name,
        settings.criterion,
        settings.pairs,
        settings.method,
        settings.seed,
        result.evaluations()
    );
    plot_convergence(
        &out.join("optimize.png"),
        &title,
        &label,
        &lines,
        sign * result.best_value,
    )?;
    if let Some(m) = map {
        let map = SearchMap {
            title: format!(
                "{}: {} over the layouts (scan step {} mm)",
                study.name,
                settings.criterion,
                m.step * 1e3
            ),
            value_label: label,
            step: m.step,
            a_max: study.arm.beam.length - study.arm.actuator.length,
            scan: m.scan.clone(),
            evaluated: result
                .history
                .iter()
                .map(|e| (e.layout.starts().to_vec(), sign * e.value))
                .collect(),
            best: (result.best.starts().to_vec(), sign * result.best_value),
        };
        plot_map(&out.join("optimize_map.png"), &map)?;
    }
    Ok(())
}

/// The criterion of `settings` (written from a [`Criterion`], so it parses).
#[cfg(feature = "plot")]
fn criterion_of(settings: &Settings) -> Criterion {
    settings
        .criterion
        .parse()
        .expect("the settings name a registered criterion")
}

/// The journal's fingerprint: the settings (JSON) and the FNV-1a hash of the resolved
/// study.
pub fn fingerprint(settings: &Settings, study: &Study) -> String {
    format!(
        "{} study-fnv1a={:016x}",
        serde_json::to_string(settings).expect("settings serialise"),
        fnv1a(&study_to_toml(study))
    )
}

/// The default scan step (m) of the map: 5 mm for one pair, 10 mm for two, doubled for a
/// closed-loop criterion (each point is a simulation).
pub fn default_map_step(pairs: usize, criterion: Criterion) -> f64 {
    let base = if pairs == 1 { 0.005 } else { 0.01 };
    if criterion.is_closed_loop() {
        2.0 * base
    } else {
        base
    }
}

/// Search method of `optimize`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchMethod {
    /// Exhaustive grid of the request's step, then Nelder–Mead from its best point.
    Grid,
    /// Nelder–Mead simplex from random points.
    NelderMead,
    /// Particle swarm, then a Nelder–Mead polish.
    Pso,
    /// Simulated annealing, then a Nelder–Mead polish.
    Anneal,
}

impl SearchMethod {
    /// The name in `optimize.json` (and on the command line).
    pub fn name(self) -> &'static str {
        match self {
            SearchMethod::Grid => "grid",
            SearchMethod::NelderMead => "nelder-mead",
            SearchMethod::Pso => "pso",
            SearchMethod::Anneal => "anneal",
        }
    }
}

/// What a search computes, in logical parameters.
#[derive(Debug, Clone)]
pub struct OptimizeRequest {
    /// The criterion to optimise.
    pub criterion: Criterion,
    /// Controller of the closed-loop criteria.
    pub controller: ControllerKind,
    /// Number of pairs (1 … [`MAX_PAIRS`]); `None`: the study's placement's (2 for a bare
    /// beam or more than [`MAX_PAIRS`] pairs).
    pub pairs: Option<usize>,
    /// Weights of max-freq; `None`: equal.
    pub weights: Option<Vec<f64>>,
    /// Independent starts (≥ 1).
    pub starts: usize,
    /// Grid step of the grid method (m).
    pub step: f64,
    /// Search method.
    pub method: SearchMethod,
    /// Total evaluation budget; `None`: the method's default.
    pub budget: Option<usize>,
    /// Step (m) of the map's scan; `None`: the grid step for the grid method, else
    /// [`default_map_step`]; 0: no map.
    pub map_step: Option<f64>,
    /// Placement resolution (m; 0: none).
    pub resolution: f64,
    /// Seed of all random choices.
    pub seed: u64,
}

/// The notes of a search of `criterion` on `study` (in `optimize.json`): the closed-loop
/// model ignores `mesh.boundary = "hub"`.
pub fn notes(study: &Study, criterion: Criterion) -> Vec<String> {
    if criterion.is_closed_loop() {
        crate::workflow::boundary_note(study).into_iter().collect()
    } else {
        Vec::new()
    }
}

/// A checked search: everything a run needs, built before anything is written (bad input
/// leaves no output behind).
#[derive(Debug)]
pub struct OptimizePlan<'a> {
    study: &'a Study,
    criterion: Criterion,
    method: SearchMethod,
    space: PlacementSpace,
    evaluator: CriteriaEvaluator,
    params: OptimiseParams,
    settings: Settings,
    fingerprint: String,
    grid_points: Option<usize>,
    map_step: f64,
    notes: Vec<String>,
    clock: Instant,
}

/// What a run gives: the report (as written to `optimize.json`) and the files written.
#[derive(Debug)]
pub struct OptimizeOutcome {
    /// The report.
    pub report: OptimizeReport,
    /// Names of the files written into the output folder.
    pub written: Vec<&'static str>,
}

impl<'a> OptimizePlan<'a> {
    /// Checks `request` on `study` and builds the search space, evaluator, parameters,
    /// settings and journal fingerprint. The run's clock (`timing.seconds`) starts here
    /// unless [`OptimizePlan::timed_from`] sets it.
    ///
    /// Errors (bad input): [`Param::Pairs`], [`Param::Weights`] (weights of another
    /// criterion than max-freq), [`Param::Starts`], [`Param::GridStep`], [`Param::Budget`]
    /// (a grid budget that does not cover the grid plus a refinement), [`Param::MapStep`];
    /// as [`PlacementSpace::from_arm`], [`CriteriaEvaluator::new`], [`Grid::new`],
    /// [`OptimiseParams`].
    pub fn new(study: &'a Study, request: &OptimizeRequest) -> Result<Self> {
        let clock = Instant::now();
        let criterion = request.criterion;
        let controller = request.controller;
        let pairs = request.pairs.unwrap_or(match study.layout.pairs() {
            p @ 1..=MAX_PAIRS => p,
            _ => 2,
        });
        if !(1..=MAX_PAIRS).contains(&pairs) {
            return Err(Error::param(
                Param::Pairs,
                format!("{pairs} pairs: the search takes 1 to {MAX_PAIRS} pairs"),
            ));
        }
        let space = PlacementSpace::from_arm(&study.arm, pairs, study.min_gap)?
            .with_resolution(request.resolution)?;
        let mut evaluator =
            CriteriaEvaluator::new(study, study.modes.count, &[criterion], controller)?;
        if let Some(w) = &request.weights {
            if criterion != Criterion::MaxFreq {
                return Err(Error::param(
                    Param::Weights,
                    format!("weights apply to max-freq only, not to {criterion}"),
                ));
            }
            evaluator = evaluator.with_weights(w.clone())?;
        }
        if request.starts == 0 {
            return Err(Error::param(Param::Starts, "need at least one start"));
        }
        if !(request.step.is_finite() && request.step > 0.0) {
            return Err(Error::param(
                Param::GridStep,
                format!("step {} m must be positive", request.step),
            ));
        }
        let (method, grid_points) = match request.method {
            SearchMethod::Grid => {
                let g = Grid::new(&study.arm, request.step, 1, study.min_gap)?;
                let values = g.positions();
                let count = Grid::new(&study.arm, request.step, pairs, study.min_gap)?.count();
                (Method::Grid(values), Some(count as usize))
            }
            SearchMethod::NelderMead => (Method::NelderMead, None),
            SearchMethod::Pso => (Method::ParticleSwarm, None),
            SearchMethod::Anneal => (Method::SimulatedAnnealing, None),
        };
        let budget = request.budget.unwrap_or_else(|| {
            method.default_budget(pairs, request.starts, grid_points.unwrap_or(0))
        });
        if let Some(n) = grid_points {
            if budget <= n {
                return Err(Error::param(
                    Param::Budget,
                    format!(
                        "{budget} evaluations do not cover the {n} grid layouts plus a refinement"
                    ),
                ));
            }
        }
        let map_step = match request.map_step {
            Some(s) if !(s.is_finite() && s >= 0.0) => {
                return Err(Error::param(Param::MapStep, format!("{s} m must be ≥ 0")))
            }
            Some(s) => s,
            None if request.method == SearchMethod::Grid => request.step,
            None => default_map_step(pairs, criterion),
        };
        let tolerance = 1e-10;
        let params = OptimiseParams::new(method)
            .with_seed(request.seed)
            .with_starts(request.starts)?
            .with_budget(budget)?
            .with_tolerance(tolerance)?;
        let settings = Settings {
            criterion: criterion.name().to_string(),
            sense: criterion.sense().as_str(),
            pairs,
            method: request.method.name(),
            seed: request.seed,
            starts: request.starts,
            budget,
            step_m: grid_points.map(|_| request.step),
            grid_points,
            weights: (criterion == Criterion::MaxFreq).then(|| {
                request
                    .weights
                    .clone()
                    .unwrap_or_else(|| vec![1.0 / study.modes.count as f64; study.modes.count])
            }),
            controller: criterion.is_closed_loop().then(|| controller.to_string()),
            nelder_mead_tolerance: tolerance,
            resolution_m: request.resolution,
            min_gap_m: study.min_gap,
        };
        let fingerprint = fingerprint(&settings, study);
        Ok(OptimizePlan {
            study,
            criterion,
            method: request.method,
            space,
            evaluator,
            params,
            settings,
            fingerprint,
            grid_points,
            map_step,
            notes: notes(study, criterion),
            clock,
        })
    }

    /// Counts `timing.seconds` of the report from `clock` (e.g. the start of the command).
    pub fn timed_from(mut self, clock: Instant) -> Self {
        self.clock = clock;
        self
    }

    /// The settings of the search (as in `optimize.json`).
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Runs the search into `out` (which must exist): the journal
    /// `optimize.journal.csv` (replayed with `resume`), the search (progress to
    /// `progress`, one unit per evaluation of the budget), the best layout re-evaluated in
    /// detail, the map's scan, `optimize.json` and the plots. `say` gets the lines
    /// worth printing (the resume).
    ///
    /// Errors: as [`Journal::create`], [`Journal::resume`], [`search_observed`], the
    /// re-evaluation of the best layout, [`scan`], the writes and [`write_plots`].
    pub fn run(
        &self,
        out: &Path,
        resume: bool,
        progress: &dyn Observer,
        say: &dyn Fn(String),
    ) -> Result<OptimizeOutcome> {
        let study = self.study;
        let criterion = self.criterion;
        let pairs = self.settings.pairs;
        let evaluator = &self.evaluator;
        let journal_path = out.join("optimize.journal.csv");
        let journal = if resume {
            Journal::resume(&journal_path, pairs, &self.fingerprint)?
        } else {
            Journal::create(&journal_path, pairs, &self.fingerprint)?
        };
        let loaded = journal.loaded();
        if resume {
            say(format!(
                "resuming from {} ({} evaluations journalled)",
                journal_path.display(),
                journal.loaded()
            ));
        }
        let sign = match criterion.sense() {
            Sense::Max => -1.0,
            Sense::Min => 1.0,
        };
        let objective = |layout: &Layout| -> Result<f64> {
            evaluator.value(criterion, layout).map(|v| sign * v)
        };
        let observer = JournalObserver::new(&journal, progress);
        progress.start(self.settings.budget as u64, 0);
        let t_search = Instant::now();
        let result = search_observed(&self.space, &objective, &self.params, &observer)?;
        let search_seconds = t_search.elapsed().as_secs_f64();
        progress.finish();
        let closed_loop = criterion
            .is_closed_loop()
            .then(|| closed_loop_summary(&result));
        let advice = closed_loop
            .as_ref()
            .filter(|c| c.none_valid)
            .map(|c| crate::sim::remedy(c.first_problem.as_deref().unwrap_or("")));

        // --- The best layout in detail. ---
        let best = if result.found() {
            let mut ws = evaluator.workspace();
            let mut values = vec![f64::NAN; evaluator.columns().len()];
            evaluator.evaluate(&mut ws, &result.best, &mut values, &mut [])?;
            let metrics = if criterion.is_closed_loop() {
                Some(evaluator.metrics(&mut ws.eval, &result.best)?)
            } else {
                None
            };
            Some(Best {
                placement: result.best.starts().to_vec(),
                value: sign * result.best_value,
                frequencies_hz: values[..study.modes.count].to_vec(),
                bare_frequencies_hz: evaluator.bare_frequencies().to_vec(),
                metrics,
            })
        } else {
            None
        };

        // --- Map (one or two pairs). ---
        let map = if result.found() && pairs <= 2 && self.map_step > 0.0 {
            Some(scan(
                study,
                pairs,
                self.map_step,
                self.method == SearchMethod::Grid,
                &result,
                &journal,
                &objective,
                sign,
            )?)
        } else {
            None
        };
        journal.finish()?;

        // --- Report. ---
        let failed = result.history.iter().filter(|e| e.error.is_some()).count();
        let mut distinct: Vec<Vec<u64>> = result
            .history
            .iter()
            .map(|e| e.layout.starts().iter().map(|a| a.to_bits()).collect())
            .collect();
        distinct.sort();
        distinct.dedup();
        let mut per_start = vec![0; result.start_best.len()];
        for e in &result.history {
            per_start[e.start] += 1;
        }
        let replayed = result.history.iter().filter(|e| e.replayed).count();
        let report = OptimizeReport {
            study: study.name.clone(),
            settings: self.settings.clone(),
            best,
            closed_loop,
            advice,
            notes: self.notes.clone(),
            counts: Counts {
                evaluations: result.evaluations(),
                failed,
                distinct_layouts: distinct.len(),
                per_start,
                start_best: result.start_best.iter().map(|v| finite(sign * v)).collect(),
                grid_points: self.grid_points,
                map_points: map.as_ref().map_or(0, |m| m.scan.len()),
            },
            timing: Timing {
                seconds: self.clock.elapsed().as_secs_f64(),
                search_seconds,
                evaluated: result.evaluations() - replayed,
                replayed,
                journal_rows_loaded: loaded,
                threads: rayon::current_num_threads(),
            },
            history: result
                .history
                .iter()
                .map(|e| HistoryEntry {
                    index: e.index,
                    start: e.start,
                    placement: e.layout.starts().to_vec(),
                    value: finite(sign * e.value),
                    error: e.error.clone(),
                    best_so_far: finite(sign * e.best_so_far),
                    seconds: e.seconds,
                    elapsed: e.elapsed,
                })
                .collect(),
        };
        let json = serde_json::to_string_pretty(&report).expect("report serialises");
        crate::output::write_atomic(&out.join("optimize.json"), json.as_bytes())?;
        let mut written = vec!["optimize.json", "optimize.journal.csv"];
        #[cfg(feature = "plot")]
        if result.found() {
            write_plots(out, study, &self.settings, &result, sign, map.as_ref())?;
            written.push("optimize.png");
            if map.is_some() {
                written.push("optimize_map.png");
            }
        }
        written.push("study.resolved.toml");
        Ok(OptimizeOutcome { report, written })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// FNV-1a test vectors (the published 64-bit values of "" and "a").
    #[test]
    fn fnv1a_works() {
        assert_eq!(fnv1a(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a("a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn evaluation_status_works() {
        assert_eq!(evaluation_status(None), "ok");
        assert_eq!(
            evaluation_status(Some(
                "numerical failure: invalid: tip deflection 0.2 m > 0.1 m (limits.tip_deflection_ratio = 0.1 L)"
            )),
            "invalid: tip deflection 0.2 m > 0.1 m (limits.tip_deflection_ratio = 0.1 L)"
        );
        assert_eq!(
            evaluation_status(Some(
                "numerical failure: sampled closed loop unstable: spectral radius 1.2"
            )),
            "closed loop failed: sampled closed loop unstable: spectral radius 1.2"
        );
    }

    #[test]
    fn default_map_step_works() {
        assert!((default_map_step(1, Criterion::MaxFreq) - 0.005).abs() < 1e-15);
        assert!((default_map_step(2, Criterion::MaxFreq) - 0.01).abs() < 1e-15);
        assert!((default_map_step(1, Criterion::ResidualVibration) - 0.01).abs() < 1e-15);
    }
}
