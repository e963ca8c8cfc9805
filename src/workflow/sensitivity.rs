//! Sensitivity of the chosen layouts to the uncertain inputs (part of `sfm-place study`).
//!
//! The study is changed one input at a time, relative to the study's own values — d31 by
//! ±20 %, the tip mass ×0 (no tip) and ×2, the modal damping ratio to 0, 1 % and 2 %, the
//! root boundary of the frequency model to the other of clamped/hub (a variant equal to the
//! study itself is skipped: for an arm without a tip mass both tip variants are) — and for
//! each variant the three choices of a layout are made again:
//!
//! - the placement rule, from a one-pair frequency scan on the study plan's one-pair grid
//!   (read off by [`SweepReport::from_table`], the sweep's own rule);
//! - the `max-freq` optimum of two pairs: grid search on the two-pair grid, refined by
//!   Nelder–Mead ([`Method::Grid`]);
//! - the `vibration-energy` (J_vib) optimum of two pairs: grid search on the plan's
//!   sensitivity grid, refined by Nelder–Mead.
//!
//! The closed-loop model is always built on the clamped modes with the hub angle as
//! its own coordinate (docs/model.md#assumed-modes): the free hub is in its dynamics
//! whatever `mesh.boundary` says, so the boundary variant changes the frequency-based
//! choices only. Variants run in parallel, each search
//! inside sequentially (one level of parallelism).

use std::path::Path;

use rayon::prelude::*;

use crate::error::Result;
use crate::model::{Boundary, ControllerKind, Layout, Study};
use crate::output::{format_f64, CsvTable, GridInfo, ReportContext, SensitivityRow, SweepReport};
use crate::placement::{
    sweep_rows, CriteriaEvaluator, Criterion, FrequencyEvaluator, Grid, Silent, SweepSpec,
    TableSink,
};
use crate::workflow::study::{distance, grid_search, Point, StudyPlan, StudyProgress, STAGES};

/// The variants of `study` (the study itself first, named `as given`).
pub fn variants(study: &Study) -> Vec<(String, String, Study)> {
    let mut v = vec![("as given".to_string(), "—".to_string(), study.clone())];
    let d31 = study.arm.actuator.d31;
    for (name, f) in [("d31 −20 %", 0.8), ("d31 +20 %", 1.2)] {
        let mut s = study.clone();
        s.arm.actuator.d31 = d31 * f;
        v.push((
            name.into(),
            format!("actuator.d31 = {:.4e} m/V", d31 * f),
            s,
        ));
    }
    let tip = study.arm.tip.mass;
    for f in [0.0, 2.0] {
        let m = tip * f;
        if (m - tip).abs() > 1e-12 * tip.max(1e-3) {
            let mut s = study.clone();
            s.arm.tip.mass = m;
            // Named by the value (×0 and ×2 of the study's own).
            v.push((format!("tip mass {m} kg"), format!("tip.mass = {m} kg"), s));
        }
    }
    for z in [0.0, 0.01, 0.02] {
        if (study.damping_ratio - z).abs() > 1e-12 {
            let s = Study {
                damping_ratio: z,
                ..study.clone()
            };
            v.push((
                format!("damping {} %", z * 100.0),
                format!("damping.ratio = {z}"),
                s,
            ));
        }
    }
    let other = match study.mesh.boundary {
        Boundary::Clamped => Boundary::Hub,
        Boundary::Hub => Boundary::Clamped,
    };
    let mut s = study.clone();
    s.mesh.boundary = other;
    v.push((
        format!("{other} boundary"),
        format!("mesh.boundary = \"{other}\""),
        s,
    ));
    v
}

