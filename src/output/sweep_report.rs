//! The sweep's file formats: reading its CSV back ([`SweepTable::read`]) and summarising
//! it into `sweep.json` (docs/formats.md#sweep-summary).
//!
//! The summary holds, per value column, the best candidate (max for frequencies,
//! `max_freq`, `controllability`; min for `j_vib`, `j_res`); for one pair every local
//! maximum of each column along a; and the mode-identity flags, i.e. the places where the
//! MAC of a mode's sampled shape between neighbouring candidates (along the last pair's
//! start) drops below [`MAC_THRESHOLD`] (mode veering or swapping).

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::commit_queue::CommitQueue;
use super::files::{json_bytes, read_json, write_json};
use crate::error::{Error, Result};
use crate::placement::{
    column_sense, is_frequency_column, Grid, Sense, SweepTable, INVALID_PREFIX,
};

/// Below this MAC a mode is flagged as not the same mode as at the neighbouring candidate.
pub const MAC_THRESHOLD: f64 = 0.9;

impl SweepTable {
    /// Reads a sweep CSV. Errors ([`Error::SweepFile`]) name the line.
    pub fn read(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| Error::SweepFile {
            path: path.to_path_buf(),
            line: 0,
            reason: e.to_string(),
        })?;
        Self::parse(path, std::io::BufReader::new(file))
    }

    /// Parses the text of a sweep CSV held in memory (what `path` holds or is about to
    /// hold); errors as [`SweepTable::read`].
    pub(crate) fn from_text(path: &Path, text: &str) -> Result<Self> {
        Self::parse(path, text.as_bytes())
    }

    fn parse<R: std::io::Read>(path: &Path, reader: R) -> Result<Self> {
        let bad = |line: usize, reason: String| Error::SweepFile {
            path: path.to_path_buf(),
            line,
            reason,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(reader);
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| bad(1, e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        let pairs = header
            .iter()
            .take_while(|h| h.starts_with('a') && h.ends_with("_m"))
            .count();
        if pairs == 0 || header.last().map(String::as_str) != Some("status") {
            return Err(bad(
                1,
                "not a sweep header (`a1_m …, <values>, status` expected)".into(),
            ));
        }
        let columns = header[pairs..header.len() - 1].to_vec();
        let mut table = SweepTable {
            header,
            pairs,
            columns,
            starts: Vec::new(),
            values: Vec::new(),
            status: Vec::new(),
        };
        for (r, rec) in rdr.records().enumerate() {
            let line = r + 2;
            let rec = rec.map_err(|e| bad(line, e.to_string()))?;
            if rec.len() != table.header.len() {
                return Err(bad(
                    line,
                    format!("{} fields, header has {}", rec.len(), table.header.len()),
                ));
            }
            for (j, field) in rec.iter().enumerate().take(rec.len() - 1) {
                let v = if field.is_empty() {
                    f64::NAN
                } else {
                    field.parse::<f64>().map_err(|_| {
                        bad(
                            line,
                            format!("`{}` = `{field}` is not a number", table.header[j]),
                        )
                    })?
                };
                if j < pairs {
                    table.starts.push(v);
                } else {
                    table.values.push(v);
                }
            }
            table.status.push(match &rec[rec.len() - 1] {
                "ok" => Cow::Borrowed("ok"),
                message => message.to_owned().into(),
            });
        }
        Ok(table)
    }
}

/// Grid metadata in `sweep.json`; enough to rebuild the [`Grid`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridInfo {
    /// Step Δx (m).
    pub step_m: f64,
    /// Number of pairs P.
    pub pairs: usize,
    /// Grid points n of one start.
    pub points: usize,
    /// Minimum index separation s of neighbouring pairs.
    pub separation_steps: usize,
    /// Minimum gap between pairs (m).
    pub min_gap_m: f64,
    /// Number of layouts on the grid.
    pub candidates: u64,
}

