//! The sweep digest: what a user reads of a large sweep, kept instead of every row.
//!
//! A sweep of three pairs at 1 mm has millions of layouts; its full CSV (hundreds of MB)
//! is no file a user opens. With `sweep --keep best:K` the rows of the sweep engine go to
//! a [`SweepDigest`] instead, which keeps, for every value column:
//!
//! - the statistics `count` (finite values), `min`, `max` and `mean`;
//! - for columns with a sense (see [`column_sense`]) the K best rows, ordered best first,
//!   ties broken by the lower candidate rank;
//! - the marginal best per pair position: for pair p and grid point i, the best value over
//!   every layout whose pair p starts at `a = i·Δx` (same tie rule), i.e. the P one-pair
//!   maps a user reads off the full sweep.
//!
//! Every part is a function of the *set* of rows, independent of their order and of how
//! they are split: min, max, count, best-K (a total order on (value, rank)) and the
//! marginal maps merge exactly; the mean is the correctly rounded value of the *exact*
//! sum, kept as a non-overlapping expansion of doubles (Shewchuk's partials, the
//! algorithm of Python's `math.fsum`) in a canonical form (each term the correctly rounded
//! value of what the terms after it leave), so that merging the digests of shards gives
//! the single run's digest bit for bit. Quantiles are not kept (an exact mergeable
//! quantile needs every value).
//!
//! Files (in the output folder; a shard `K/N` prefixes `sweep.shard-K-of-N`):
//! - `sweep.digest.json`: the [`SweepDigest`], rewritten atomically at every chunk end, so
//!   an interrupted run keeps every finished row folded in and `--resume` continues from
//!   its `done` count;
//! - `sweep.best.csv`: `column, position, rank, a1_m … aP_m, value` (K rows per column);
//! - `sweep.marginal.csv`: `pair, a_m, <column>…` (best value with that pair at `a_m`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::files::{read_sweep_json, write_atomic, write_json_pretty};
use super::sweep_file::{format_sweep_f64, sweep_stem, SweepOptions};
use super::sweep_report::{GridInfo, Timing};
use crate::error::{Error, Result};
use crate::model::Study;
use crate::placement::{
    column_sense, shard_range, sweep_rows, Evaluator, Grid, RowSink, Sense, Silent, SweepSpec,
};

/// One kept row of a column: its value, candidate rank and starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ranked {
    /// The column's value.
    pub value: f64,
    /// Rank of the candidate in the grid's order.
    pub rank: u64,
    /// Starts a₁ … a_P (m).
    pub placement: Vec<f64>,
}

/// Statistics and kept rows of one value column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ColumnDigest {
    /// Column name.
    pub name: String,
    /// `max` or `min` for columns with a best; `none` otherwise.
    pub sense: String,
    /// Number of finite values.
    pub count: u64,
    /// Smallest finite value.
    pub min: Option<f64>,
    /// Largest finite value.
    pub max: Option<f64>,
    /// Mean of the finite values (correctly rounded exact sum / count).
    pub mean: Option<f64>,
    /// The exact sum of the finite values as a canonical expansion (largest term first).
    pub sum_terms: Vec<f64>,
    /// The K best rows, best first (empty for columns without a sense).
    pub best: Vec<Ranked>,
    /// `marginal[p][i]`: the best row with pair p+1 at grid point i (columns with a sense).
    pub marginal: Vec<Vec<Option<Ranked>>>,
}

/// The digest of a sweep or of a shard's slice of it (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepDigest {
    /// Study name.
    pub study: String,
    /// The grid swept.
    pub grid: GridInfo,
    /// Rows kept per column (K of `best:K`).
    pub keep: usize,
    /// First candidate rank of the slice.
    pub start: u64,
    /// One past the last candidate rank of the slice.
    pub end: u64,
    /// Candidates folded in so far (ranks `start .. start + done`).
    pub done: u64,
    /// Failed candidates among them.
    pub failed: u64,
    /// One entry per value column, in row order.
    pub columns: Vec<ColumnDigest>,
    /// Wall time of the run that finished the digest (not part of the comparison of
    /// digests; `None` for merges).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
}

