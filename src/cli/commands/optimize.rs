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

use clap::{Args, ValueEnum};
use sfm_place::config::Needs;
use sfm_place::model::{ControllerKind, Study};
use sfm_place::placement::{Criterion, REGISTRY};
use sfm_place::workflow::optimize::{
    self, OptimizePlan, OptimizeReport, OptimizeRequest, SearchMethod,
};
use sfm_place::Error;

use crate::cli::args::{ControllerArg, GlobalArgs, StudyOverrideArgs};
use crate::cli::progress::Bar;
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

impl From<MethodArg> for SearchMethod {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Grid => SearchMethod::Grid,
            MethodArg::NelderMead => SearchMethod::NelderMead,
            MethodArg::Pso => SearchMethod::Pso,
            MethodArg::Anneal => SearchMethod::Anneal,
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
    for note in optimize::notes(study, criterion) {
        ctx.note(note);
    }
    if criterion.is_closed_loop() {
        ctx.closed_loop_checks(&[controller], true);
    }

    // Every input is checked before anything is written.
    let request = OptimizeRequest {
        criterion,
        controller,
        pairs: args.pairs,
        weights: args.weights.clone(),
        starts: args.starts,
        step: args.step,
        method: args.method.into(),
        budget: args.budget,
        map_step: args.map_step,
        resolution: args.resolution,
        seed: args.seed,
    };
    let plan = OptimizePlan::new(study, &request)?.timed_from(clock);
    ctx.prepare_output()?;
    let bar = Bar::new(
        !ctx.quiet,
        "{msg} {bar:40} {pos}/{len} evaluations (≤ budget) [{elapsed_precise}]",
    )
    .with_message(format!("optimize {criterion}"))
    .clearing_when_short();
    let done = plan.run(&ctx.out, args.resume, &bar, &|line| ctx.say(line))?;
    let report = &done.report;
    if report.best.is_some() {
        ctx.say(table(report, study, criterion));
    }
    ctx.say(format!(
        "wrote {} to {}",
        done.written.join(", "),
        ctx.out.display()
    ));
    outcome(report)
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
        let first = report.history.iter().find_map(|e| e.error.as_deref());
        return Err(sfm_place::placement::all_failed(report.counts.evaluations, first).into());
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