impl GridInfo {
    /// Metadata of `grid`.
    pub fn new(grid: &Grid, min_gap: f64) -> Self {
        GridInfo {
            step_m: grid.step(),
            pairs: grid.pairs(),
            points: grid.points(),
            separation_steps: grid.separation(),
            min_gap_m: min_gap,
            candidates: grid.count(),
        }
    }

    /// The grid back.
    pub fn grid(&self) -> Result<Grid> {
        if self.pairs == 0 || self.separation_steps == 0 {
            return Err(Error::invalid(
                "grid",
                "pairs and separation_steps must be ≥ 1",
            ));
        }
        Grid::from_parts(self.step_m, self.pairs, self.points, self.separation_steps)
    }
}

/// Timing of one sweep invocation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall time (s) of the evaluation (for a merge: the sum over the shards).
    pub wall_s: f64,
    /// Candidates evaluated.
    pub evaluated: u64,
    /// Rows found in the file and skipped (resume).
    pub resumed_rows: u64,
    /// Throughput, evaluated / wall_s (layouts/s).
    pub layouts_per_s: f64,
    /// Worker threads (for a merge: the largest shard's).
    pub threads: usize,
}

impl Timing {
    /// The timing of `evaluated` candidates in `wall_s` seconds on `threads` threads, after
    /// `resumed_rows` rows found in the file; the throughput is 0 for a zero wall time.
    pub fn new(wall_s: f64, evaluated: u64, resumed_rows: u64, threads: usize) -> Self {
        Timing {
            wall_s,
            evaluated,
            resumed_rows,
            layouts_per_s: if wall_s > 0.0 {
                evaluated as f64 / wall_s
            } else {
                0.0
            },
            threads,
        }
    }
}

/// The best candidate of a column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestEntry {
    /// Pair starts (m).
    pub placement: Vec<f64>,
    /// The column's value there.
    pub value: f64,
    /// Row in the CSV (0-based, after the header).
    pub row: usize,
}

/// Where a local maximum lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MaximumKind {
    /// At the first or last grid point.
    End,
    /// Between neighbours on both sides.
    Interior,
}

/// A local maximum of a column along a (one pair).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalMaximum {
    /// Pair start a (m).
    pub a_m: f64,
    /// The column's value there.
    pub value: f64,
    /// End point or interior.
    pub kind: MaximumKind,
}

/// A mode-identity flag: MAC below the threshold between neighbouring candidates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MacFlag {
    /// The frequency column of the mode (e.g. `f2_hz`).
    pub mode: String,
    /// The candidate.
    pub placement: Vec<f64>,
    /// Its neighbour one step back along the last pair's start.
    pub previous: Vec<f64>,
    /// The MAC of the mode between the two.
    pub mac: f64,
}

/// Mode-identity check of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeIdentity {
    /// The flag threshold ([`MAC_THRESHOLD`]).
    pub threshold: f64,
    /// Shapes sampled per mode.
    pub sample_points: usize,
    /// Neighbour pairs checked (per mode).
    pub checked: usize,
    /// Lowest MAC found per mode column.
    pub min_mac: BTreeMap<String, f64>,
    /// Places below the threshold, in candidate order.
    pub flags: Vec<MacFlag>,
}

/// The reference study's rule read off a one-pair sweep (docs/simulation.md#placement-rule): the first pair where f1
/// peaks (its largest value on the grid), the second pair at the largest interior local
/// maximum of f2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacementRule {
    /// Where f1 peaks (m).
    pub f1_peak_m: f64,
    /// f1 there (Hz).
    pub f1_hz: f64,
    /// The largest interior local maximum of f2 (m).
    pub f2_interior_maximum_m: f64,
    /// f2 there (Hz).
    pub f2_hz: f64,
    /// The two starts, ascending (m).
    pub placement: Vec<f64>,
    /// Whether the two pairs fit side by side: their grid points are at least the grid's
    /// separation apart (`|a2 − a1| ≥ L_p + min_gap` on the grid).
    pub feasible: bool,
}