/// What a finished digest sweep (or merge) produced.
#[derive(Debug, Clone)]
pub struct DigestSummary {
    /// The digest written to `json_path`.
    pub digest: SweepDigest,
    /// `sweep.digest.json` (or the shard's).
    pub json_path: PathBuf,
    /// `sweep.best.csv`.
    pub best_path: PathBuf,
    /// `sweep.marginal.csv`.
    pub marginal_path: PathBuf,
}

fn sense_of(name: &str) -> Option<Sense> {
    column_sense(name)
}

/// True when (a, ra) is better than (b, rb) under `sense`: the better value, or the same
/// value at the lower rank.
fn better(sense: Sense, a: f64, ra: u64, b: f64, rb: u64) -> bool {
    let ord = match sense {
        Sense::Max => a.total_cmp(&b),
        Sense::Min => b.total_cmp(&a),
    };
    ord.is_gt() || (ord.is_eq() && ra < rb)
}

/// Adds `x` to the expansion `partials` exactly (Shewchuk's grow-expansion: every
/// `hi + lo` split is exact by the two-sum theorem, zero remainders are dropped).
fn add_exact(partials: &mut Vec<f64>, mut x: f64) {
    let mut i = 0;
    for j in 0..partials.len() {
        let mut y = partials[j];
        if x.abs() < y.abs() {
            std::mem::swap(&mut x, &mut y);
        }
        let hi = x + y;
        let lo = y - (hi - x);
        // An exact zero remainder carries no information; the test is on an exact value.
        if lo != 0.0 {
            partials[i] = lo;
            i += 1;
        }
        x = hi;
    }
    partials.truncate(i);
    partials.push(x);
}

/// The correctly rounded value of the exact sum of the expansion `partials` (as built by
/// [`add_exact`], increasing magnitude), with the half-way correction of `math.fsum`.
fn round_exact(partials: &[f64]) -> f64 {
    let mut n = partials.len();
    if n == 0 {
        return 0.0;
    }
    n -= 1;
    let mut hi = partials[n];
    let mut lo = 0.0;
    while n > 0 {
        let x = hi;
        n -= 1;
        let y = partials[n];
        hi = x + y;
        lo = y - (hi - x);
        if lo != 0.0 {
            break;
        }
    }
    if n > 0 && ((lo < 0.0 && partials[n - 1] < 0.0) || (lo > 0.0 && partials[n - 1] > 0.0)) {
        let y = lo * 2.0;
        let x = hi + y;
        // Exact comparison (bit equality; y ≠ 0 here): does hi + 2·lo round back to y?
        if y.to_bits() == (x - hi).to_bits() {
            hi = x;
        }
    }
    hi
}

/// The canonical expansion of the exact sum of `terms` (any expansion): t₁ = the correctly
/// rounded sum, t₂ = the correctly rounded remainder, … (largest first). Two expansions of
/// the same exact value give the same terms.
fn canonical(terms: &[f64]) -> Vec<f64> {
    let mut partials = Vec::new();
    for &t in terms.iter().rev() {
        add_exact(&mut partials, t);
    }
    let mut out = Vec::new();
    loop {
        let h = round_exact(&partials);
        if h == 0.0 || !h.is_finite() {
            break;
        }
        out.push(h);
        add_exact(&mut partials, -h);
    }
    out
}

impl ColumnDigest {
    fn new(name: &str, pairs: usize, points: usize) -> Self {
        let sense = sense_of(name);
        ColumnDigest {
            name: name.to_string(),
            sense: match sense {
                Some(Sense::Max) => "max",
                Some(Sense::Min) => "min",
                None => "none",
            }
            .to_string(),
            count: 0,
            min: None,
            max: None,
            mean: None,
            sum_terms: Vec::new(),
            best: Vec::new(),
            marginal: if sense.is_some() {
                vec![vec![None; points]; pairs]
            } else {
                Vec::new()
            },
        }
    }

