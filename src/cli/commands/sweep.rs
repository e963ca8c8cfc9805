//! `sfm-place sweep`: the exhaustive placement sweep (docs/simulation.md#grid-sweep, docs/formats.md#sweep-files).
//!
//! Every ordered, non-overlapping layout of `--pairs P` pairs with starts on the grid
//! `a = i·Δx` is evaluated by the library's [`SweepPlan`] (frequencies, the requested
//! criteria) in parallel, and written to `sweep.csv` (in candidate order, flushed
//! chunk by chunk), `sweep.json` (best layouts, local maxima, mode identity), plots and
//! `study.resolved.toml`. Ctrl-C stops the run between chunks with the finished rows saved
//! (exit status 130); `--resume` continues it. `--shard K/N` runs one slice of the
//! candidates; `sfm-place merge` joins the slices.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use super::modes::MethodArg;
use anyhow::Context as _;
use clap::Args;
use sfm_place::config::{Needs, Overrides};
use sfm_place::output::{
    sweep_stem, DigestSummary, MaximumKind, SweepDigest, SweepSummary, Timing,
};
use sfm_place::placement::{column_sense, is_frequency_column, Criterion, FrequencySolver, Sense};
use sfm_place::workflow::{write_sweep_plots, SweepPlan, SweepRequest, FULL_CSV_LIMIT};

use crate::cli::args::{BoundaryArg, ControllerArg, FeedbackArg, GlobalArgs};
use crate::cli::Context;

/// Set by Ctrl-C; the sweep checks it between chunks.
static CANCEL: AtomicBool = AtomicBool::new(false);

/// Flags of `sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Number of pairs P placed on the grid (≥ 1).
    #[arg(long, value_name = "P", allow_hyphen_values = true)]
    pub pairs: usize,
    /// Grid step Δx of the pair starts, in m (or with a unit: `5mm`).
    #[arg(long, value_name = "DX", default_value = "0.005", value_parser = parse_length, allow_hyphen_values = true)]
    pub step: f64,
    /// Criteria columns besides the frequencies, comma separated: max-freq,
    /// controllability, vibration-energy, residual-vibration.
    #[arg(long, value_name = "C1,C2,…", value_delimiter = ',', value_parser = parse_criterion)]
    pub criteria: Vec<Criterion>,
    /// Controller of the closed-loop criteria (vibration-energy, residual-vibration).
    #[arg(long, value_enum, default_value_t = ControllerArg::Composite)]
    pub controller: ControllerArg,
    /// Continue the sweep in --out: keep its finished rows, evaluate the rest.
    #[arg(long)]
    pub resume: bool,
    /// Only slice K of N of the candidates (1 ≤ K ≤ N); writes sweep.shard-K-of-N.csv/json.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// Also write the plots as SVG.
    #[arg(long)]
    pub svg: bool,
    /// Skip the mode-identity check (no mode shapes sampled, no mac_f* columns).
    #[arg(long)]
    pub no_mac: bool,
    /// How the frequency columns (and the MAC shapes) are computed: `exact` (transfer
    /// matrices with a certified mode count, warm-started from the previous candidate; the
    /// default) or `fe` (finite elements, mesh.elements elements; the cross-check).
    #[arg(long, value_enum, default_value_t = MethodArg::Exact)]
    pub method: MethodArg,
    /// Candidates per flush to the CSV (the Ctrl-C and resume granularity); default:
    /// automatic.
    #[arg(long, value_name = "N")]
    pub chunk: Option<usize>,
    /// What to keep of the rows: `all` (the full `sweep.csv`) or `best:K` (the digest: the
    /// K best layouts per column, column statistics and the best value per pair position,
    /// in `sweep.digest.json`, `sweep.best.csv`, `sweep.marginal.csv`; no full CSV, no
    /// plots). Default: `all` up to 1,000,000 layouts on the grid, `best:100` above (e.g.
    /// three pairs at 1 mm), said on stderr.
    #[arg(long, value_name = "all|best:K", value_parser = parse_keep)]
    pub keep: Option<Keep>,
    /// Number of modes, i.e. frequency columns (overrides modes.count).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub modes: Option<usize>,
    /// Target number of beam elements (overrides mesh.elements).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub elements: Option<usize>,
    /// Root boundary condition of the frequency columns (overrides mesh.boundary).
    #[arg(long, value_enum)]
    pub boundary: Option<BoundaryArg>,
    /// What the controller of closed-loop criteria reads (overrides control.feedback).
    #[arg(long, value_enum)]
    pub feedback: Option<FeedbackArg>,
}