/// A shard's slice of the candidate list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// Shard number K (1-based).
    pub k: usize,
    /// Number of shards N.
    pub n: usize,
    /// First candidate rank of the slice.
    pub start: u64,
    /// One past the last candidate rank.
    pub end: u64,
}

/// The content of `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepReport {
    /// Study name.
    pub study: String,
    /// The grid.
    pub grid: GridInfo,
    /// The CSV header.
    pub columns: Vec<String>,
    /// Reference value per column (bare-beam frequencies f_k⁰).
    pub baseline: BTreeMap<String, f64>,
    /// Sample points per mode shape for the MAC (0: no mode-identity check).
    pub shape_points: usize,
    /// Rows in the CSV.
    pub rows: usize,
    /// Rows whose status is not `ok`.
    pub failed: usize,
    /// The closed-loop columns' outcome (when the sweep has closed-loop criteria).
    #[serde(default)]
    pub closed_loop: Option<ClosedLoopSummary>,
    /// Timing of the run that wrote the file (absent if unknown).
    pub timing: Option<Timing>,
    /// Best candidate per column with a sense.
    pub best: BTreeMap<String, BestEntry>,
    /// One pair only: a of every local maximum of each column, in order of a.
    pub local_maxima: Option<BTreeMap<String, Vec<f64>>>,
    /// One pair only: the local maxima with their values and kinds.
    pub local_maxima_detail: Option<BTreeMap<String, Vec<LocalMaximum>>>,
    /// One pair only: the largest interior local maximum of each column.
    pub best_interior_maximum: Option<BTreeMap<String, LocalMaximum>>,
    /// One pair only: the reference study's placement rule applied to this sweep (needs
    /// `f1_hz` and an interior local maximum of `f2_hz`).
    #[serde(default)]
    pub placement_rule: Option<PlacementRule>,
    /// MAC flags (when shapes were sampled).
    pub mode_identity: Option<ModeIdentity>,
    /// Set for a shard's own summary.
    pub shard: Option<ShardInfo>,
    /// Notes on the settings (e.g. that `mesh.boundary = "hub"` does not change the
    /// closed-loop columns); absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

/// How the closed-loop evaluations of a sweep went (`sweep.json` `closed_loop`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopSummary {
    /// Rows whose closed-loop run is `ok` (stable and within the physical limits).
    pub valid: usize,
    /// Rows whose closed-loop evaluation failed (status `closed loop failed: …`; their
    /// frequency columns are kept).
    pub failed: usize,
    /// Rows whose run is outside the physical limits (status `invalid: …`; kept, never
    /// ranked).
    pub invalid: usize,
    /// True when no row has a valid closed-loop run: the sweep exits with status 3.
    pub none_valid: bool,
    /// The status of the first failed or invalid row (the cause, for the summary).
    pub first_problem: Option<String>,
}

impl ClosedLoopSummary {
    /// The summary of the statuses of a sweep with closed-loop columns.
    pub fn from_statuses<'a>(status: impl IntoIterator<Item = &'a str>) -> Self {
        let (mut valid, mut failed, mut invalid) = (0, 0, 0);
        let mut first_problem = None;
        for s in status {
            if s == "ok" {
                valid += 1;
                continue;
            }
            if s.starts_with(INVALID_PREFIX) {
                invalid += 1;
            } else {
                failed += 1;
            }
            if first_problem.is_none() {
                first_problem = Some(s.to_string());
            }
        }
        ClosedLoopSummary {
            valid,
            failed,
            invalid,
            none_valid: valid == 0,
            first_problem,
        }
    }
}

/// True for the columns of the closed-loop run (`j_vib`, `j_res`, `loop_radius*`).
pub fn is_closed_loop_column(name: &str) -> bool {
    name == "j_vib" || name == "j_res" || name.starts_with("loop_radius")
}