    fn sense(&self) -> Option<Sense> {
        match self.sense.as_str() {
            "max" => Some(Sense::Max),
            "min" => Some(Sense::Min),
            _ => None,
        }
    }

    /// Folds (value, rank, starts at grid indices `idx`) into the best-K list and maps.
    fn offer(&mut self, keep: usize, v: f64, rank: u64, idx: &[usize], grid: &Grid) {
        let Some(sense) = self.sense() else { return };
        let placement = || idx.iter().map(|&i| grid.position(i)).collect::<Vec<f64>>();
        let admits = self.best.len() < keep
            || self
                .best
                .last()
                .is_some_and(|w| better(sense, v, rank, w.value, w.rank));
        if admits && keep > 0 {
            let at = self
                .best
                .partition_point(|b| better(sense, b.value, b.rank, v, rank));
            self.best.insert(
                at,
                Ranked {
                    value: v,
                    rank,
                    placement: placement(),
                },
            );
            self.best.truncate(keep);
        }
        for (p, &i) in idx.iter().enumerate() {
            let cell = &mut self.marginal[p][i];
            let replace = match cell {
                None => true,
                Some(c) => better(sense, v, rank, c.value, c.rank),
            };
            if replace {
                *cell = Some(Ranked {
                    value: v,
                    rank,
                    placement: placement(),
                });
            }
        }
    }

    fn add_stat(&mut self, v: f64) {
        self.count += 1;
        self.min = Some(self.min.map_or(v, |m| m.min(v)));
        self.max = Some(self.max.map_or(v, |m| m.max(v)));
        // Kept as increasing-magnitude partials while folding; made canonical at the end
        // of every chunk ([`SweepDigest::settle`]).
        self.sum_terms.reverse();
        add_exact(&mut self.sum_terms, v);
        self.sum_terms.reverse();
    }

    fn settle(&mut self) {
        self.sum_terms = canonical(&self.sum_terms);
        // The first canonical term is the correctly rounded exact sum.
        let sum = self.sum_terms.first().copied().unwrap_or(0.0);
        self.mean = (self.count > 0).then(|| sum / self.count as f64);
    }

    fn merge(&mut self, other: &ColumnDigest, keep: usize) {
        self.count += other.count;
        self.min = match (self.min, other.min) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        self.max = match (self.max, other.max) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        let mut terms = self.sum_terms.clone();
        terms.extend_from_slice(&other.sum_terms);
        self.sum_terms = terms;
        if let Some(sense) = self.sense() {
            let mut all: Vec<Ranked> = self.best.drain(..).chain(other.best.clone()).collect();
            all.sort_by(|a, b| {
                if better(sense, a.value, a.rank, b.value, b.rank) {
                    std::cmp::Ordering::Less
                } else if better(sense, b.value, b.rank, a.value, a.rank) {
                    std::cmp::Ordering::Greater
                } else {
                    std::cmp::Ordering::Equal
                }
            });
            all.truncate(keep);
            self.best = all;
            for (mine, theirs) in self.marginal.iter_mut().zip(&other.marginal) {
                for (m, t) in mine.iter_mut().zip(theirs) {
                    if let Some(t) = t {
                        let replace = match m {
                            None => true,
                            Some(c) => better(sense, t.value, t.rank, c.value, c.rank),
                        };
                        if replace {
                            *m = Some(t.clone());
                        }
                    }
                }
            }
        }
        self.settle();
    }
}

impl SweepDigest {
    /// An empty digest of the slice `start..end` of `grid` with value columns `columns`.
    pub fn new(
        study: &str,
        grid: &Grid,
        min_gap: f64,
        columns: &[String],
        keep: usize,
        (start, end): (u64, u64),
    ) -> Self {
        SweepDigest {
            study: study.to_string(),
            grid: GridInfo::new(grid, min_gap),
            keep,
            start,
            end,
            done: 0,
            failed: 0,
            columns: columns
                .iter()
                .map(|c| ColumnDigest::new(c, grid.pairs(), grid.points()))
                .collect(),
            timing: None,
        }
    }

