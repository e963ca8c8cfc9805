//! `sfm-place optimize`: search the pair layout that optimises one criterion (docs/simulation.md#optimisers,
//! docs/formats.md#optimize-files). Writes `optimize.json` (best layout, settings, counts, timing, the whole history),
//! `optimize.journal.csv` (every computed evaluation, for `--resume`), `optimize.png`
//! (convergence), `optimize_map.png` (one or two pairs: the criterion over a scan with the
//! search's points and its best layout) and `study.resolved.toml`.
//!
//! Maximised criteria (`max-freq`, `controllability`) are minimised as −value; the files
//! and the table give the criterion's own value. `--resume` replays the journal of an
//! interrupted run of the same settings as a cache keyed by the exact layout, so the
//! deterministic search retraces its path without evaluating again: the outputs equal
//! those of an uninterrupted run except the timing fields (`timing`, and `seconds`,
//! `elapsed` of each history entry).

use std::time::Instant;

use anyhow::Context as _;
use clap::{Args, ValueEnum};
use sfm_place::config::Needs;
use sfm_place::model::{ControllerKind, Layout, Study};
use sfm_place::output::Journal;
use sfm_place::placement::{
    search_observed, CriteriaEvaluator, Criterion, Evaluator, Grid, Method, Observer as _,
    OptimiseParams, PlacementSpace, Sense, REGISTRY,
};
use sfm_place::workflow::optimize::{
    self, finite, Best, Counts, HistoryEntry, JournalObserver, OptimizeReport, Settings, Timing,
    MAX_PAIRS,
};

use crate::cli::progress::Bar;
use sfm_place::{Error, Param};

use crate::cli::args::{ControllerArg, GlobalArgs, StudyOverrideArgs};
use crate::cli::Context;

/// Flags of `optimize`.
#[derive(Debug, Args)]
pub struct OptimizeArgs {
    /// Study overrides (`--placement` sets the default pair count).
    #[command(flatten)]
    pub overrides: StudyOverrideArgs,
    /// The criterion to optimise.
    #[arg(long, value_parser = criterion_parser())]
    pub criterion: Criterion,
    /// Number of pairs P (1 … 4); default: the study's placement's (2 for a bare beam).
    #[arg(long, value_name = "P", allow_hyphen_values = true)]
    pub pairs: Option<usize>,
    /// Search method.
    #[arg(long, value_enum, default_value_t = MethodArg::NelderMead)]
    pub method: MethodArg,
    /// Seed of all random choices.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Independent starts (the grid method refines once from its best point).
    #[arg(long, value_name = "K", default_value_t = 4)]
    pub starts: usize,
    /// Total evaluation budget; default per start 60·P (nelder-mead), 100·P (pso, anneal);
    /// grid: its points + 100·P.
    #[arg(long, value_name = "N")]
    pub budget: Option<usize>,
    /// Weights w_1,…,w_m of max-freq (m = modes.count; default equal).
    #[arg(
        long,
        value_name = "W1,…",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub weights: Option<Vec<f64>>,
    /// Controller of the closed-loop criteria.
    #[arg(long, value_enum, default_value_t = ControllerArg::Composite)]
    pub controller: ControllerArg,
    /// Grid step of the grid method, in m (or with a unit: `5mm`), the same grid as
    /// `sweep --step`.
    #[arg(
        long,
        value_name = "DX",
        default_value = "0.005",
        value_parser = super::sweep::parse_length,
        allow_hyphen_values = true
    )]
    pub step: f64,
    /// Step (m) of the scan drawn under the map of a one- or two-pair search; default: the
    /// grid itself for the grid method, else 5 mm (P = 1) / 10 mm (P = 2), doubled for the
    /// closed-loop criteria; 0 draws no map.
    #[arg(long, value_name = "DX", value_parser = super::sweep::parse_length, allow_hyphen_values = true)]
    pub map_step: Option<f64>,
    /// Placement resolution (m): pair offsets are rounded to multiples of it (keeps
    /// needle elements out of the FE mesh; 0: none).
    #[arg(
        long,
        value_name = "DX",
        default_value_t = 1e-4,
        allow_hyphen_values = true
    )]
    pub resolution: f64,
    /// Continue an interrupted run from its optimize.journal.csv (same settings).
    #[arg(long)]
    pub resume: bool,
}

