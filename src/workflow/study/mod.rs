//! The whole method on one study in one folder (`sfm-place study`): modes, the one- and
//! two-pair sweeps, the trade-off between criteria, the optimisers under every criterion,
//! closed-loop runs of the composite controller against sliding mode alone, the sensitivity
//! of the chosen layout to the uncertain inputs, and a report (`report.md`, `report.html`).
//!
//! Everything is computed by the library's own parts: [`ModesReport`], [`run_sweep`] with
//! [`CriteriaEvaluator`], [`pareto_front`], [`optimise`], [`evaluate`],
//! [`SimulationReport`]; this module only chains them and collects a [`StudySummary`]
//! (`summary.json`), from which the report is written ([`crate::report`]).
//!
//! Folder layout (`out_dir`):
//!
//! | path | content |
//! |---|---|
//! | `modes/` | `modes.csv`, `mode_shapes.csv`, `modes.png` of the study's layout |
//! | `sweep-1pair/` | one pair on the fine grid: frequencies, `max_freq`, `j_vib` |
//! | `sweep-2pair/` | two pairs: frequencies, `max_freq`, `j_vib`, `j_res`, `controllability`, maps |
//! | `pareto.csv`, `pareto.png` | the non-dominated layouts of the two-pair grid |
//! | `optimize.csv` | the optimisers' best layout per criterion |
//! | `closed_loop.csv` | composite against SMC at the chosen layouts |
//! | `simulation.png` | the `simulate` figure at the J_vib optimum, composite against SMC |
//! | `sensitivity.csv` | the chosen layouts under changed inputs |
//! | `summary.json`, `report.md`, `report.html`, `study.resolved.toml` | |
//!
//! The controllability index needs modal damping ζ > 0. When the study is undamped
//! (the reference study), that one column is computed with ζ_c = 1 % (the value of
//! `studies/paper-damped.toml`) and the report says so; every other quantity uses the
//! study's own damping.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use crate::config::study_to_toml;
use crate::error::{Error, Result};
use crate::model::{ControllerKind, Layout, Study};
use crate::output::{
    create_output_dir, run_sweep, write_atomic, CsvTable, SweepOptions, SweepSummary,
    REJECTED_EXAMPLES,
};
use crate::placement::{
    check_loop, CriteriaEvaluator, Criterion, Evaluation, Grid, Sense, SweepSpec, SweepTable,
    CLOSED_LOOP_FAILED_PREFIX, INVALID_PREFIX,
};
use crate::sim::remedy;
use crate::workflow::sensitivity::sensitivity;
use crate::workflow::{evaluate_checked, EvalWorkspace};
use crate::workflow::{FrequencyMethod, ModesReport};
use crate::workflow::{SimulationReport, MAX_ROWS};

mod correlation;
mod evaluators;
mod grid_search;
mod pareto_front;

pub(crate) use crate::output::{distance, find_row};
pub use crate::output::{
    ClosedLoopRun, FrontPoint, ModesSummary, NotRanked, OnePairSummary, OptimiseSummary,
    Parameters, ParetoFront, Point, Rejected, Software, StudyPlan, StudySummary, Tradeoff,
    TwoPairSummary,
};

/// The rejected closed-loop rows of a sweep table (status `closed loop failed: …` or
/// `invalid: …`), or `None` when there are none.
fn rejected_rows(stage: &str, controller: ControllerKind, table: &SweepTable) -> Option<Rejected> {
    let bad: Vec<usize> = (0..table.rows())
        .filter(|&r| {
            let st = &*table.status[r];
            st.starts_with(CLOSED_LOOP_FAILED_PREFIX) || st.starts_with(INVALID_PREFIX)
        })
        .collect();
    (!bad.is_empty()).then(|| Rejected {
        stage: stage.to_string(),
        controller: controller.to_string(),
        rejected: bad.len(),
        of: table.rows(),
        examples: bad
            .iter()
            .take(REJECTED_EXAMPLES)
            .map(|&r| (table.start(r).to_vec(), table.status[r].to_string()))
            .collect(),
    })
}

/// The stage note of a sweep whose every closed-loop row was rejected.
fn sweep_not_ranked(stage: &str, summary: &SweepSummary) -> Option<NotRanked> {
    let c = summary.report.closed_loop.as_ref()?;
    c.none_valid.then(|| {
        let reason = c.first_problem.clone().unwrap_or_default();
        NotRanked {
            stage: format!("{stage}: J_vib, J_res"),
            advice: remedy(&reason),
            reason,
        }
    })
}
pub use correlation::spearman;
use evaluators::WithControllability;
pub(crate) use evaluators::{damped, Counted};
pub(crate) use grid_search::grid_search;
use pareto_front::{best_points, front, front_of_finite, ok_rows, row_values};

