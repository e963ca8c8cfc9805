//! The `sweep` command minus flags and printing: the checked plan of an exhaustive
//! placement sweep (criteria evaluator, sweep spec, grid, shard slice), the resume check
//! against the study of the run being continued, the run through the sweep file of the
//! output layer, and the plots.
//!
//! Every ordered, non-overlapping layout of `pairs` pairs with starts on the grid
//! `a = i·Δx` is evaluated by a [`CriteriaEvaluator`] (frequencies and the requested
//! criteria) in parallel and written to `sweep.csv` (candidate order, flushed chunk by
//! chunk) and `sweep.json`; see [`crate::output::run_sweep`].

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::config::study_to_toml;
use crate::error::{Error, Param, Result};
use crate::model::{ControllerKind, Study};
use crate::output::{
    run_sweep, run_sweep_digest, with_queue, CommitQueue, DigestSummary, SweepOptions, SweepSummary,
};
use crate::placement::{
    shard_range, CriteriaEvaluator, Criterion, FrequencySolver, Grid, Observer, SweepSpec,
};

/// Largest sweep (layouts of the whole grid) whose every row is kept by default: above it,
/// a sweep without an explicit choice keeps its digest with the [`DIGEST_KEEP`] best
/// layouts per column (a 2-pair 1 mm sweep, 51,681 rows, writes 5.5 MB of CSV; three pairs,
/// 3.74 M rows, would write ≈ 400 MB).
pub const FULL_CSV_LIMIT: u64 = 1_000_000;

/// Layouts per column that the digest keeps when a large sweep switches to it by default
/// (see [`FULL_CSV_LIMIT`]).
pub const DIGEST_KEEP: usize = 100;

/// What a sweep computes, in logical parameters.
#[derive(Debug, Clone)]
pub struct SweepRequest {
    /// Number of pairs placed on the grid (≥ 1).
    pub pairs: usize,
    /// Grid step Δx of the pair starts (m).
    pub step: f64,
    /// Criteria columns besides the frequencies.
    pub criteria: Vec<Criterion>,
    /// Controller of the closed-loop criteria.
    pub controller: ControllerKind,
    /// How the frequency columns are computed.
    pub method: FrequencySolver,
    /// Mode-identity (MAC) check.
    pub mac: bool,
    /// Candidates per flush to the CSV; `None`: automatic.
    pub chunk: Option<usize>,
    /// Continue the sweep of the output folder.
    pub resume: bool,
    /// Only slice K of N of the candidates.
    pub shard: Option<(usize, usize)>,
}

/// A checked sweep: everything a run needs, built before anything is written (bad input
/// leaves no output behind).
#[derive(Debug)]
pub struct SweepPlan {
    evaluator: CriteriaEvaluator,
    spec: SweepSpec,
    grid: Grid,
    start: u64,
    end: u64,
    resume: bool,
    shard: Option<(usize, usize)>,
}

impl SweepPlan {
    /// Checks `request` on `study` and builds the evaluator, spec and grid.
    ///
    /// Errors (bad input): as [`CriteriaEvaluator::new`], [`SweepSpec::grid`],
    /// [`shard_range`]; a chunk of 0 candidates ([`Param::Chunk`]).
    pub fn new(study: &Study, request: &SweepRequest) -> Result<Self> {
        let evaluator = CriteriaEvaluator::new(
            study,
            study.modes.count,
            &request.criteria,
            request.controller,
        )?
        .with_frequency_solver(request.method)?;
        let mut spec = SweepSpec::new(request.pairs, request.step).with_mac(request.mac);
        if let Some(c) = request.chunk {
            if c == 0 {
                return Err(Error::param(
                    Param::Chunk,
                    "need at least 1 candidate per chunk",
                ));
            }
            spec = spec.with_chunk(c);
        }
        let grid = spec.grid(study)?;
        let (start, end) = shard_range(grid.count(), request.shard)?;
        Ok(SweepPlan {
            evaluator,
            spec,
            grid,
            start,
            end,
            resume: request.resume,
            shard: request.shard,
        })
    }