    /// Folds in the row of the candidate of rank `rank` (grid indices `idx`); `ok` false
    /// for a failed candidate (counted, its values ignored).
    pub fn add(&mut self, grid: &Grid, rank: u64, idx: &[usize], values: &[f64], ok: bool) {
        self.done += 1;
        if !ok {
            self.failed += 1;
            return;
        }
        for (c, &v) in self.columns.iter_mut().zip(values) {
            if v.is_finite() {
                c.add_stat(v);
                c.offer(self.keep, v, rank, idx, grid);
            }
        }
    }

    /// Brings the sums to canonical form and updates the means (end of a chunk).
    pub fn settle(&mut self) {
        for c in &mut self.columns {
            c.settle();
        }
    }

    /// The digest with its timing dropped (what two runs of the same sweep share).
    pub fn without_timing(&self) -> Self {
        SweepDigest {
            timing: None,
            ..self.clone()
        }
    }

    /// Reads a digest written by [`SweepDigest::write`].
    pub fn read(path: &Path) -> Result<Self> {
        read_sweep_json(path)
    }

    /// Writes the digest as pretty JSON, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_json_pretty(path, self)
    }

    /// Same sweep (study, grid, columns, K) as `other`.
    fn same_sweep(&self, other: &SweepDigest) -> bool {
        self.study == other.study
            && self.grid == other.grid
            && self.keep == other.keep
            && self.columns.len() == other.columns.len()
            && self
                .columns
                .iter()
                .zip(&other.columns)
                .all(|(a, b)| a.name == b.name)
    }

    /// `sweep.best.csv`: `column,position,rank,a1_m…aP_m,value`.
    pub fn best_csv(&self) -> String {
        let mut s = String::from("column,position,rank");
        for i in 1..=self.grid.pairs {
            s.push_str(&format!(",a{i}_m"));
        }
        s.push_str(",value\n");
        for c in &self.columns {
            for (pos, b) in c.best.iter().enumerate() {
                s.push_str(&format!("{},{},{}", c.name, pos + 1, b.rank));
                for a in &b.placement {
                    s.push(',');
                    s.push_str(&format_sweep_f64(*a));
                }
                s.push(',');
                s.push_str(&format_sweep_f64(b.value));
                s.push('\n');
            }
        }
        s
    }

    /// `sweep.marginal.csv`: `pair,a_m,<column>…` with the best value of each column
    /// having that pair at `a_m` (empty where no layout puts it there).
    pub fn marginal_csv(&self) -> Result<String> {
        let grid = self.grid.grid()?;
        let cols: Vec<&ColumnDigest> = self
            .columns
            .iter()
            .filter(|c| !c.marginal.is_empty())
            .collect();
        let mut s = String::from("pair,a_m");
        for c in &cols {
            s.push(',');
            s.push_str(&c.name);
        }
        s.push('\n');
        for p in 0..self.grid.pairs {
            for i in 0..self.grid.points {
                if cols.iter().all(|c| c.marginal[p][i].is_none()) {
                    continue;
                }
                s.push_str(&format!("{},{}", p + 1, format_sweep_f64(grid.position(i))));
                for c in &cols {
                    s.push(',');
                    if let Some(r) = &c.marginal[p][i] {
                        s.push_str(&format_sweep_f64(r.value));
                    }
                }
                s.push('\n');
            }
        }
        Ok(s)
    }

    fn write_all(&self, dir: &Path, stem: &str) -> Result<DigestSummary> {
        let json_path = dir.join(format!("{stem}.digest.json"));
        let best_path = dir.join(format!("{stem}.best.csv"));
        let marginal_path = dir.join(format!("{stem}.marginal.csv"));
        write_atomic(&best_path, self.best_csv().as_bytes())?;
        write_atomic(&marginal_path, self.marginal_csv()?.as_bytes())?;
        self.write(&json_path)?;
        Ok(DigestSummary {
            digest: self.clone(),
            json_path,
            best_path,
            marginal_path,
        })
    }
}