/// The placement rule of a one-pair frequency scan of `study` on a grid of `step`.
fn rule_of(study: &Study, step: f64) -> Result<(Option<Vec<f64>>, bool)> {
    let grid = Grid::new(&study.arm, step, 1, study.min_gap)?;
    let eval = FrequencyEvaluator::new(study, study.modes.count)?;
    let spec = SweepSpec::new(1, step);
    let columns = spec.columns(&eval)?;
    let mut sink = TableSink::new(&grid, &columns);
    sweep_rows(
        &grid,
        (0, grid.count()),
        0,
        &spec,
        &eval,
        &mut sink,
        &Silent,
        None,
    )?;
    let table = sink.into_table();
    let report = SweepReport::from_table(
        &table,
        ReportContext {
            study: study.name.clone(),
            grid: GridInfo::new(&grid, study.min_gap),
            baseline: columns.baseline(&eval),
            shape_points: 0,
            timing: None,
            shard: None,
        },
    )?;
    Ok(match report.placement_rule {
        Some(r) => (Some(r.placement), r.feasible),
        None => (None, false),
    })
}

/// Grid search of `criterion` over two pairs on a grid of `step`, refined by Nelder–Mead
/// (sequential: the variants run in parallel).
fn grid_optimum(
    study: &Study,
    criterion: Criterion,
    step: f64,
    refine: usize,
    progress: &dyn StudyProgress,
) -> Result<Point> {
    Ok(grid_search(study, criterion, step, refine, false, progress)?.best)
}

/// Work units of [`sensitivity`] for a progress bar (an upper bound).
pub fn sensitivity_work(study: &Study, plan: &StudyPlan) -> u64 {
    let count = |step: f64| Grid::new(&study.arm, step, 2, study.min_gap).map_or(0, |g| g.count());
    let per = count(plan.two_pair_step_m)
        + count(plan.sensitivity_step_m)
        + 2 * 2 * plan.refine_budget_per_pair as u64;
    per * variants(study).len() as u64
}

/// Runs every variant (see the module docs); the first row is the study itself.
pub fn sensitivity(
    study: &Study,
    plan: &StudyPlan,
    progress: &dyn StudyProgress,
) -> Result<Vec<SensitivityRow>> {
    let vars = variants(study);
    progress.stage(6, STAGES, "sensitivity", sensitivity_work(study, plan));
    let refine = 2 * plan.refine_budget_per_pair;
    let rows: Vec<SensitivityRow> = vars
        .par_iter()
        .map(|(name, change, s)| -> Result<SensitivityRow> {
            let (rule, rule_feasible) = rule_of(s, plan.one_pair_step_m)?;
            let mf = grid_optimum(
                s,
                Criterion::MaxFreq,
                plan.two_pair_step_m,
                refine,
                progress,
            )?;
            // The closed-loop parts are left empty when no run of the variant is valid.
            let jv = grid_optimum(
                s,
                Criterion::VibrationEnergy,
                plan.sensitivity_step_m,
                refine,
                progress,
            )
            .ok();
            let j = CriteriaEvaluator::new(
                s,
                s.modes.count,
                &[Criterion::VibrationEnergy],
                ControllerKind::Composite,
            )?;
            let j_of = |p: &[f64]| j.value(Criterion::VibrationEnergy, &Layout::new(p.to_vec()));
            let j_vib_at_max_freq_best = j_of(&mf.placement).ok();
            let j_vib_at_rule = match (&rule, rule_feasible) {
                (Some(r), true) => j_of(r).ok(),
                _ => None,
            };
            Ok(SensitivityRow {
                variant: name.clone(),
                change: change.clone(),
                rule,
                rule_feasible,
                max_freq_best: mf,
                j_vib_best: jv,
                j_vib_at_max_freq_best,
                j_vib_at_rule,
                j_vib_best_shift_m: None,
                max_freq_best_shift_m: 0.0,
            })
        })
        .collect::<Result<_>>()?;
    let (j0, m0) = (
        rows[0].j_vib_best.as_ref().map(|p| p.placement.clone()),
        rows[0].max_freq_best.placement.clone(),
    );
    Ok(rows
        .into_iter()
        .map(|mut r| {
            r.j_vib_best_shift_m = match (&r.j_vib_best, &j0) {
                (Some(p), Some(q)) => Some(distance(&p.placement, q)),
                _ => None,
            };
            r.max_freq_best_shift_m = distance(&r.max_freq_best.placement, &m0);
            r
        })
        .collect())
}