/// Parses a length in m, optionally with a unit `m` or `mm` (`0.005`, `5mm`).
pub fn parse_length(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let (num, scale) = if let Some(n) = t.strip_suffix("mm") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    match num.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v * scale),
        _ => Err(format!(
            "`{s}` is not a length; expected a number in m (e.g. 0.005) or with mm (5mm)"
        )),
    }
}

/// What a sweep keeps of its rows (`--keep`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// Every row, in `sweep.csv`.
    All,
    /// The digest with the K best rows per column.
    Best(usize),
}

/// Parses `all` or `best:K` (K ≥ 1).
pub fn parse_keep(s: &str) -> Result<Keep, String> {
    let t = s.trim();
    if t == "all" {
        return Ok(Keep::All);
    }
    match t.strip_prefix("best:").map(|k| k.trim().parse::<usize>()) {
        Some(Ok(k)) if k >= 1 => Ok(Keep::Best(k)),
        _ => Err(format!(
            "`{s}` is not a keep mode; expected `all` or `best:K` with K ≥ 1, e.g. best:100"
        )),
    }
}

/// Parses a criterion name (`max-freq`, …).
pub fn parse_criterion(s: &str) -> Result<Criterion, String> {
    s.trim().parse::<Criterion>().map_err(|e| match e {
        sfm_place::Error::Parameter { reason, .. } => reason,
        other => other.to_string(),
    })
}

/// Parses `K/N` with 1 ≤ K ≤ N.
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("`{s}` is not a shard; expected K/N with 1 ≤ K ≤ N, e.g. 3/8");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if k == 0 || k > n {
        return Err(format!("shard {k}/{n}: need 1 ≤ K ≤ N"));
    }
    Ok((k, n))
}