/// Everything of a [`SweepReport`] that the table does not hold.
#[derive(Debug, Clone)]
pub struct ReportContext {
    /// Study name.
    pub study: String,
    /// Grid metadata.
    pub grid: GridInfo,
    /// Baselines by column.
    pub baseline: BTreeMap<String, f64>,
    /// Sample points per shape (0 = none).
    pub shape_points: usize,
    /// Timing.
    pub timing: Option<Timing>,
    /// Shard slice, if a shard.
    pub shard: Option<ShardInfo>,
}

/// The per-row part of a sweep summary, in one pass over the rows: per value column with
/// a sense (see [`column_sense`]) the best row and its value, per `mac_*` column the least
/// MAC, the rows with a defined MAC, the failed rows and the MAC flags.
///
/// A NaN is never the best or the least, nor is a physically invalid run's closed-loop
/// value; of equal values the first row is the best. Blocks of [`RowScan::BLOCK`] rows
/// are scanned in parallel and their results merged in row order, so the result is that
/// of one pass from the first row to the last for any thread count.
#[derive(Debug, Clone)]
struct RowScan {
    /// The value columns with a sense: (column index, sense, closed-loop column).
    ranked: Vec<(usize, Sense, bool)>,
    /// The `mac_*` columns, as indices into the table's columns.
    mac: Vec<usize>,
    failed: usize,
    /// Per entry of `ranked`, the best (row, value).
    best: Vec<Option<(usize, f64)>>,
    /// Per entry of `mac`, the least MAC.
    least: Vec<Option<f64>>,
    checked: usize,
    /// (row, index into `mac`, MAC) of every MAC below [`MAC_THRESHOLD`], in row order.
    flags: Vec<(usize, usize, f64)>,
}

impl RowScan {
    /// Rows per parallel block: the pass is a few ns a row, so only large tables split.
    const BLOCK: usize = 8192;

    fn of(table: &SweepTable) -> Self {
        use rayon::prelude::*;
        let empty = RowScan::empty(table);
        let rows = table.rows();
        (0..rows.div_ceil(Self::BLOCK))
            .into_par_iter()
            .map(|b| {
                let mut scan = empty.clone();
                for r in b * Self::BLOCK..rows.min((b + 1) * Self::BLOCK) {
                    scan.row(table, r);
                }
                scan
            })
            .reduce(|| empty.clone(), RowScan::then)
    }

    fn empty(table: &SweepTable) -> Self {
        let ranked: Vec<_> = (table.columns.iter().enumerate())
            .filter_map(|(c, name)| Some((c, column_sense(name)?, is_closed_loop_column(name))))
            .collect();
        let mac: Vec<usize> = (0..table.columns.len())
            .filter(|&c| table.columns[c].starts_with("mac_"))
            .collect();
        RowScan {
            best: vec![None; ranked.len()],
            least: vec![None; mac.len()],
            ranked,
            mac,
            failed: 0,
            checked: 0,
            flags: Vec::new(),
        }
    }

    fn row(&mut self, table: &SweepTable, r: usize) {
        let status: &str = &table.status[r];
        let ok = status == "ok";
        self.failed += usize::from(!ok);
        let invalid = !ok && status.starts_with(INVALID_PREFIX);
        let n = table.columns.len();
        let values = &table.values[r * n..(r + 1) * n];
        for (best, &(c, sense, closed_loop)) in self.best.iter_mut().zip(&self.ranked) {
            let v = values[c];
            // A physically invalid run keeps its numbers but is never the best.
            if v.is_nan() || (closed_loop && invalid) {
                continue;
            }
            let better = match (*best, sense) {
                (None, _) => true,
                (Some((_, b)), Sense::Max) => v > b,
                (Some((_, b)), Sense::Min) => v < b,
            };
            if better {
                *best = Some((r, v));
            }
        }
        let mut counted = false;
        for (k, (least, &c)) in self.least.iter_mut().zip(&self.mac).enumerate() {
            let m = values[c];
            if m.is_nan() {
                continue;
            }
            counted = true;
            *least = Some(least.map_or(m, |l| f64::min(l, m)));
            if m < MAC_THRESHOLD {
                self.flags.push((r, k, m));
            }
        }
        self.checked += usize::from(counted);
    }

