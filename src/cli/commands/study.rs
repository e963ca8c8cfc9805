//! `sfm-place study`: the whole method on one study in one folder — modes, one- and
//! two-pair sweeps, the Pareto set of the criteria, the optimisers, closed-loop runs of
//! the composite controller against SMC, the sensitivity of the chosen layout, and
//! `report.md` / `report.html` (see [`sfm_place::workflow::run_study`]).
//!
//! The default output folder is `results/<study name>/study/` (the study writes its own
//! `sweep-1pair/`, `sweep-2pair/` subfolders, which must not replace the committed results
//! of `sfm-place sweep` in `results/<study name>/`).

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sfm_place::config::{Needs, Overrides};
use sfm_place::workflow::{run_study, StudyOptions, StudyPlan, StudyProgress};

use crate::cli::args::{FeedbackArg, GlobalArgs};
use crate::cli::Context;

/// Flags of `study`.
#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Coarse grids and small budgets (one pair on 5 mm, two pairs on 20 mm): a first look
    /// in seconds, and what the regression test runs.
    #[arg(long)]
    pub quick: bool,
    /// What the controller reads (overrides control.feedback).
    #[arg(long, value_enum)]
    pub feedback: Option<FeedbackArg>,
}

/// The progress bar of a study: one bar per stage, drawn on stderr when it is a terminal.
struct Bar(ProgressBar);

impl StudyProgress for Bar {
    fn stage(&self, index: usize, count: usize, name: &str, work: u64) {
        self.0.set_position(0);
        self.0.set_length(work);
        self.0.reset_elapsed();
        self.0.set_message(name.to_string());
        self.0.set_prefix(format!("{index}/{count}"));
    }

    fn advance(&self, n: u64) {
        self.0.inc(n);
    }
}

/// Runs `study`.
pub fn run(global: &GlobalArgs, args: &StudyArgs) -> anyhow::Result<()> {
    let mut ctx = Context::new(
        global,
        &Overrides {
            feedback: args.feedback.map(Into::into),
            ..Overrides::default()
        },
        Needs::ALL,
    )?;
    if global.out.is_none() {
        ctx.out = PathBuf::from("results").join(&ctx.study.name).join("study");
    }
    let study = &ctx.study;
    if let Some(note) = sfm_place::workflow::boundary_note(study) {
        ctx.note(note);
    }
    ctx.closed_loop_checks(&[sfm_place::model::ControllerKind::Composite], true);
    let plan = if args.quick {
        StudyPlan::quick(study)
    } else {
        StudyPlan::full(study)
    };
    ctx.say(format!(
        "study `{}`{} into {} on {} thread{}",
        study.name,
        if args.quick { " (quick)" } else { "" },
        ctx.out.display(),
        rayon::current_num_threads(),
        if rayon::current_num_threads() == 1 {
            ""
        } else {
            "s"
        }
    ));
    let bar = if !ctx.quiet && std::io::stderr().is_terminal() {
        let b = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template(
            "stage {prefix} {msg:<16} {wide_bar} {pos}/{len} {elapsed}",
        ) {
            b.set_style(style);
        }
        b.enable_steady_tick(std::time::Duration::from_millis(250));
        b
    } else {
        ProgressBar::hidden()
    };
    let progress = Bar(bar);
    let summary = run_study(
        study,
        &StudyOptions {
            out_dir: ctx.out.clone(),
            plan,
            study_file: global.study.clone(),
        },
        &progress,
    )?;
    progress.0.finish_and_clear();
    if !ctx.quiet {
        let ab = |p: &[f64]| {
            p.iter()
                .map(|v| format!("{v:.3}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        if let Some(r) = &summary.one_pair.rule {
            outln!(
                "placement rule (one-pair sweep): a = ({}) m",
                ab(&r.placement)
            );
        }
        if let Some(t) = &summary.tradeoff {
            outln!(
                "two pairs: best max_freq {:.5} at a = ({}) m; lowest J_vib {:.4e} J s at a = ({}) m; J_vib of the max_freq optimum {:+.1} %",
                t.max_freq_best.value,
                ab(&t.max_freq_best.placement),
                t.j_vib_best.value,
                ab(&t.j_vib_best.placement),
                t.j_vib_loss_of_max_freq_best_percent
            );
            if let Some(l) = t.rule_j_vib_loss_percent {
                outln!("J_vib of the rule's layout: {l:+.1} % against the best");
            }
        } else if let Some(b) = summary.two_pair.best.get("max_freq") {
            outln!(
                "two pairs: best max_freq {:.5} at a = ({}) m; J_vib ranks no layout",
                b.value,
                ab(&b.placement)
            );
        }
        outln!(
            "Pareto set ({}): {} layout(s){}",
            summary.pareto.first().map_or(String::new(), |f| f
                .objectives
                .iter()
                .map(|o| o.0.clone())
                .collect::<Vec<_>>()
                .join(", ")),
            summary.pareto.first().map_or(0, |f| f.layouts.len()),
            summary.pareto.get(1).map_or(String::new(), |f| format!(
                "; with controllability: {}",
                f.layouts.len()
            ))
        );
        outln!(
            "done in {:.1} s; report: {}",
            summary.wall_s,
            ctx.out.join("report.html").display()
        );
    }
    // The stages that could not rank: said on stderr (also with --quiet), exit status 3.
    for n in &summary.not_ranked {
        eprintln!(
            "warning: {}: no valid closed-loop run ({}); {}",
            n.stage, n.reason, n.advice
        );
    }
    if let Some(first) = summary.not_ranked.first() {
        return Err(sfm_place::Error::StagesNotRanked {
            stages: summary
                .not_ranked
                .iter()
                .map(|n| n.stage.clone())
                .collect::<Vec<_>>()
                .join(", "),
            first: format!("{}; {}", first.reason, first.advice),
        }
        .into());
    }
    Ok(())
}