/// Runs `sweep`.
pub fn run(global: &GlobalArgs, args: &SweepArgs) -> anyhow::Result<()> {
    let overrides = Overrides {
        placement: None,
        elements: args.elements,
        boundary: args.boundary.map(Into::into),
        modes: args.modes,
        feedback: args.feedback.map(Into::into),
    };
    let closed_loop = args.criteria.iter().any(|c| c.is_closed_loop());
    let ctx = Context::new(global, &overrides, Needs::for_criteria(closed_loop))?;
    let study = &ctx.study;
    // The closed-loop columns ignore `mesh.boundary = "hub"`: said once, and in sweep.json.
    let note = sfm_place::workflow::boundary_note(study).filter(|_| closed_loop);
    if let Some(n) = &note {
        ctx.note(n);
    }
    if closed_loop {
        ctx.closed_loop_checks(&[args.controller.into()], true);
    }
    // Check everything before writing anything: bad input leaves no output behind.
    let request = SweepRequest {
        pairs: args.pairs,
        step: args.step,
        criteria: args.criteria.clone(),
        controller: args.controller.into(),
        method: match args.method {
            MethodArg::Fe => FrequencySolver::Fe,
            MethodArg::Exact => FrequencySolver::Exact,
        },
        mac: !args.no_mac,
        chunk: args.chunk,
        resume: args.resume,
        shard: args.shard,
    };
    let plan = SweepPlan::new(study, &request)?;
    plan.check_resume(study, &ctx.out)?;
    // Files are put in place on a thread of their own: the study file while the sweep
    // runs, the summary and the maps while the maps are drawn.
    let commits = ctx.prepare_output_queued()?;

    install_ctrlc()?;
    let bar = crate::cli::progress::Bar::new(
        !ctx.quiet,
        "{bar:40} {pos}/{len} layouts  {per_sec}  ETA {eta}",
    );
    let grid = plan.grid();
    ctx.say(format!(
        "sweep of {} pair{} at step {} mm on study `{}`: {} layouts{}, {} thread{}",
        grid.pairs(),
        if grid.pairs() == 1 { "" } else { "s" },
        grid.step() * 1e3,
        study.name,
        plan.layouts(),
        match args.shard {
            Some((k, n)) => format!(" (shard {k}/{n} of {})", grid.count()),
            None => String::new(),
        },
        rayon::current_num_threads(),
        if rayon::current_num_threads() == 1 {
            ""
        } else {
            "s"
        },
    ));
    let keep = match args.keep {
        Some(keep) => keep,
        None => match plan.default_keep() {
            Some(k) => {
                eprintln!(
                    "note: {} layouts on the grid (more than {}): keeping the digest (--keep best:{k}) instead of every row; pass --keep all for the full CSV",
                    grid.count(),
                    FULL_CSV_LIMIT
                );
                Keep::Best(k)
            }
            None => Keep::All,
        },
    };
    if let Keep::Best(k) = keep {
        return match plan.run_digest(study, &ctx.out, k, Some(&bar), Some(&CANCEL)) {
            Ok(d) => {
                commits.finish()?;
                if !ctx.quiet {
                    print_digest(&d);
                    outln!(
                        "wrote {}, {}, {}, study.resolved.toml to {}",
                        file_name(&d.json_path),
                        file_name(&d.best_path),
                        file_name(&d.marginal_path),
                        ctx.out.display()
                    );
                }
                Ok(())
            }
            Err(sfm_place::Error::Interrupted) => {
                let json = ctx
                    .out
                    .join(format!("{}.digest.json", sweep_stem(args.shard)));
                let done = SweepDigest::read(&json).map(|d| d.done).unwrap_or(0);
                eprintln!(
                    "interrupted: {done} of {} layouts are folded into {}",
                    plan.layouts(),
                    json.display()
                );
                eprintln!("resume with: {}", resume_command());
                Err(sfm_place::Error::Interrupted.into())
            }
            Err(e) => Err(e.into()),
        };
    }
    let run = plan.run(study, &ctx.out, Some(&bar), Some(&CANCEL), Some(&commits));
    let summary = match run {
        Ok(s) => s,
        Err(sfm_place::Error::Interrupted) => {
            let csv = ctx.out.join(format!("{}.csv", sweep_stem(args.shard)));
            let rows = std::fs::read_to_string(&csv)
                .map(|t| t.lines().count().saturating_sub(1))
                .unwrap_or(0);
            eprintln!(
                "interrupted: {rows} of {} layouts are saved in {}",
                plan.layouts(),
                csv.display()
            );
            eprintln!("resume with: {}", resume_command());
            return Err(sfm_place::Error::Interrupted.into());
        }
        Err(e) => return Err(e.into()),
    };
    let mut summary = summary;
    if let Some(n) = note {
        summary.report.notes.push(n);
        summary.report.queue(&commits, &summary.json_path)?;
    }
    let plots = write_sweep_plots(&summary, &ctx.out, args.svg, Some(&commits))?;
    commits.finish()?;
    if !ctx.quiet {
        print_summary(&summary);
        print_written(&summary, &plots, &ctx.out, true);
    }
    let outcome = closed_loop_outcome(&summary.report);
    // The process ends next, and the system takes the table's memory back at once;
    // dropping it would give it back a call at a time (about a millisecond for 50,000
    // rows, with every thread's address translations flushed each time).
    std::mem::forget(summary);
    outcome
}

/// Says on stderr how the closed-loop evaluations went when some were not valid, and
/// errors with [`sfm_place::Error::NoValidClosedLoop`] (exit status 3) when none was (not
/// for a shard, whose slice is partial).
pub fn closed_loop_outcome(report: &sfm_place::output::SweepReport) -> anyhow::Result<()> {
    let Some(c) = &report.closed_loop else {
        return Ok(());
    };
    if c.failed + c.invalid > 0 {
        eprintln!(
            "warning: closed loop: {} valid, {} failed, {} outside the physical limits ([limits]) of {} rows; first: {}",
            c.valid,
            c.failed,
            c.invalid,
            report.rows,
            c.first_problem.as_deref().unwrap_or("")
        );
    }
    if c.none_valid && report.shard.is_none() {
        return Err(sfm_place::Error::NoValidClosedLoop {
            candidates: report.rows,
            failed: c.failed,
            invalid: c.invalid,
            first: c.first_problem.clone().unwrap_or_default(),
        }
        .into());
    }
    Ok(())
}

