//! The trade-off between criteria on the two-pair table: its `ok` rows, the layouts no
//! other layout dominates, and the lookups the report needs.

use std::collections::BTreeMap;

use super::{FrontPoint, ParetoFront, Point};
use crate::error::{Error, Result};
use crate::output::SweepSummary;
use crate::placement::{pareto_front, Sense, SweepTable};

/// The indices of `columns` in `table` (an error names a missing one).
fn column_indices(table: &SweepTable, columns: &[&str]) -> Result<Vec<usize>> {
    columns
        .iter()
        .map(|c| {
            table
                .column(c)
                .ok_or_else(|| Error::Numerical(format!("sweep has no column `{c}`")))
        })
        .collect()
}

/// Rows of `table` whose status is `ok`, with the values of `columns`.
pub(super) fn ok_rows(table: &SweepTable, columns: &[&str]) -> Result<(Vec<usize>, Vec<Vec<f64>>)> {
    let idx = column_indices(table, columns)?;
    let mut rows = Vec::new();
    let mut values = Vec::new();
    for r in 0..table.rows() {
        if table.status[r] != "ok" {
            continue;
        }
        rows.push(r);
        values.push(idx.iter().map(|&c| table.value(r, c)).collect());
    }
    Ok((rows, values))
}

/// Rows of `table` whose `columns` are all finite whatever their status (a row whose
/// closed-loop run failed keeps its frequency and controllability columns), with the
/// values of `columns`.
fn finite_rows(table: &SweepTable, columns: &[&str]) -> Result<(Vec<usize>, Vec<Vec<f64>>)> {
    let idx = column_indices(table, columns)?;
    let mut rows = Vec::new();
    let mut values = Vec::new();
    for r in 0..table.rows() {
        let v: Vec<f64> = idx.iter().map(|&c| table.value(r, c)).collect();
        if v.iter().all(|x| x.is_finite()) {
            rows.push(r);
            values.push(v);
        }
    }
    Ok((rows, values))
}

pub(super) fn row_values(table: &SweepTable, r: usize) -> BTreeMap<String, f64> {
    table
        .columns
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.starts_with("mac_"))
        .map(|(c, name)| (name.clone(), table.value(r, c)))
        .collect()
}

pub(super) fn best_points(summary: &SweepSummary) -> BTreeMap<String, Point> {
    summary
        .report
        .best
        .iter()
        .map(|(k, b)| {
            (
                k.clone(),
                Point {
                    placement: b.placement.clone(),
                    value: b.value,
                },
            )
        })
        .collect()
}

/// Pareto sets of the two-pair table over `objectives` (columns with their senses), on
/// its `ok` rows.
pub(super) fn front(table: &SweepTable, objectives: &[(&str, Sense)]) -> Result<ParetoFront> {
    let names: Vec<&str> = objectives.iter().map(|o| o.0).collect();
    front_over(table, objectives, ok_rows(table, &names)?)
}

/// [`front`] over the rows whose `objectives` are finite, whatever their status (for
/// frequency columns when no closed-loop run is valid).
pub(super) fn front_of_finite(
    table: &SweepTable,
    objectives: &[(&str, Sense)],
) -> Result<ParetoFront> {
    let names: Vec<&str> = objectives.iter().map(|o| o.0).collect();
    front_over(table, objectives, finite_rows(table, &names)?)
}

fn front_over(
    table: &SweepTable,
    objectives: &[(&str, Sense)],
    (rows, values): (Vec<usize>, Vec<Vec<f64>>),
) -> Result<ParetoFront> {
    let senses: Vec<Sense> = objectives.iter().map(|o| o.1).collect();
    let mut on = pareto_front(&values, &senses);
    let first = |i: usize| values[i][0];
    on.sort_by(|&a, &b| match senses[0] {
        Sense::Max => first(b).total_cmp(&first(a)),
        Sense::Min => first(a).total_cmp(&first(b)),
    });
    Ok(ParetoFront {
        objectives: objectives
            .iter()
            .map(|(n, s)| (n.to_string(), s.as_str().to_string()))
            .collect(),
        layouts: on
            .into_iter()
            .map(|i| FrontPoint {
                placement: table.start(rows[i]).to_vec(),
                values: row_values(table, rows[i]),
            })
            .collect(),
    })
}