/// Writes `sensitivity.csv`: one row per variant.
pub fn write_csv(path: &Path, rows: &[SensitivityRow]) -> Result<()> {
    let mut t = CsvTable::new([
        "variant",
        "change",
        "rule_a1_m",
        "rule_a2_m",
        "rule_feasible",
        "max_freq_a1_m",
        "max_freq_a2_m",
        "max_freq",
        "j_vib_at_max_freq_best",
        "j_vib_a1_m",
        "j_vib_a2_m",
        "j_vib",
        "j_vib_at_rule",
        "j_vib_best_shift_m",
        "max_freq_best_shift_m",
    ]);
    let f = |v: Option<f64>| v.map(format_f64).unwrap_or_default();
    for r in rows {
        let rule = r.rule.as_deref().unwrap_or(&[]);
        t.push_record([
            r.variant.clone(),
            r.change.clone(),
            f(rule.first().copied()),
            f(rule.get(1).copied()),
            r.rule_feasible.to_string(),
            f(r.max_freq_best.placement.first().copied()),
            f(r.max_freq_best.placement.get(1).copied()),
            f(Some(r.max_freq_best.value)),
            f(r.j_vib_at_max_freq_best),
            f(r.j_vib_best
                .as_ref()
                .and_then(|p| p.placement.first().copied())),
            f(r.j_vib_best
                .as_ref()
                .and_then(|p| p.placement.get(1).copied())),
            f(r.j_vib_best.as_ref().map(|p| p.value)),
            f(r.j_vib_at_rule),
            f(r.j_vib_best_shift_m),
            f(Some(r.max_freq_best_shift_m)),
        ]);
    }
    t.write(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_work() {
        let study = Study::default();
        let v = variants(&study);
        let names: Vec<&str> = v.iter().map(|(n, _, _)| n.as_str()).collect();
        // ζ = 0 and the clamped boundary are the study's own: not repeated.
        assert_eq!(
            names,
            [
                "as given",
                "d31 −20 %",
                "d31 +20 %",
                "tip mass 0 kg",
                "tip mass 0.06 kg",
                "damping 1 %",
                "damping 2 %",
                "hub boundary"
            ]
        );
        assert!((v[1].2.arm.actuator.d31 / study.arm.actuator.d31 - 0.8).abs() < 1e-12);
        assert!((v[2].2.arm.actuator.d31 / study.arm.actuator.d31 - 1.2).abs() < 1e-12);
        assert_eq!(v[7].2.mesh.boundary, Boundary::Hub);
        assert!(v[3].2.arm.tip.mass.abs() < 1e-15);
        assert!((v[4].2.arm.tip.mass / study.arm.tip.mass - 2.0).abs() < 1e-12);
        // Every variant changes exactly one thing.
        for (_, _, s) in &v[1..] {
            assert_ne!(s, &study);
        }
    }

    #[test]
    fn tip_variants_follow_the_study() {
        // A 0.1 kg tip: the heavier variant is 0.2 kg, not a fixed value below the study's.
        let mut heavy = Study::default();
        heavy.arm.tip.mass = 0.1;
        let v = variants(&heavy);
        let tips: Vec<f64> = v
            .iter()
            .filter(|(n, _, _)| n.starts_with("tip mass"))
            .map(|(_, _, s)| s.arm.tip.mass)
            .collect();
        assert_eq!(tips.len(), 2);
        assert!(tips[0].abs() < 1e-15);
        assert!((tips[1] - 0.2).abs() < 1e-12);
        assert!(v.iter().any(|(_, c, _)| c == "tip.mass = 0.2 kg"));
        // No tip mass: ×0 and ×2 are the study itself, both skipped.
        let mut bare = Study::default();
        bare.arm.tip.mass = 0.0;
        assert!(variants(&bare)
            .iter()
            .all(|(n, _, _)| !n.starts_with("tip mass")));
    }
}