/// The summary's parameters of `study` under `plan`.
fn parameters_of(study: &Study, plan: &StudyPlan) -> Parameters {
    {
        Parameters {
            beam_length_m: study.arm.beam.length,
            patch_length_m: study.arm.actuator.length,
            d31_m_per_v: study.arm.actuator.d31,
            max_voltage_v: study.arm.actuator.max_voltage,
            max_torque_nm: study.control.max_torque,
            tip_mass_kg: study.arm.tip.mass,
            damping_ratio: study.damping_ratio,
            controllability_zeta: plan.controllability_zeta,
            boundary: study.mesh.boundary.to_string(),
            elements: study.mesh.elements,
            modes: study.modes.count,
            plant_modes: study.modes.plant.max(study.modes.count),
            theta0_rad: study.trajectory.theta0,
            theta_end_rad: study.trajectory.theta_end,
            t_end_s: study.trajectory.t_end,
            duration_s: study.simulation.duration,
            step_s: study.simulation.step,
            control_rate_hz: study.simulation.control_rate,
            min_gap_m: study.min_gap,
            reference_placement: study.layout.starts().to_vec(),
        }
    }
}

/// Damping ratio of the controllability column when the study itself is undamped.
pub const CONTROLLABILITY_ZETA: f64 = 0.01;

/// Number of stages reported to a [`StudyProgress`].
pub const STAGES: usize = 7;

impl StudyPlan {
    /// The reference plan: one pair on 1 mm, two pairs on 5 mm, sensitivity on 10 mm,
    /// optimisers from a 20 mm grid.
    pub fn full(study: &Study) -> Self {
        StudyPlan {
            quick: false,
            one_pair_step_m: 0.001,
            two_pair_step_m: 0.005,
            sensitivity_step_m: 0.01,
            optimise_grid_step_m: 0.02,
            refine_budget_per_pair: 100,
            controllability_zeta: controllability_zeta(study),
        }
    }

    /// The quick plan: one pair on 5 mm, two pairs and sensitivity on 20 mm, optimisers from
    /// a 40 mm grid.
    pub fn quick(study: &Study) -> Self {
        StudyPlan {
            quick: true,
            one_pair_step_m: 0.005,
            two_pair_step_m: 0.02,
            sensitivity_step_m: 0.02,
            optimise_grid_step_m: 0.04,
            refine_budget_per_pair: 60,
            ..StudyPlan::full(study)
        }
    }
}

/// ζ of the controllability column: the study's, or [`CONTROLLABILITY_ZETA`] if it is 0.
pub fn controllability_zeta(study: &Study) -> f64 {
    if study.damping_ratio > 0.0 {
        study.damping_ratio
    } else {
        CONTROLLABILITY_ZETA
    }
}

/// What a caller sees of a running study (progress bars): the placement layer's
/// progress observer, which announces the study's stages
/// ([`crate::placement::Observer::stage`]) and counts their units. Called from worker
/// threads.
pub use crate::placement::Observer as StudyProgress;

/// The progress observer that shows nothing.
pub use crate::placement::Silent as NoProgress;

/// The closed-loop evaluations of a search that could not be ranked (failed, or outside
/// the physical limits: their `error`), listed as the sweeps' rejected rows are; `None`
/// for a frequency criterion or when every evaluation ranked.
fn rejected_evaluations(criterion: Criterion, history: &[Evaluation]) -> Option<Rejected> {
    let bad: Vec<&Evaluation> = history.iter().filter(|e| e.error.is_some()).collect();
    (criterion.is_closed_loop() && !bad.is_empty()).then(|| Rejected {
        stage: format!("optimisers: {criterion}"),
        controller: ControllerKind::Composite.to_string(),
        rejected: bad.len(),
        of: history.len(),
        examples: bad
            .iter()
            .take(REJECTED_EXAMPLES)
            .map(|e| {
                (
                    e.layout.starts().to_vec(),
                    e.error.clone().unwrap_or_default(),
                )
            })
            .collect(),
    })
}