/// The digest sink: rows folded into the digest, the digest written at each chunk end.
struct DigestSink<'a> {
    digest: SweepDigest,
    grid: &'a Grid,
    path: &'a Path,
}

impl RowSink for DigestSink<'_> {
    fn accept(
        &mut self,
        rank: u64,
        idx: &[usize],
        values: &[f64],
        status: Option<&str>,
    ) -> Result<()> {
        self.digest
            .add(self.grid, rank, idx, values, status.is_none());
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        self.digest.settle();
        self.digest.write(self.path)
    }
}

/// Runs the sweep keeping the digest with the `keep` best rows per column instead of the
/// full CSV (see the module docs); `opts` as for the CSV sweep (`resume` continues the
/// digest file from its `done` count). Returns the finished digest and its files.
///
/// Errors: bad spec or options (`InvalidParameter`), a digest to resume that belongs to
/// another sweep (`SweepFile`), I/O, or [`Error::Interrupted`] when `cancel` was set (the
/// digest of every finished chunk is saved).
pub fn run_sweep_digest<E: Evaluator>(
    study: &Study,
    spec: &SweepSpec,
    evaluator: &E,
    keep: usize,
    opts: &SweepOptions<'_>,
) -> Result<DigestSummary> {
    let grid = spec.grid(study)?;
    let range = shard_range(grid.count(), opts.shard)?;
    let columns = spec.columns(evaluator)?;
    let cols: Vec<String> = columns.values.iter().chain(&columns.mac).cloned().collect();
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| Error::io(&opts.out_dir, e))?;
    let stem = sweep_stem(opts.shard);
    let json_path = opts.out_dir.join(format!("{stem}.digest.json"));
    let fresh = SweepDigest::new(&study.name, &grid, study.min_gap, &cols, keep, range);
    let digest = if opts.resume && json_path.exists() {
        let old = SweepDigest::read(&json_path)?;
        if !old.same_sweep(&fresh) || old.start != range.0 || old.end != range.1 {
            return Err(Error::SweepFile {
                path: json_path,
                line: 0,
                reason: "belongs to a different sweep (study, grid, columns, --keep or shard); run without --resume".into(),
            });
        }
        old
    } else {
        fresh
    };
    let done = digest.done;
    let mut sink = DigestSink {
        digest,
        grid: &grid,
        path: &json_path,
    };
    let t0 = Instant::now();
    sweep_rows(
        &grid,
        range,
        done,
        spec,
        evaluator,
        &mut sink,
        opts.observer.unwrap_or(&Silent),
        opts.cancel,
    )?;
    let wall = t0.elapsed().as_secs_f64();
    let mut digest = sink.digest;
    digest.settle();
    let evaluated = range.1 - range.0 - done;
    digest.timing = Some(Timing {
        wall_s: wall,
        evaluated,
        resumed_rows: done,
        layouts_per_s: if wall > 0.0 {
            evaluated as f64 / wall
        } else {
            0.0
        },
        threads: rayon::current_num_threads(),
    });
    digest.write_all(&opts.out_dir, &stem)
}