    /// This scan followed by `next`, the scan of the rows after it.
    fn then(mut self, next: RowScan) -> RowScan {
        self.failed += next.failed;
        self.checked += next.checked;
        for ((mine, theirs), &(_, sense, _)) in
            self.best.iter_mut().zip(next.best).zip(&self.ranked)
        {
            let later_better = match (*mine, theirs) {
                (_, None) => false,
                (None, Some(_)) => true,
                (Some((_, a)), Some((_, b))) => match sense {
                    Sense::Max => b > a,
                    Sense::Min => b < a,
                },
            };
            if later_better {
                *mine = theirs;
            }
        }
        for (mine, theirs) in self.least.iter_mut().zip(next.least) {
            *mine = match (*mine, theirs) {
                (Some(a), Some(b)) => Some(f64::min(a, b)),
                (a, b) => a.or(b),
            };
        }
        self.flags.extend(next.flags);
        self
    }
}

impl SweepReport {
    /// Summarises `table`, whose row r is the candidate of rank `first_rank + r`.
    pub fn from_table(table: &SweepTable, ctx: ReportContext) -> Result<Self> {
        let grid = ctx.grid.grid()?;
        let first_rank = ctx.shard.as_ref().map_or(0, |s| s.start);
        let rows = table.rows();
        let scan = RowScan::of(table);
        let failed = scan.failed;
        let mut best = BTreeMap::new();
        for (&(c, ..), arg) in scan.ranked.iter().zip(&scan.best) {
            if let Some((r, v)) = *arg {
                best.insert(
                    table.columns[c].clone(),
                    BestEntry {
                        placement: table.start(r).to_vec(),
                        value: v,
                        row: r,
                    },
                );
            }
        }

        let (mut local_maxima, mut detail, mut best_interior) = (None, None, None);
        let mut placement_rule = None;
        if table.pairs == 1 && ctx.shard.is_none() {
            let (mut lm, mut dt, mut bi) = (BTreeMap::new(), BTreeMap::new(), BTreeMap::new());
            for (c, name) in table.columns.iter().enumerate() {
                if column_sense(name) != Some(Sense::Max) {
                    continue;
                }
                let series: Vec<f64> = (0..rows).map(|r| table.value(r, c)).collect();
                let maxima: Vec<LocalMaximum> = local_maxima_of(&series)
                    .into_iter()
                    .map(|(r, kind)| LocalMaximum {
                        a_m: table.start(r)[0],
                        value: series[r],
                        kind,
                    })
                    .collect();
                if let Some(m) = maxima
                    .iter()
                    .filter(|m| m.kind == MaximumKind::Interior)
                    .max_by(|x, y| x.value.total_cmp(&y.value))
                {
                    bi.insert(name.clone(), m.clone());
                }
                lm.insert(name.clone(), maxima.iter().map(|m| m.a_m).collect());
                dt.insert(name.clone(), maxima);
            }
            if let (Some(peak), Some(m2)) = (best.get("f1_hz"), bi.get("f2_hz")) {
                let (a1, a2) = (peak.placement[0], m2.a_m);
                let steps = ((a2 - a1).abs() / grid.step()).round() as usize;
                placement_rule = Some(PlacementRule {
                    f1_peak_m: a1,
                    f1_hz: peak.value,
                    f2_interior_maximum_m: a2,
                    f2_hz: m2.value,
                    placement: vec![a1.min(a2), a1.max(a2)],
                    feasible: steps >= grid.separation(),
                });
            }
            (local_maxima, detail, best_interior) = (Some(lm), Some(dt), Some(bi));
        }

        let mode_identity = if scan.mac.is_empty() {
            None
        } else {
            let mode = |k: usize| format!("{}_hz", &table.columns[scan.mac[k]][4..]);
            let mut idx = vec![0; grid.pairs()];
            let mut prev = vec![0.0; grid.pairs()];
            let flags = scan
                .flags
                .iter()
                .map(|&(r, k, mac)| {
                    grid.unrank(first_rank + r as u64, &mut idx);
                    idx[grid.pairs() - 1] -= 1;
                    grid.starts(&idx, &mut prev);
                    MacFlag {
                        mode: mode(k),
                        placement: table.start(r).to_vec(),
                        previous: prev.clone(),
                        mac,
                    }
                })
                .collect();
            // A column without any defined value gets no entry.
            let min_mac = (0..scan.mac.len())
                .filter_map(|k| Some((mode(k), scan.least[k]?)))
                .collect();
            Some(ModeIdentity {
                threshold: MAC_THRESHOLD,
                sample_points: ctx.shape_points,
                checked: scan.checked,
                min_mac,
                flags,
            })
        };
        Ok(SweepReport {
            study: ctx.study,
            grid: ctx.grid,
            columns: table.header.clone(),
            baseline: ctx.baseline,
            shape_points: ctx.shape_points,
            rows,
            failed,
            closed_loop: table
                .header
                .iter()
                .any(|c| is_closed_loop_column(c))
                .then(|| ClosedLoopSummary::from_statuses(table.status.iter().map(|s| &**s))),
            timing: ctx.timing,
            best,
            local_maxima,
            local_maxima_detail: detail,
            best_interior_maximum: best_interior,
            placement_rule,
            mode_identity,
            shard: ctx.shard,
            notes: Vec::new(),
        })
    }