/// Runs the optimiser (Nelder–Mead, `plan`'s starts and budget) on one criterion; with the
/// summary, the closed-loop evaluations it rejected (if any).
fn run_optimise(
    study: &Study,
    plan: &StudyPlan,
    criterion: Criterion,
    progress: &dyn StudyProgress,
) -> Result<(OptimiseSummary, Option<Rejected>)> {
    let t0 = Instant::now();
    let s = if criterion == Criterion::Controllability {
        damped(study, plan.controllability_zeta)
    } else {
        study.clone()
    };
    let search = grid_search(
        &s,
        criterion,
        plan.optimise_grid_step_m,
        plan.refine_budget_per_pair * 2,
        true,
        progress,
    )?;
    let res = &search.result;
    let failed = res.history.iter().filter(|e| e.error.is_some()).count();
    let rejected = rejected_evaluations(criterion, &res.history);
    let summary = OptimiseSummary {
        criterion: criterion.name().to_string(),
        sense: criterion.sense().as_str().to_string(),
        method: format!("grid {} mm + nelder-mead", 1e3 * plan.optimise_grid_step_m),
        grid_layouts: search.grid_layouts,
        budget: search.budget,
        evaluations: res.evaluations(),
        failed,
        best: search.best,
        grid_best: None,
        wall_s: t0.elapsed().as_secs_f64(),
    };
    Ok((summary, rejected))
}