/// `--criterion`: the names and descriptions of the criteria registry.
fn criterion_parser() -> impl clap::builder::TypedValueParser<Value = Criterion> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        REGISTRY
            .iter()
            .map(|d| PossibleValue::new(d.name).help(d.help)),
    )
    .map(|name| {
        name.parse::<Criterion>()
            .expect("the parser accepts registered names only")
    })
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Exhaustive grid of step --step, then Nelder–Mead from its best point.
    Grid,
    /// Nelder–Mead simplex from random points.
    NelderMead,
    /// Particle swarm, then a Nelder–Mead polish.
    Pso,
    /// Simulated annealing, then a Nelder–Mead polish.
    Anneal,
}

impl MethodArg {
    fn name(self) -> &'static str {
        match self {
            MethodArg::Grid => "grid",
            MethodArg::NelderMead => "nelder-mead",
            MethodArg::Pso => "pso",
            MethodArg::Anneal => "anneal",
        }
    }
}

/// Runs `optimize`.
pub fn run(global: &GlobalArgs, args: &OptimizeArgs) -> anyhow::Result<()> {
    let clock = Instant::now();
    let criterion = args.criterion;
    let needs = Needs::for_criteria(criterion.is_closed_loop());
    let ctx = Context::new(global, &args.overrides.overrides(), needs)?;
    let study = &ctx.study;
    let controller = ControllerKind::from(args.controller);
    // The closed-loop model ignores `mesh.boundary = "hub"`: said once, and in the JSON.
    let notes: Vec<String> = if criterion.is_closed_loop() {
        sfm_place::workflow::boundary_note(study)
            .into_iter()
            .collect()
    } else {
        Vec::new()
    };
    for note in &notes {
        eprintln!("note: {note}");
    }
    if criterion.is_closed_loop() {
        ctx.closed_loop_checks(&[controller], true);
    }

    // --- Check every input before anything is written. ---
    let pairs = args.pairs.unwrap_or(match study.layout.pairs() {
        p @ 1..=MAX_PAIRS => p,
        _ => 2,
    });
    if !(1..=MAX_PAIRS).contains(&pairs) {
        return Err(Error::param(
            Param::Pairs,
            format!("{pairs} pairs: the search takes 1 to {MAX_PAIRS} pairs"),
        )
        .into());
    }
    let space = PlacementSpace::from_arm(&study.arm, pairs, study.min_gap)?
        .with_resolution(args.resolution)?;
    let mut evaluator = CriteriaEvaluator::new(study, study.modes.count, &[criterion], controller)?;
    if let Some(w) = &args.weights {
        if criterion != Criterion::MaxFreq {
            return Err(Error::param(
                Param::Weights,
                format!("weights apply to max-freq only, not to {criterion}"),
            )
            .into());
        }
        evaluator = evaluator.with_weights(w.clone())?;
    }
    if args.starts == 0 {
        return Err(Error::param(Param::Starts, "need at least one start").into());
    }
    if !(args.step.is_finite() && args.step > 0.0) {
        return Err(Error::param(
            Param::GridStep,
            format!("step {} m must be positive", args.step),
        )
        .into());
    }
    let (method, grid_points) = match args.method {
        MethodArg::Grid => {
            let g = Grid::new(&study.arm, args.step, 1, study.min_gap)?;
            let values = g.positions();
            let count = Grid::new(&study.arm, args.step, pairs, study.min_gap)?.count();
            (Method::Grid(values), Some(count as usize))
        }
        MethodArg::NelderMead => (Method::NelderMead, None),
        MethodArg::Pso => (Method::ParticleSwarm, None),
        MethodArg::Anneal => (Method::SimulatedAnnealing, None),
    };
    let budget = args
        .budget
        .unwrap_or_else(|| method.default_budget(pairs, args.starts, grid_points.unwrap_or(0)));
    if let Some(n) = grid_points {
        if budget <= n {
            return Err(Error::param(
                Param::Budget,
                format!("{budget} evaluations do not cover the {n} grid layouts plus a refinement"),
            )
            .into());
        }
    }
    let map_step = match args.map_step {
        Some(s) if !(s.is_finite() && s >= 0.0) => {
            return Err(Error::param(Param::MapStep, format!("{s} m must be ≥ 0")).into())
        }
        Some(s) => s,
        None if args.method == MethodArg::Grid => args.step,
        None => optimize::default_map_step(pairs, criterion),
    };
    let tolerance = 1e-10;
    let params = OptimiseParams::new(method)
        .with_seed(args.seed)
        .with_starts(args.starts)?
        .with_budget(budget)?
        .with_tolerance(tolerance)?;
    let settings = Settings {
        criterion: criterion.name().to_string(),
        sense: criterion.sense().as_str(),
        pairs,
        method: args.method.name(),
        seed: args.seed,
        starts: args.starts,
        budget,
        step_m: grid_points.map(|_| args.step),
        grid_points,
        weights: (criterion == Criterion::MaxFreq).then(|| {
            args.weights
                .clone()
                .unwrap_or_else(|| vec![1.0 / study.modes.count as f64; study.modes.count])
        }),
        controller: criterion.is_closed_loop().then(|| controller.to_string()),
        nelder_mead_tolerance: tolerance,
        resolution_m: args.resolution,
        min_gap_m: study.min_gap,
    };
    let fingerprint = optimize::fingerprint(&settings, study);

    // --- Search. ---
    ctx.prepare_output()?;
    let journal_path = ctx.out.join("optimize.journal.csv");
    let journal = if args.resume {
        Journal::resume(&journal_path, pairs, &fingerprint)?
    } else {
        Journal::create(&journal_path, pairs, &fingerprint)?
    };
    let loaded = journal.loaded();
    if args.resume {
        ctx.say(format!(
            "resuming from {} ({} evaluations journalled)",
            journal_path.display(),
            journal.loaded()
        ));
    }
    let sign = match criterion.sense() {
        Sense::Max => -1.0,
        Sense::Min => 1.0,
    };
    let objective = |layout: &Layout| -> sfm_place::Result<f64> {
        evaluator.value(criterion, layout).map(|v| sign * v)
    };
    let bar = Bar::new(
        !ctx.quiet,
        "{msg} {bar:40} {pos}/{len} evaluations (≤ budget) [{elapsed_precise}]",
    )
    .with_message(format!("optimize {criterion}"))
    .clearing_when_short();
    let observer = JournalObserver::new(&journal, &bar);
    bar.start(budget as u64, 0);
    let t_search = Instant::now();
    let result = search_observed(&space, &objective, &params, &observer)?;
    let search_seconds = t_search.elapsed().as_secs_f64();
    bar.finish();
    let closed_loop = criterion
        .is_closed_loop()
        .then(|| optimize::closed_loop_summary(&result));
    let advice = closed_loop
        .as_ref()
        .filter(|c| c.none_valid)
        .map(|c| sfm_place::sim::remedy(c.first_problem.as_deref().unwrap_or("")));

    // --- The best layout in detail. ---
    let best = if result.found() {
        let mut ws = evaluator.workspace();
        let mut values = vec![f64::NAN; evaluator.columns().len()];
        evaluator
            .evaluate(&mut ws, &result.best, &mut values, &mut [])
            .with_context(|| format!("re-evaluating the best layout {:?}", result.best.starts()))?;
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
    let map = if result.found() && pairs <= 2 && map_step > 0.0 {
        Some(optimize::scan(
            study,
            pairs,
            map_step,
            args.method == MethodArg::Grid,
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
        settings: settings.clone(),
        best,
        closed_loop,
        advice,
        notes,
        counts: Counts {
            evaluations: result.evaluations(),
            failed,
            distinct_layouts: distinct.len(),
            per_start,
            start_best: result.start_best.iter().map(|v| finite(sign * v)).collect(),
            grid_points,
            map_points: map.as_ref().map_or(0, |m| m.scan.len()),
        },
        timing: Timing {
            seconds: clock.elapsed().as_secs_f64(),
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
    sfm_place::output::write_atomic(&ctx.out.join("optimize.json"), json.as_bytes())?;
    let mut written = vec!["optimize.json", "optimize.journal.csv"];
    #[cfg(feature = "plot")]
    if result.found() {
        optimize::write_plots(&ctx.out, study, &settings, &result, sign, map.as_ref())?;
        written.push("optimize.png");
        if map.is_some() {
            written.push("optimize_map.png");
        }
    }
    written.push("study.resolved.toml");

    if report.best.is_some() {
        ctx.say(table(&report, study, criterion));
    }
    ctx.say(format!(
        "wrote {} to {}",
        written.join(", "),
        ctx.out.display()
    ));
    outcome(&report)
}

/// Says on stderr how the closed-loop runs of the search went when some were not valid;
/// errors with [`Error::NoValidClosedLoop`] (exit status 3, the files are written) when
/// none was, naming what to change, and as before (exit status 1) when every evaluation
/// of another criterion failed.
fn outcome(report: &OptimizeReport) -> anyhow::Result<()> {
    if let Some(c) = &report.closed_loop {
        if c.failed + c.invalid > 0 {
            eprintln!(
                "warning: closed loop: {} valid, {} failed, {} outside the physical limits ([limits]) of {} evaluations; first: {}",
                c.valid,
                c.failed,
                c.invalid,
                report.counts.evaluations,
                c.first_problem.as_deref().unwrap_or("")
            );
        }
        if c.none_valid {
            eprintln!(
                "optimize {}: no layout can be ranked; {}",
                report.settings.criterion,
                report.advice.as_deref().unwrap_or("")
            );
            return Err(Error::NoValidClosedLoop {
                candidates: report.counts.evaluations,
                failed: c.failed,
                invalid: c.invalid,
                first: c.first_problem.clone().unwrap_or_default(),
            }
            .into());
        }
    }
    if report.best.is_none() {
        let first = report
            .history
            .iter()
            .find_map(|e| e.error.clone())
            .unwrap_or_default();
        return Err(Error::Numerical(format!(
            "optimisation: all {} evaluations failed (first error: {first})",
            report.counts.evaluations
        ))
        .into());
    }
    Ok(())
}

/// The printed summary (of a search with a best layout).
fn table(r: &OptimizeReport, study: &Study, criterion: Criterion) -> String {
    use std::fmt::Write;
    let s = &r.settings;
    let Some(best) = &r.best else {
        return String::new();
    };
    let mut t = String::new();
    let _ = writeln!(
        t,
        "optimize {} ({}imised) on study {}: {} pair(s), method {}, seed {}, {} start(s), budget {}",
        s.criterion,
        if s.sense == "max" { "max" } else { "min" },
        study.name,
        s.pairs,
        s.method,
        s.seed,
        s.starts,
        s.budget
    );
    let _ = writeln!(
        t,
        "  {} evaluations ({} failed, {} distinct layouts) in {:.2} s",
        r.counts.evaluations, r.counts.failed, r.counts.distinct_layouts, r.timing.seconds
    );
    let a: Vec<String> = best.placement.iter().map(|a| format!("{a:.6}")).collect();
    let _ = writeln!(t, "  best layout   a = {} m", a.join(", "));
    let _ = writeln!(t, "  {:<13} {:.9e}", criterion.column(), best.value);
    let _ = writeln!(t, "  mode  frequency (Hz)  bare beam (Hz)  change");
    for (k, (f, f0)) in best
        .frequencies_hz
        .iter()
        .zip(&best.bare_frequencies_hz)
        .enumerate()
    {
        let _ = writeln!(
            t,
            "  {:>4}  {:>14.4}  {:>14.4}  {:>+6.2} %",
            k + 1,
            f,
            f0,
            100.0 * (f / f0 - 1.0)
        );
    }
    if let Some(m) = &best.metrics {
        let _ = writeln!(
            t,
            "  closed loop ({}): J_vib {:.4e} J s, J_res {:.4e} J s, J_qs {:.4e} J s",
            s.controller.as_deref().unwrap_or("?"),
            m.j_vib,
            m.j_res,
            m.j_qs
        );
        let _ = writeln!(
            t,
            "    tracking error RMS {:.4e} rad, max {:.4e} rad, final {:.4e} rad; settling {:.4} s",
            m.rms_error_rad, m.max_error_rad, m.final_error_rad, m.settling_time_s
        );
        let _ = writeln!(
            t,
            "    peak torque {:.4} N m, peak voltage {:.2} V, residual tip {:.4e} m, loop spectral radius {:.6}{}",
            m.peak_torque_nm,
            m.peak_voltage_v,
            m.residual_tip_m,
            m.loop_spectral_radius,
            m.loop_spectral_radius_after_stop
                .map(|r| format!(" (after the stop {r:.6})"))
                .unwrap_or_default()
        );
    }
    t.trim_end().to_string()
}