    /// Reads a `sweep.json`.
    pub fn read(path: &Path) -> Result<Self> {
        read_json(path)
    }

    /// Writes the report as pretty JSON, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_json(path, self)
    }

    /// Writes the report as pretty JSON to `path` through `commits` (in place once the
    /// queue has done its earlier jobs).
    pub fn queue(&self, commits: &CommitQueue, path: &Path) -> Result<()> {
        commits.write(path, &json_bytes(self)?)
    }

    /// Frequency columns (`f<k>_hz`) among the value columns, in CSV order.
    pub fn frequency_columns(&self) -> Vec<String> {
        self.columns
            .iter()
            .filter(|c| is_frequency_column(c))
            .cloned()
            .collect()
    }
}

/// Local maxima of a sequence: interior i with `f[i−1] < f[i] ≥ f[i+1]` (the first point
/// of a plateau), end points that exceed their only neighbour. NaN entries (failed
/// candidates) are never maxima and break neighbourhoods.
pub fn local_maxima_of(f: &[f64]) -> Vec<(usize, MaximumKind)> {
    let n = f.len();
    let mut out = Vec::new();
    if n == 1 && !f[0].is_nan() {
        out.push((0, MaximumKind::End));
    }
    if n < 2 {
        return out;
    }
    for i in 0..n {
        if f[i].is_nan() {
            continue;
        }
        if i == 0 {
            if f[0] > f[1] {
                out.push((0, MaximumKind::End));
            }
        } else if i == n - 1 {
            if f[i] > f[i - 1] {
                out.push((i, MaximumKind::End));
            }
        } else if f[i] > f[i - 1] && f[i] >= f[i + 1] {
            // Plateau: only a maximum if it ends by descending.
            let mut j = i + 1;
            while j < n - 1 && (f[j] - f[i]).abs() <= 0.0 {
                j += 1;
            }
            if j == n - 1 && (f[j] - f[i]).abs() <= 0.0 || f[j] < f[i] {
                out.push((i, MaximumKind::Interior));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-pair 1 mm table (51,681 rows, several parallel blocks) with few distinct
    /// values (many ties), NaNs, invalid and failed rows and MACs below the threshold.
    fn scan_table() -> SweepTable {
        let study = crate::model::Study::default();
        let grid = crate::placement::SweepSpec::new(2, 0.001)
            .grid(&study)
            .unwrap();
        let columns: Vec<String> = ["f1_hz", "j_res", "mac_f1", "mac_f2"]
            .iter()
            .map(|c| c.to_string())
            .collect();
        let (mut starts, mut values, mut status) = (Vec::new(), Vec::new(), Vec::new());
        let (mut idx, mut a) = (vec![0; 2], vec![0.0; 2]);
        let mut x = 12345u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) % 1000
        };
        for r in 0..grid.count() {
            grid.unrank(r, &mut idx);
            grid.starts(&idx, &mut a);
            starts.extend_from_slice(&a);
            let mut v = |nan_below: u64, levels: u64| {
                let u = next();
                if u < nan_below {
                    f64::NAN
                } else {
                    (u % levels) as f64 / levels as f64
                }
            };
            values.extend([
                v(30, 7),
                v(50, 11),
                0.8 + 0.2 * v(20, 9),
                0.8 + 0.2 * v(5, 13),
            ]);
            status.push(match next() {
                0..=9 => Cow::Owned(format!("{INVALID_PREFIX}tip deflection")),
                10..=14 => Cow::Owned("closed loop failed: blow-up".to_string()),
                _ => Cow::Borrowed("ok"),
            });
        }
        let mut header = vec!["a1_m".to_string(), "a2_m".to_string()];
        header.extend(columns.iter().cloned());
        header.push("status".into());
        SweepTable {
            header,
            pairs: 2,
            columns,
            starts,
            values,
            status,
        }
    }

    #[test]
    fn row_scan_is_one_pass_in_row_order_on_any_pool() {
        let t = scan_table();
        // The summary's rules, row by row from the first: NaN skipped, an invalid run's
        // closed-loop value skipped, the first of equal values kept.
        let mut best: Vec<Option<(usize, f64)>> = vec![None; 2];
        let (mut least, mut flags) = (vec![None::<f64>; 2], Vec::new());
        let (mut failed, mut checked) = (0, 0);
        for r in 0..t.rows() {
            failed += usize::from(t.status[r] != "ok");
            let invalid = t.status[r].starts_with(INVALID_PREFIX);
            for (c, max) in [(0, true), (1, false)] {
                let v = t.value(r, c);
                if v.is_nan() || (c == 1 && invalid) {
                    continue;
                }
                if best[c].is_none_or(|(_, b)| if max { v > b } else { v < b }) {
                    best[c] = Some((r, v));
                }
            }
            let mut any = false;
            for (k, least) in least.iter_mut().enumerate() {
                let m = t.value(r, 2 + k);
                if m.is_nan() {
                    continue;
                }
                any = true;
                *least = Some(least.map_or(m, |l: f64| l.min(m)));
                if m < MAC_THRESHOLD {
                    flags.push((r, k, m));
                }
            }
            checked += usize::from(any);
        }
        assert!(failed > 0 && !flags.is_empty() && t.rows() > 4 * RowScan::BLOCK);
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let scan = pool.install(|| RowScan::of(&t));
            assert_eq!(scan.best, best, "{threads} threads");
            assert_eq!(scan.least, least);
            assert_eq!(scan.flags, flags);
            assert_eq!((scan.failed, scan.checked), (failed, checked));
        }
    }

    #[test]
    fn local_maxima_works() {
        use MaximumKind::*;
        // Hand-checked: 3 at index 0 (end), 5 at index 3 (interior), 6 at the end.
        let f = [3.0, 2.0, 4.0, 5.0, 1.0, 6.0];
        assert_eq!(local_maxima_of(&f), vec![(0, End), (3, Interior), (5, End)]);
        // Plateau then descent: first plateau point; plateau then ascent: none.
        assert_eq!(local_maxima_of(&[1.0, 2.0, 2.0, 1.0]), vec![(1, Interior)]);
        assert_eq!(local_maxima_of(&[1.0, 2.0, 2.0, 3.0]), vec![(3, End)]);
        assert_eq!(local_maxima_of(&[1.0, f64::NAN, 0.5]), vec![]);
        assert_eq!(local_maxima_of(&[7.0]), vec![(0, End)]);
    }
}