/// The name of a chosen layout from the names of the choices that gave it: `study layout`,
/// `placement rule`, and criterion names (`optimum of max-freq, vibration-energy`).
fn layout_name(names: &[String]) -> String {
    let (fixed, crit): (Vec<&String>, Vec<&String>) = names
        .iter()
        .partition(|n| n.as_str() == "study layout" || n.as_str() == "placement rule");
    let mut parts: Vec<String> = fixed.into_iter().cloned().collect();
    if crit.len() == Criterion::ALL.len() {
        parts.push("optimum of every criterion".into());
    } else if !crit.is_empty() {
        parts.push(format!(
            "optimum of {}",
            crit.iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    parts.join(" = ")
}

/// The metrics of `controller` at `layout` with the study's settings, with the reason
/// when the run may not be ranked (unstable loop, outside `[limits]`); `Err` with the
/// status when the run has no metrics (the design or the run failed).
fn closed_loop(
    study: &Study,
    label: &str,
    layout: &Layout,
    controller: ControllerKind,
) -> std::result::Result<ClosedLoopRun, String> {
    let (metrics, validity) =
        evaluate_checked(study, layout, controller, &mut EvalWorkspace::new())
            .map_err(|e| format!("{CLOSED_LOOP_FAILED_PREFIX}{e}"))?;
    let rejected = match check_loop(&metrics) {
        Err(e) => Some(format!("{CLOSED_LOOP_FAILED_PREFIX}{e}")),
        Ok(()) if !validity.valid => Some(format!("{INVALID_PREFIX}{}", validity.summary())),
        Ok(()) => None,
    };
    Ok(ClosedLoopRun {
        layout: label.to_string(),
        placement: layout.starts().to_vec(),
        controller: controller.to_string(),
        metrics,
        rejected,
    })
}

/// Options of [`run_study`].
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// Output folder (created if missing).
    pub out_dir: PathBuf,
    /// Grids and budgets.
    pub plan: StudyPlan,
    /// The study file the run was started with (`--study`); `None` for the embedded
    /// reference study. Goes into the report's rerun command.
    pub study_file: Option<PathBuf>,
}

/// The command that writes `out_dir` again: `--study` (when a file was given), `--out` and
/// `--quick` (for the quick plan), in the binary's flag order (global flags first).
pub fn rerun_command(study_file: Option<&Path>, out_dir: &Path, quick: bool) -> String {
    let quote = |p: &Path| {
        let s = p.display().to_string();
        if s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,".contains(c))
        {
            s
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    let mut c = "cargo run --release --".to_string();
    if let Some(f) = study_file {
        c.push_str(&format!(" --study {}", quote(f)));
    }
    c.push_str(&format!(" --out {} study", quote(out_dir)));
    if quick {
        c.push_str(" --quick");
    }
    c
}

fn plot_sweep_files(summary: &SweepSummary, dir: &Path) -> Result<()> {
    crate::workflow::write_sweep_plots(summary, dir, false, None).map(|_| ())
}

/// Runs the whole chain on `study` into `opts.out_dir` (see the module docs) and returns
/// the summary also written to `summary.json`; `report.md` and `report.html` are written
/// from it.
///
/// A stage without any valid closed-loop run does not stop the study: its closed-loop
/// results are left out (`tradeoff` is `None`, a closed-loop criterion has no optimiser
/// row, a run without metrics is not in `closed_loop`), the stage is listed in
/// `not_ranked` with its cause and advice, and the rejected candidates in `rejected`.
///
/// Errors: bad study values for a stage (e.g. a layout that does not fit), I/O, and
/// numerical failures of a whole frequency stage (single failed layouts of a sweep are
/// recorded in its CSV and skipped).
pub fn run_study(
    study: &Study,
    opts: &StudyOptions,
    progress: &dyn StudyProgress,
) -> Result<StudySummary> {
    let clock = Instant::now();
    let plan = &opts.plan;
    let out = &opts.out_dir;
    let mut stage_seconds = Vec::new();
    let mut not_ranked: Vec<NotRanked> = Vec::new();
    let mut rejected: Vec<Rejected> = Vec::new();
    let mut stage_clock = Instant::now();
    let mut lap = |name: &str, list: &mut Vec<(String, f64)>| {
        list.push((name.to_string(), stage_clock.elapsed().as_secs_f64()));
        stage_clock = Instant::now();
    };
    // Check the evaluators before writing anything.
    let freq_criteria = [Criterion::MaxFreq, Criterion::VibrationEnergy];
    let one_eval = CriteriaEvaluator::new(
        study,
        study.modes.count,
        &freq_criteria,
        ControllerKind::Composite,
    )?;
    let two_eval = WithControllability {
        main: CriteriaEvaluator::new(
            study,
            study.modes.count,
            &[
                Criterion::MaxFreq,
                Criterion::VibrationEnergy,
                Criterion::ResidualVibration,
            ],
            ControllerKind::Composite,
        )?,
        damped: CriteriaEvaluator::new(
            &damped(study, plan.controllability_zeta),
            study.modes.count,
            &[Criterion::Controllability],
            ControllerKind::Composite,
        )?,
    };
    let one_spec = SweepSpec::new(1, plan.one_pair_step_m).with_mac(true);
    let two_spec = SweepSpec::new(2, plan.two_pair_step_m).with_mac(true);
    let one_grid = one_spec.grid(study)?;
    let two_grid = two_spec.grid(study)?;

    create_output_dir(out)?;
    write_atomic(
        &out.join("study.resolved.toml"),
        study_to_toml(study).as_bytes(),
    )?;

    // 1. Modes of the study's layout and of the bare beam.
    progress.stage(1, STAGES, "modes", 0);
    let modes_dir = out.join("modes");
    create_output_dir(&modes_dir)?;
    let modes = ModesReport::from_study(study, FrequencyMethod::Fe)?;
    modes.write_files(&modes_dir)?;
    let modes_summary = ModesSummary {
        boundary: study.mesh.boundary.to_string(),
        bare_hz: modes.bare_frequencies_hz.clone(),
        placement: study.layout.starts().to_vec(),
        patched_hz: modes.frequencies_hz.clone(),
    };
    lap("modes", &mut stage_seconds);

    // 2. One pair on the fine grid.
    progress.stage(2, STAGES, "one-pair sweep", one_grid.count());
    let sweep_opts = |dir: PathBuf| SweepOptions {
        out_dir: dir,
        ..Default::default()
    };
    let one_dir = out.join("sweep-1pair");
    let one = run_sweep(
        study,
        &one_spec,
        &Counted {
            inner: &one_eval,
            progress,
        },
        &sweep_opts(one_dir.clone()),
    )?;
    plot_sweep_files(&one, &one_dir)?;
    rejected.extend(rejected_rows(
        "one-pair sweep",
        ControllerKind::Composite,
        &one.table,
    ));
    not_ranked.extend(sweep_not_ranked("one-pair sweep", &one));
    let one_pair = OnePairSummary {
        step_m: plan.one_pair_step_m,
        rows: one.report.rows,
        failed: one.report.failed,
        local_maxima: one.report.local_maxima.clone().unwrap_or_default(),
        rule: one.report.placement_rule.clone(),
        best: best_points(&one),
    };
    lap("one-pair sweep", &mut stage_seconds);

    // 3. Two pairs: every criterion over the grid, and the Pareto sets.
    progress.stage(3, STAGES, "two-pair sweep", two_grid.count());
    let two_dir = out.join("sweep-2pair");
    let two = run_sweep(
        study,
        &two_spec,
        &Counted {
            inner: &two_eval,
            progress,
        },
        &sweep_opts(two_dir.clone()),
    )?;
    plot_sweep_files(&two, &two_dir)?;
    rejected.extend(rejected_rows(
        "two-pair sweep",
        ControllerKind::Composite,
        &two.table,
    ));
    not_ranked.extend(sweep_not_ranked("two-pair sweep", &two));
    let table = &two.table;
    // Every mode of the study against J_vib, then the criteria among themselves.
    let mode_columns: Vec<String> = (1..=study.modes.count)
        .map(|k| format!("f{k}_hz"))
        .collect();
    let pairs_of_columns: Vec<(&str, &str)> = std::iter::once(("max_freq", "j_vib"))
        .chain(mode_columns.iter().map(|c| (c.as_str(), "j_vib")))
        .chain([
            ("controllability", "j_vib"),
            ("j_vib", "j_res"),
            ("max_freq", "controllability"),
        ])
        .collect();
    let mut rank_correlation = BTreeMap::new();
    for (a, b) in pairs_of_columns {
        if let (Ok((_, v)), true) = (
            ok_rows(table, &[a, b]),
            table.column(a).is_some() && table.column(b).is_some(),
        ) {
            let x: Vec<f64> = v.iter().map(|r| r[0]).collect();
            let y: Vec<f64> = v.iter().map(|r| r[1]).collect();
            rank_correlation.insert(format!("{a}/{b}"), spearman(&x, &y));
        }
    }
    let rule_layout = one_pair
        .rule
        .as_ref()
        .filter(|r| r.feasible)
        .map(|r| r.placement.clone());
    let mut named = BTreeMap::new();
    for (name, placement) in [
        ("reference", Some(study.layout.starts().to_vec())),
        ("rule", rule_layout.clone()),
    ] {
        if let Some(r) = placement.and_then(|p| find_row(table, &p)) {
            named.insert(name.to_string(), row_values(table, r));
        }
    }
    let two_pair = TwoPairSummary {
        step_m: plan.two_pair_step_m,
        rows: two.report.rows,
        failed: two.report.failed,
        wall_s: two.report.timing.as_ref().map_or(0.0, |t| t.wall_s),
        best: best_points(&two),
        rank_correlation,
        named,
    };
    let closed_loop_ranks = !ok_rows(table, &["j_vib"])?.0.is_empty();
    let pareto = if closed_loop_ranks {
        vec![
            front(table, &[("max_freq", Sense::Max), ("j_vib", Sense::Min)])?,
            front(
                table,
                &[
                    ("max_freq", Sense::Max),
                    ("j_vib", Sense::Min),
                    ("controllability", Sense::Max),
                ],
            )?,
        ]
    } else {
        // Over what exists: the frequency criterion against controllability, on the rows
        // whose frequency columns are kept.
        vec![front_of_finite(
            table,
            &[("max_freq", Sense::Max), ("controllability", Sense::Max)],
        )?]
    };
    let tradeoff = match tradeoff(table, &two_pair) {
        Ok(t) => Some(t),
        Err(e) => {
            let reason = e.to_string();
            not_ranked.push(NotRanked {
                stage: "two-pair sweep: trade-off of max_freq against J_vib".into(),
                advice: remedy(&reason),
                reason,
            });
            None
        }
    };
    write_pareto_csv(&out.join("pareto.csv"), pareto.last().expect("a front"))?;
    #[cfg(feature = "plot")]
    if closed_loop_ranks {
        crate::plot::report::plot_pareto(
            &out.join("pareto.png"),
            table,
            &pareto[0],
            &[
                ("study layout", study.layout.starts().to_vec()),
                ("placement rule", rule_layout.clone().unwrap_or_default()),
            ],
        )?;
    }
    lap("two-pair sweep", &mut stage_seconds);

    // 4. The optimisers under every criterion.
    let per = Grid::new(&study.arm, plan.optimise_grid_step_m, 2, study.min_gap)?.count()
        + 2 * plan.refine_budget_per_pair as u64;
    progress.stage(4, STAGES, "optimisers", per * Criterion::ALL.len() as u64);
    let mut optimised = Vec::new();
    for c in Criterion::ALL {
        match run_optimise(study, plan, c, progress) {
            Ok((mut s, bad)) => {
                s.grid_best = two_pair.best.get(c.column()).cloned();
                optimised.push(s);
                rejected.extend(bad);
            }
            Err(e) if c.is_closed_loop() => {
                let reason = e.to_string();
                not_ranked.push(NotRanked {
                    stage: format!("optimisers: {c}"),
                    advice: remedy(&reason),
                    reason,
                });
            }
            Err(e) => return Err(e),
        }
    }
    write_optimise_csv(&out.join("optimize.csv"), &optimised)?;
    lap("optimisers", &mut stage_seconds);

    // 5. Closed loop at the chosen layouts: composite against SMC alone.
    let mut chosen: Vec<(String, Vec<f64>)> =
        vec![("study layout".to_string(), study.layout.starts().to_vec())];
    if let Some(r) = &rule_layout {
        chosen.push(("placement rule".into(), r.clone()));
    }
    for o in &optimised {
        chosen.push((o.criterion.clone(), o.best.placement.clone()));
    }
    // Layouts closer than 0.5 mm are the same layout: one run under all its names.
    let mut groups: Vec<(Vec<String>, Vec<f64>)> = Vec::new();
    for (name, p) in chosen {
        match groups
            .iter_mut()
            .find(|(_, q)| q.len() == p.len() && distance(q, &p) < 5e-4)
        {
            Some((names, _)) => names.push(name),
            None => groups.push((vec![name], p)),
        }
    }
    let distinct: Vec<(String, Vec<f64>)> = groups
        .into_iter()
        .map(|(names, p)| (layout_name(&names), p))
        .collect();
    let jobs: Vec<(String, Vec<f64>, ControllerKind)> = distinct
        .iter()
        .flat_map(|(n, p)| {
            [ControllerKind::Composite, ControllerKind::Smc]
                .into_iter()
                .map(move |c| (n.clone(), p.clone(), c))
        })
        .collect();
    progress.stage(5, STAGES, "closed-loop runs", jobs.len() as u64);
    let outcomes: Vec<std::result::Result<ClosedLoopRun, String>> = jobs
        .par_iter()
        .map(|(n, p, c)| {
            let r = closed_loop(study, n, &Layout::new(p.clone()), *c);
            progress.advance(1);
            r
        })
        .collect();
    let mut closed_loop = Vec::new();
    for ctrl in [ControllerKind::Composite, ControllerKind::Smc] {
        let mut bad = Vec::new();
        let mut of = 0;
        for ((_, p, c), r) in jobs.iter().zip(&outcomes) {
            if *c != ctrl {
                continue;
            }
            of += 1;
            match r {
                Ok(run) => {
                    if let Some(why) = &run.rejected {
                        bad.push((p.clone(), why.clone()));
                    }
                }
                Err(why) => bad.push((p.clone(), why.clone())),
            }
        }
        if !bad.is_empty() {
            if bad.len() == of {
                not_ranked.push(NotRanked {
                    stage: format!("closed-loop runs: {ctrl}"),
                    advice: remedy(&bad[0].1),
                    reason: bad[0].1.clone(),
                });
            }
            rejected.push(Rejected {
                stage: "closed-loop runs".into(),
                controller: ctrl.to_string(),
                rejected: bad.len(),
                of,
                examples: bad.into_iter().take(REJECTED_EXAMPLES).collect(),
            });
        }
    }
    closed_loop.extend(outcomes.into_iter().filter_map(|r| r.ok()));
    write_closed_loop_csv(&out.join("closed_loop.csv"), &closed_loop)?;
    // The time history at the vibration-energy optimum, composite against SMC, drawn by
    // the `simulate` command's figure.
    let optimum = distinct
        .iter()
        .find(|(n, _)| n.contains("vibration-energy") || n.contains("every criterion"))
        .unwrap_or(&distinct[0]);
    let at_optimum = Study {
        layout: Layout::new(optimum.1.clone()),
        ..study.clone()
    };
    match SimulationReport::run(
        &at_optimum,
        ControllerKind::Composite,
        Some(ControllerKind::Smc),
        MAX_ROWS,
    ) {
        Ok(sim) => {
            #[cfg(feature = "plot")]
            crate::plot::simulate::plot(&sim, &out.join("simulation.png"))?;
            #[cfg(not(feature = "plot"))]
            let _ = sim;
        }
        Err(e) => {
            let reason = format!("{CLOSED_LOOP_FAILED_PREFIX}{e}");
            not_ranked.push(NotRanked {
                stage: "closed-loop runs: simulation.png".into(),
                advice: remedy(&reason),
                reason,
            });
        }
    }
    lap("closed-loop runs", &mut stage_seconds);

    // 6. Sensitivity of the chosen layouts.
    let sens = sensitivity(study, plan, progress)?;
    if let Some(r) = sens.iter().find(|r| r.j_vib_best.is_none()) {
        let reason = format!(
            "variant `{}` (and {} more): no valid closed-loop run for the J_vib optimum",
            r.variant,
            sens.iter().filter(|r| r.j_vib_best.is_none()).count() - 1
        );
        not_ranked.push(NotRanked {
            stage: "sensitivity: J_vib".into(),
            advice: remedy(
                not_ranked
                    .first()
                    .map_or(reason.as_str(), |n| n.reason.as_str()),
            ),
            reason,
        });
    }
    crate::workflow::sensitivity::write_csv(&out.join("sensitivity.csv"), &sens)?;
    lap("sensitivity", &mut stage_seconds);

    // 7. Summary and report.
    progress.stage(7, STAGES, "report", 0);
    let summary = StudySummary {
        software: Software {
            name: env!("CARGO_PKG_NAME").to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
        },
        study: study.name.clone(),
        command: rerun_command(opts.study_file.as_deref(), out, plan.quick),
        plan: plan.clone(),
        parameters: parameters_of(study, plan),
        wall_s: clock.elapsed().as_secs_f64(),
        stage_seconds,
        threads: rayon::current_num_threads(),
        modes: modes_summary,
        one_pair,
        two_pair,
        pareto,
        tradeoff,
        optimise: optimised,
        closed_loop,
        sensitivity: sens,
        not_ranked,
        rejected,
    };
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::Numerical(format!("summary does not serialise: {e}")))?;
    write_atomic(&out.join("summary.json"), json.as_bytes())?;
    let doc = crate::report::document(&summary);
    write_atomic(&out.join("report.md"), doc.to_markdown().as_bytes())?;
    let html = doc.to_html(out)?;
    write_atomic(&out.join("report.html"), html.as_bytes())?;
    Ok(summary)
}

/// Frequency-based against closed-loop placement on the two-pair grid.
fn tradeoff(table: &SweepTable, two: &TwoPairSummary) -> Result<Tradeoff> {
    let get = |c: &str| {
        two.best.get(c).cloned().ok_or_else(|| {
            // Say why: the first row that is not `ok` (e.g. every closed loop failed).
            let cause = table
                .status
                .iter()
                .find(|s| *s != "ok")
                .map(|s| format!("; first row not ok: {s}"))
                .unwrap_or_default();
            Error::Numerical(format!(
                "no valid layout of the two-pair sweep has `{c}`{cause}"
            ))
        })
    };
    let mf = get("max_freq")?;
    let jv = get("j_vib")?;
    let jc = table
        .column("j_vib")
        .ok_or_else(|| Error::Numerical("sweep has no column `j_vib`".into()))?;
    let j_at = find_row(table, &mf.placement)
        .map(|r| table.value(r, jc))
        .unwrap_or(f64::NAN);
    let loss = |j: f64| 100.0 * (j / jv.value - 1.0);
    let named = |n: &str| two.named.get(n).and_then(|m| m.get("j_vib")).copied();
    Ok(Tradeoff {
        j_vib_at_max_freq_best: j_at,
        j_vib_loss_of_max_freq_best_percent: loss(j_at),
        layout_distance_m: distance(&mf.placement, &jv.placement),
        rule_j_vib: named("rule"),
        rule_j_vib_loss_percent: named("rule").map(loss),
        reference_j_vib: named("reference"),
        reference_j_vib_loss_percent: named("reference").map(loss),
        max_freq_best: mf,
        j_vib_best: jv,
    })
}

fn write_pareto_csv(path: &Path, front: &ParetoFront) -> Result<()> {
    let cols: Vec<String> = front
        .layouts
        .first()
        .map(|p| p.values.keys().cloned().collect())
        .unwrap_or_default();
    let mut t = CsvTable::new(
        ["a1_m", "a2_m"]
            .into_iter()
            .map(String::from)
            .chain(cols.iter().cloned()),
    );
    for p in &front.layouts {
        let mut v = p.placement.clone();
        v.extend(cols.iter().map(|c| p.values[c]));
        t.push_f64(&v);
    }
    t.write(path)
}

fn write_optimise_csv(path: &Path, runs: &[OptimiseSummary]) -> Result<()> {
    let mut t = CsvTable::new([
        "criterion",
        "sense",
        "a1_m",
        "a2_m",
        "value",
        "grid_a1_m",
        "grid_a2_m",
        "grid_value",
        "evaluations",
        "failed",
    ]);
    for r in runs {
        let g = r.grid_best.as_ref();
        let f = |v: Option<f64>| v.map(crate::output::format_f64).unwrap_or_default();
        t.push_record([
            r.criterion.clone(),
            r.sense.clone(),
            f(r.best.placement.first().copied()),
            f(r.best.placement.get(1).copied()),
            f(Some(r.best.value)),
            f(g.and_then(|g| g.placement.first().copied())),
            f(g.and_then(|g| g.placement.get(1).copied())),
            f(g.map(|g| g.value)),
            r.evaluations.to_string(),
            r.failed.to_string(),
        ]);
    }
    t.write(path)
}

fn write_closed_loop_csv(path: &Path, runs: &[ClosedLoopRun]) -> Result<()> {
    let mut t = CsvTable::new([
        "layout",
        "a1_m",
        "a2_m",
        "controller",
        "j_vib",
        "j_res",
        "rms_error_rad",
        "final_error_rad",
        "residual_tip_m",
        "settling_time_s",
        "rms_tip_m",
        "peak_torque_nm",
        "peak_voltage_v",
        "control_energy_v2s",
        "saturation_fraction",
        "loop_spectral_radius",
    ]);
    for r in runs {
        let m = &r.metrics;
        let f = crate::output::format_f64;
        let p = &r.placement;
        t.push_record([
            r.layout.clone(),
            p.first().map_or(String::new(), |v| f(*v)),
            p.get(1).map_or(String::new(), |v| f(*v)),
            r.controller.clone(),
            f(m.j_vib),
            f(m.j_res),
            f(m.rms_error_rad),
            f(m.final_error_rad),
            f(m.residual_tip_m),
            f(m.settling_time_s),
            f(m.rms_tip_m),
            f(m.peak_torque_nm),
            f(m.peak_voltage_v),
            f(m.control_energy_v2s),
            f(m.saturation_fraction),
            f(m.loop_spectral_radius),
        ]);
    }
    t.write(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejected_evaluations_works() {
        let eval = |i: usize, a2: f64, error: Option<&str>| Evaluation {
            index: i,
            start: 0,
            layout: Layout::new(vec![0.0, a2]),
            value: if error.is_some() { f64::INFINITY } else { 1e-4 },
            error: error.map(str::to_string),
            seconds: 0.0,
            elapsed: 0.0,
            best_so_far: 1e-4,
            replayed: false,
        };
        let bad = "invalid: peak tracking error 0.138 rad > 0.100 rad (limits.max_peak_error)";
        let history: Vec<Evaluation> = (0..6)
            .map(|i| eval(i, 0.04 + 0.01 * i as f64, (i % 2 == 1).then_some(bad)))
            .collect();
        let r = rejected_evaluations(Criterion::ResidualVibration, &history).unwrap();
        assert_eq!(r.stage, "optimisers: residual-vibration");
        assert_eq!((r.rejected, r.of), (3, 6));
        // The first rejected ones, in history order, with their reasons.
        assert_eq!(r.examples.len(), 3.min(REJECTED_EXAMPLES));
        assert_eq!(r.examples[0], (vec![0.0, 0.05], bad.to_string()));
        assert_eq!(r.examples[1].0, vec![0.0, 0.07]);
        // A frequency criterion's failures are not closed-loop rejections; none failed: none.
        assert!(rejected_evaluations(Criterion::MaxFreq, &history).is_none());
        let ok: Vec<Evaluation> = history.into_iter().filter(|e| e.error.is_none()).collect();
        assert!(rejected_evaluations(Criterion::ResidualVibration, &ok).is_none());
    }

    #[test]
    fn spearman_works() {
        // Hand-computed with ties: ranks x = (0, 1.5, 1.5, 3), y = (0, 2, 1, 3);
        // ρ = 4.5 / √(4.5 · 5) = 3/√10.
        let r = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 3.0, 2.0, 4.0]);
        assert!((r - 3.0 / 10f64.sqrt()).abs() < 1e-12, "{r}");
        // Monotone transforms do not change it.
        let x = [0.3, 0.1, 0.7, 0.5, 0.9];
        let y: Vec<f64> = x.iter().map(|v: &f64| v.exp()).collect();
        assert!((spearman(&x, &y) - 1.0).abs() < 1e-12);
        assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
    }

    #[test]
    fn rerun_command_works() {
        let out = Path::new("results/steel-long/study");
        assert_eq!(
            rerun_command(Some(Path::new("studies/steel-long.toml")), out, false),
            "cargo run --release -- --study studies/steel-long.toml --out results/steel-long/study study"
        );
        assert_eq!(
            rerun_command(None, Path::new("/tmp/q"), true),
            "cargo run --release -- --out /tmp/q study --quick"
        );
        // A path with a space or a quote is quoted for a POSIX shell.
        assert_eq!(
            rerun_command(Some(Path::new("my arm's.toml")), out, false),
            "cargo run --release -- --study 'my arm'\\''s.toml' --out results/steel-long/study study"
        );
    }

    #[test]
    fn layout_name_works() {
        let n = |v: &[&str]| layout_name(&v.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        assert_eq!(n(&["study layout"]), "study layout");
        assert_eq!(
            n(&["placement rule", "max-freq", "vibration-energy"]),
            "placement rule = optimum of max-freq, vibration-energy"
        );
        let all: Vec<&str> = Criterion::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(n(&all), "optimum of every criterion");
    }

    #[test]
    fn plans_work() {
        let study = Study::default();
        let (full, quick) = (StudyPlan::full(&study), StudyPlan::quick(&study));
        assert!(!full.quick && quick.quick);
        // Quick grids are coarser, and the quick two-pair grid is a subset of the full one
        // (the regression test relies on it).
        let ratio = quick.two_pair_step_m / full.two_pair_step_m;
        assert!((ratio - ratio.round()).abs() < 1e-9 && ratio > 1.0);
        // The reference study is undamped: the controllability column uses ζ_c.
        assert!((full.controllability_zeta - CONTROLLABILITY_ZETA).abs() < 1e-15);
        let damped = damped(&study, 0.02);
        assert!((controllability_zeta(&damped) - 0.02).abs() < 1e-15);
    }
}
