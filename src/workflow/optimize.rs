//! The `optimize` command minus flags and printing: the `optimize.json` schema, the
//! journal's fingerprint, the default scan step and the parallel scan of the map drawn
//! under a one- or two-pair search, and the plots.
//!
//! Maximised criteria are minimised as −value (`sign` = −1; +1 for minimised ones); the
//! files give the criterion's own value. The fingerprint ties a journal to the settings
//! and the resolved study: the FNV-1a hash (64 bit) of `study.resolved.toml`.

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::config::study_to_toml;
use crate::error::Result;
use crate::model::{Layout, Study};
use crate::output::{ClosedLoopSummary, Journal};
use crate::placement::{
    Criterion, Evaluation, Grid, Observer, OptimiseResult, SearchObserver,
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