/// Ctrl-C once: stop between chunks with the rows saved. Twice: exit at once (the CSV
/// holds every flushed chunk; `--resume` drops a partial last line).
fn install_ctrlc() -> anyhow::Result<()> {
    ctrlc::set_handler(|| {
        if CANCEL.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\nstopping after the current chunk (Ctrl-C again to stop at once)…");
    })
    .context("installing the Ctrl-C handler")
}

/// The command line of this run with `--resume` added (shell-quoted where needed).
fn resume_command() -> String {
    let mut words: Vec<String> = std::env::args().collect();
    if !words.iter().any(|w| w == "--resume") {
        words.push("--resume".into());
    }
    words
        .iter()
        .map(|w| {
            if !w.is_empty()
                && w.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b"-_./,=:".contains(&b))
            {
                w.clone()
            } else {
                format!("'{}'", w.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Formats a value of column `name` with its unit.
fn value_text(name: &str, v: f64) -> String {
    if is_frequency_column(name) {
        format!("{v:.4} Hz")
    } else if name == "max_freq" {
        format!("{v:.6}")
    } else if name.starts_with("j_") {
        format!("{v:.4e} J s")
    } else {
        format!("{v:.4e}")
    }
}

fn starts_text(a: &[f64]) -> String {
    let parts: Vec<String> = a.iter().map(|x| format!("{x:.3}")).collect();
    if parts.len() == 1 {
        format!("a = {} m", parts[0])
    } else {
        format!("a = ({}) m", parts.join(", "))
    }
}

/// Prints count, time, throughput, the best layout per column, for one pair the local
/// maxima and the placement rule, and the mode-identity check.
pub fn print_summary(summary: &SweepSummary) {
    let r = &summary.report;
    if let Some(t) = &r.timing {
        outln!("{}", timing_line(r.rows, t, r.failed));
    } else {
        outln!("{} layouts; {} failed", r.rows, r.failed);
    }
    let width = r.best.keys().map(String::len).max().unwrap_or(0);
    outln!("best layout per column:");
    for name in r.columns.iter().filter(|c| r.best.contains_key(*c)) {
        let b = &r.best[name];
        let sense = column_sense(name).unwrap_or(Sense::Max).as_str();
        outln!(
            "  {name:<width$}  {sense} {:>16}  at {}",
            value_text(name, b.value),
            starts_text(&b.placement)
        );
    }
    if let Some(detail) = &r.local_maxima_detail {
        outln!("local maxima along a:");
        for name in r.columns.iter().filter(|c| detail.contains_key(*c)) {
            let list: Vec<String> = detail[name]
                .iter()
                .map(|m| {
                    format!(
                        "{:.3} m ({}, {})",
                        m.a_m,
                        match m.kind {
                            MaximumKind::End => "end",
                            MaximumKind::Interior => "interior",
                        },
                        value_text(name, m.value)
                    )
                })
                .collect();
            outln!(
                "  {name:<width$}  {}",
                if list.is_empty() {
                    "none".to_string()
                } else {
                    list.join("; ")
                }
            );
        }
    }
    if r.grid.pairs == 1 && r.shard.is_none() {
        match &r.placement_rule {
            Some(rule) => outln!(
                "placement rule (first pair where f1 peaks, second at the best interior local maximum of f2): a = {:.3}, {:.3} m{}",
                rule.placement[0],
                rule.placement[1],
                if rule.feasible {
                    String::new()
                } else {
                    " (not feasible: the two pairs would overlap)".to_string()
                }
            ),
            None => outln!(
                "placement rule: not applicable (needs f1 and an interior local maximum of f2)"
            ),
        }
    }
    if let Some(mi) = &r.mode_identity {
        let mins: Vec<String> = mi
            .min_mac
            .iter()
            .map(|(k, v)| format!("{} {v:.4}", k.trim_end_matches("_hz")))
            .collect();
        if mi.checked == 0 {
            outln!("mode identity: no neighbouring layouts to compare");
        } else if mi.flags.is_empty() {
            outln!(
                "mode identity: MAC ≥ {} between all {} neighbouring layouts (lowest: {})",
                mi.threshold,
                mi.checked,
                mins.join(", ")
            );
        } else {
            outln!(
                "mode identity: {} flag{} with MAC < {} (lowest: {}); see mode_identity in sweep.json",
                mi.flags.len(),
                if mi.flags.len() == 1 { "" } else { "s" },
                mi.threshold,
                mins.join(", ")
            );
            for f in mi.flags.iter().take(5) {
                outln!(
                    "  {} between {} and {}: MAC {:.4}",
                    f.mode.trim_end_matches("_hz"),
                    starts_text(&f.previous),
                    starts_text(&f.placement),
                    f.mac
                );
            }
        }
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// `N layouts (E evaluated, R resumed) in T s: X layouts/s on K threads; F failed`.
fn timing_line(rows: impl std::fmt::Display, t: &Timing, failed: impl std::fmt::Display) -> String {
    format!(
        "{rows} layouts ({} evaluated{}) in {:.2} s: {:.0} layouts/s on {} thread{}; {failed} failed",
        t.evaluated,
        if t.resumed_rows > 0 {
            format!(", {} resumed", t.resumed_rows)
        } else {
            String::new()
        },
        t.wall_s,
        t.layouts_per_s,
        t.threads,
        if t.threads == 1 { "" } else { "s" },
    )
}

/// Prints a digest: count, time, and per column its statistics and best layout.
pub fn print_digest(summary: &DigestSummary) {
    let d = &summary.digest;
    match &d.timing {
        Some(t) => outln!("{}", timing_line(d.done, t, d.failed)),
        None => outln!("{} layouts; {} failed", d.done, d.failed),
    }
    let width = d.columns.iter().map(|c| c.name.len()).max().unwrap_or(0);
    outln!("per column: range, mean, best layout:");
    for c in &d.columns {
        let (Some(lo), Some(hi), Some(mean)) = (c.min, c.max, c.mean) else {
            outln!("  {:<width$}  no finite values", c.name);
            continue;
        };
        let best = match c.best.first() {
            Some(b) => format!(
                "  {} {} at {}",
                c.sense,
                value_text(&c.name, b.value),
                starts_text(&b.placement)
            ),
            None => String::new(),
        };
        outln!(
            "  {:<width$}  [{}, {}] mean {}{best}",
            c.name,
            value_text(&c.name, lo),
            value_text(&c.name, hi),
            value_text(&c.name, mean)
        );
    }
}

/// Prints the files written.
pub fn print_written(
    summary: &SweepSummary,
    plots: &[std::path::PathBuf],
    out: &Path,
    with_study: bool,
) {
    let mut names: Vec<String> = [&summary.csv_path, &summary.json_path]
        .into_iter()
        .chain(plots)
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    if with_study {
        names.push("study.resolved.toml".into());
    }
    outln!("wrote {} to {}", names.join(", "), out.display());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_length_works() {
        assert!((parse_length("0.005").unwrap() - 0.005).abs() < 1e-18);
        assert!((parse_length("5mm").unwrap() - 0.005).abs() < 1e-18);
        assert!((parse_length("0.01 m").unwrap() - 0.01).abs() < 1e-18);
        assert!((parse_length("-1").unwrap() + 1.0).abs() < 1e-18);
        assert!(parse_length("five").is_err());
        assert!(parse_length("nan").is_err());
    }

    #[test]
    fn parse_shard_works() {
        assert_eq!(parse_shard("1/2"), Ok((1, 2)));
        assert_eq!(parse_shard(" 8/8"), Ok((8, 8)));
        assert!(parse_shard("3/2").is_err());
        assert!(parse_shard("0/2").is_err());
        assert!(parse_shard("2").is_err());
        assert!(parse_shard("a/b").is_err());
    }

    #[test]
    fn parse_keep_works() {
        assert_eq!(parse_keep("all"), Ok(Keep::All));
        assert_eq!(parse_keep("best:100"), Ok(Keep::Best(100)));
        assert!(parse_keep("best:0").is_err());
        assert!(parse_keep("best").is_err());
        assert!(parse_keep("top:3").is_err());
    }

    #[test]
    fn parse_criterion_works() {
        assert_eq!(parse_criterion("max-freq"), Ok(Criterion::MaxFreq));
        assert_eq!(parse_criterion("j_res"), Ok(Criterion::ResidualVibration));
        assert!(parse_criterion("fastest").unwrap_err().contains("unknown"));
    }
}