/// Merges the digests of the shards `K/N` of one sweep (any order) into the digest the
/// unsharded run writes (`out_dir/sweep.digest.json`, `.best.csv`, `.marginal.csv`).
///
/// Errors ([`Error::SweepFile`]): a shard of another sweep, an unfinished shard, or slices
/// that do not tile the candidates.
pub fn merge_digests(files: &[PathBuf], out_dir: &Path) -> Result<DigestSummary> {
    if files.is_empty() {
        return Err(Error::invalid("merge", "no shard files given"));
    }
    let bad = |path: &Path, reason: String| Error::SweepFile {
        path: path.to_path_buf(),
        line: 0,
        reason,
    };
    let mut parts = Vec::with_capacity(files.len());
    for f in files {
        parts.push((f.clone(), SweepDigest::read(f)?));
    }
    parts.sort_by_key(|p| p.1.start);
    let mut merged = parts[0].1.without_timing();
    if merged.start != 0 {
        return Err(bad(
            &parts[0].0,
            format!("slice starts at {}, not 0", merged.start),
        ));
    }
    for (path, d) in &parts {
        if d.done != d.end - d.start {
            return Err(bad(
                path,
                format!("unfinished: {} of {} candidates", d.done, d.end - d.start),
            ));
        }
    }
    for (path, d) in &parts[1..] {
        if !d.same_sweep(&merged) {
            return Err(bad(
                path,
                "belongs to a different sweep than the first".into(),
            ));
        }
        if d.start != merged.end {
            return Err(bad(
                path,
                format!("slice starts at {} instead of {}", d.start, merged.end),
            ));
        }
        merged.end = d.end;
        merged.done += d.done;
        merged.failed += d.failed;
        let keep = merged.keep;
        for (m, c) in merged.columns.iter_mut().zip(&d.columns) {
            m.merge(c, keep);
        }
    }
    if merged.end != merged.grid.candidates {
        return Err(bad(
            &parts[parts.len() - 1].0,
            format!(
                "the shards cover {} of {} candidates",
                merged.end, merged.grid.candidates
            ),
        ));
    }
    merged.settle();
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    merged.write_all(out_dir, &sweep_stem(None))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact_sum(values: &[f64]) -> f64 {
        let mut p = Vec::new();
        for &v in values {
            add_exact(&mut p, v);
        }
        round_exact(&p)
    }

    #[test]
    fn exact_sum_matches_closed_forms_works() {
        // 1 + 1e100 + 1 − 1e100 = 2 exactly (naive summation gives 0).
        let same = |a: f64, b: f64| assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
        same(exact_sum(&[1.0, 1e100, 1.0, -1e100]), 2.0);
        // Σ 0.1 (ten times): the exact sum of the ten doubles 0.1 rounds to 1.0.
        same(exact_sum(&[0.1; 10]), 1.0);
        // 2⁵³ + 1 + 2⁻⁵⁰: half-way case decided by the tail (rounds up to 2⁵³ + 2).
        let t = 2f64.powi(53);
        same(exact_sum(&[t, 1.0, 2f64.powi(-50)]), t + 2.0);
        same(exact_sum(&[t, 1.0]), t);
    }

    #[test]
    fn canonical_expansion_is_order_free_works() {
        let v: Vec<f64> = (0..500)
            .map(|i| ((i as f64) * 0.37).sin() * 10f64.powi(i % 17 - 8))
            .collect();
        let mut a = Vec::new();
        for &x in &v {
            add_exact(&mut a, x);
        }
        let mut b = Vec::new();
        for &x in v.iter().rev() {
            add_exact(&mut b, x);
        }
        let ca = canonical(&a.iter().rev().copied().collect::<Vec<_>>());
        let cb = canonical(&b.iter().rev().copied().collect::<Vec<_>>());
        assert_eq!(ca, cb);
        assert_eq!(round_exact(&a).to_bits(), round_exact(&b).to_bits());
        // Split in two halves, canonical of the concatenation: the same terms.
        let (l, r) = v.split_at(213);
        let (mut pl, mut pr) = (Vec::new(), Vec::new());
        l.iter().for_each(|&x| add_exact(&mut pl, x));
        r.iter().for_each(|&x| add_exact(&mut pr, x));
        let mut both: Vec<f64> = canonical(&pl.iter().rev().copied().collect::<Vec<_>>());
        both.extend(canonical(&pr.iter().rev().copied().collect::<Vec<_>>()));
        assert_eq!(canonical(&both), ca);
    }

    #[test]
    fn better_breaks_ties_by_rank_works() {
        assert!(better(Sense::Max, 2.0, 9, 1.0, 0));
        assert!(better(Sense::Min, 1.0, 9, 2.0, 0));
        assert!(better(Sense::Max, 1.0, 3, 1.0, 4));
        assert!(!better(Sense::Max, 1.0, 4, 1.0, 3));
        assert!(!better(Sense::Min, 1.0, 4, 1.0, 4));
    }
}