    /// The grid of the sweep.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The digest's K when this sweep keeps its digest by default: [`DIGEST_KEEP`] when the
    /// whole grid (not only the shard, so that every shard of a sweep agrees) has more than
    /// [`FULL_CSV_LIMIT`] layouts; `None` (every row) otherwise.
    pub fn default_keep(&self) -> Option<usize> {
        (self.grid.count() > FULL_CSV_LIMIT).then_some(DIGEST_KEEP)
    }

    /// Number of layouts this run (its shard) covers.
    pub fn layouts(&self) -> u64 {
        self.end - self.start
    }

    /// With resume, the study of the run being continued (its `study.resolved.toml` in
    /// `out`) must be `study`: rows of two different studies must not be mixed.
    ///
    /// Errors: [`Param::Resume`] when the studies differ.
    pub fn check_resume(&self, study: &Study, out: &Path) -> Result<()> {
        if !self.resume {
            return Ok(());
        }
        let path = out.join("study.resolved.toml");
        match std::fs::read_to_string(&path) {
            Ok(old) if old != study_to_toml(study) => Err(Error::param(
                Param::Resume,
                format!(
                    "{} differs from the study of this run (other study file or flags); run without {} to start afresh",
                    path.display(),
                    crate::config::flag(Param::Resume)
                ),
            )),
            _ => Ok(()),
        }
    }

    /// Runs the sweep into `out` (see [`run_sweep`]), progress to `observer`, stopping
    /// between chunks when `cancel` is set ([`Error::Interrupted`], finished rows saved).
    /// The summary is put in place through `commits` (see [`SweepOptions::commits`]).
    pub fn run(
        &self,
        study: &Study,
        out: &Path,
        observer: Option<&dyn Observer>,
        cancel: Option<&AtomicBool>,
        commits: Option<&CommitQueue>,
    ) -> Result<SweepSummary> {
        let opts = SweepOptions {
            commits,
            ..self.options(out, observer, cancel)
        };
        run_sweep(study, &self.spec, &self.evaluator, &opts)
    }

    /// Runs the sweep into `out` keeping only its digest, the `keep` best layouts per
    /// column (see [`run_sweep_digest`]); progress and cancellation as [`SweepPlan::run`].
    pub fn run_digest(
        &self,
        study: &Study,
        out: &Path,
        keep: usize,
        observer: Option<&dyn Observer>,
        cancel: Option<&AtomicBool>,
    ) -> Result<DigestSummary> {
        let opts = self.options(out, observer, cancel);
        run_sweep_digest(study, &self.spec, &self.evaluator, keep, &opts)
    }

    /// The file options of this plan's run into `out`.
    fn options<'a>(
        &self,
        out: &Path,
        observer: Option<&'a dyn Observer>,
        cancel: Option<&'a AtomicBool>,
    ) -> SweepOptions<'a> {
        SweepOptions {
            out_dir: out.to_path_buf(),
            resume: self.resume,
            shard: self.shard,
            observer,
            cancel,
            commits: None,
        }
    }
}

/// Draws the sweep's plots into `out` (SVG copies with `svg`); none for a shard (its
/// slice is partial; the merge draws them) or without the `plot` feature. The files are put
/// in place through `commits` (the caller's `finish` waits for them), or before this
/// returns with `None`.
pub fn write_plots(
    summary: &SweepSummary,
    out: &Path,
    svg: bool,
    commits: Option<&CommitQueue>,
) -> Result<Vec<PathBuf>> {
    if summary.report.shard.is_some() {
        return Ok(Vec::new());
    }
    #[cfg(feature = "plot")]
    {
        with_queue(commits, out, |commits| {
            crate::plot::sweep::plot_sweep(&summary.table, &summary.report, out, svg, commits)
        })
    }
    #[cfg(not(feature = "plot"))]
    {
        let _ = (out, svg, commits);
        Ok(Vec::new())
    }
}
