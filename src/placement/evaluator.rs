//! What a sweep computes per candidate layout: the [`Evaluator`] role.
//!
//! An evaluator names its value columns (frequencies `f1_hz … fm_hz` first, then criteria
//! such as `max_freq`, `controllability`, `j_vib`, `j_res`) and fills one row per layout.
//! It may also sample mode shapes at fixed points so the sweep can check mode identity
//! between neighbouring candidates with the modal assurance criterion (MAC).
//!
//! An evaluator that computes several candidates faster together (the closed-loop runs of
//! [`crate::placement::CriteriaEvaluator`], [`crate::sim::LOCKSTEP_LANES`] at once) says so
//! with [`Evaluator::lanes`] and takes them through [`Evaluator::evaluate_many`]; its results
//! are those of the candidates evaluated one after another.

use crate::error::Result;
use crate::model::Layout;

/// A function of a candidate layout, evaluated in parallel by the sweep driver.
///
/// The driver keeps one [`Evaluator::Workspace`] per worker thread and calls
/// [`Evaluator::evaluate`] for many layouts with it, so evaluation should not allocate.
pub trait Evaluator: Sync {
    /// Scratch memory of one worker.
    type Workspace: Send;

    /// A fresh workspace.
    fn workspace(&self) -> Self::Workspace;

    /// Names of the value columns, e.g. `["f1_hz", "f2_hz", "max_freq"]`.
    fn columns(&self) -> Vec<String>;

    /// Reference value of each column, if any (e.g. the bare-beam frequency f_k⁰ for
    /// `fk_hz`); same length as [`Evaluator::columns`]. Defaults to none.
    fn baseline(&self) -> Vec<Option<f64>> {
        vec![None; self.columns().len()]
    }

    /// Number of modes whose shapes [`Evaluator::evaluate`] can sample (the first
    /// `shape_modes` frequency columns). Defaults to 0 (no mode-identity check).
    fn shape_modes(&self) -> usize {
        0
    }

    /// Sample points per mode shape. Defaults to 0.
    fn shape_points(&self) -> usize {
        0
    }

    /// The status of the row just evaluated when [`Evaluator::evaluate`] returned `Ok`
    /// but the row is not `ok` (e.g. its closed-loop columns failed, or its run is
    /// physically invalid); `None`: `ok`. Taken from the workspace. Defaults to `None`.
    fn note(&self, _ws: &mut Self::Workspace) -> Option<String> {
        None
    }

    /// True when a row depends on the candidates evaluated before it with the same
    /// workspace (a warm start: equal to rounding, not bit for bit). The sweep driver then
    /// evaluates in chains of `CHAIN` ranks ([`crate::placement::sweep_rows`]), calling
    /// [`Evaluator::restart`] before each, so that a row is a function of its rank alone.
    /// Defaults to false.
    fn warm_starts(&self) -> bool {
        false
    }

    /// Forgets the warm start: the next evaluation with `ws` starts from scratch.
    /// Defaults to doing nothing.
    fn restart(&self, _ws: &mut Self::Workspace) {}

    /// Evaluates `layout` as far as the candidates after it need it: their warm start and,
    /// with `shapes`, its sampled shapes for their MAC (a chain member whose row belongs to
    /// another block, or a block's predecessor: its row is not kept). `Ok` exactly when
    /// [`Evaluator::evaluate`] would be, and leaves `ws` as it would for the next
    /// evaluation's result; `values` are scratch. Defaults to [`Evaluator::evaluate`].
    fn seed(
        &self,
        ws: &mut Self::Workspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()> {
        self.evaluate(ws, layout, values, shapes)
    }

    /// Evaluates `layout` into `values` (len = number of columns). When `shapes` is not
    /// empty (len = `shape_modes · shape_points`), also writes mode k's sampled shape to
    /// `shapes[k·points .. (k+1)·points]`. An `Err` marks this candidate failed; the sweep
    /// goes on.
    fn evaluate(
        &self,
        ws: &mut Self::Workspace,
        layout: &Layout,
        values: &mut [f64],
        shapes: &mut [f64],
    ) -> Result<()>;

    /// How many candidates [`Evaluator::evaluate_many`] takes at once to advantage (the
    /// sweep driver hands it groups of up to this many consecutive candidates). Defaults
    /// to 1.
    fn lanes(&self) -> usize {
        1
    }

    /// Evaluates the `n = layouts.len()` candidates of `layouts` (n ≥ 1): candidate i's
    /// values go to `values[i·c .. (i+1)·c]` (`c` = number of columns, `values.len() = n·c`),
    /// its shapes, when `shapes` is not empty, to `shapes[i·s .. (i+1)·s]`
    /// (`s = shape_modes · shape_points`, `shapes.len() = n·s`), and `out[i]` is `Ok` with
    /// the row's [`Evaluator::note`] or the candidate's `Err` (`out.len() = n`).
    ///
    /// Contract: every value, shape, note and error equals what [`Evaluator::evaluate`] then
    /// [`Evaluator::note`] give for the candidates one after another with `ws` (warm starts
    /// included), and `ws` is left as that sequence leaves it. Defaults to exactly that
    /// sequence.
    #[track_caller]
    fn evaluate_many(
        &self,
        ws: &mut Self::Workspace,
        layouts: &[Layout],
        values: &mut [f64],
        shapes: &mut [f64],
        out: &mut [Result<Option<String>>],
    ) {
        let (cols, len) = lane_strides(layouts.len(), values, shapes, out);
        for (i, layout) in layouts.iter().enumerate() {
            let vals = &mut values[i * cols..(i + 1) * cols];
            let shape = &mut shapes[i * len..(i + 1) * len];
            out[i] = self
                .evaluate(ws, layout, vals, shape)
                .map(|()| self.note(ws));
        }
    }
}

/// The per-candidate strides `(columns, shape length)` of the buffers of
/// [`Evaluator::evaluate_many`] for `n` candidates; panics (a bug) when the buffers do not
/// split into `n` equal parts or `n` is 0.
#[track_caller]
pub(crate) fn lane_strides<T>(
    n: usize,
    values: &[f64],
    shapes: &[f64],
    out: &[T],
) -> (usize, usize) {
    assert!(n > 0, "evaluate_many of no candidate");
    assert_eq!(out.len(), n, "one result per candidate");
    assert_eq!(values.len() % n, 0, "values do not split into candidates");
    assert_eq!(shapes.len() % n, 0, "shapes do not split into candidates");
    (values.len() / n, shapes.len() / n)
}

/// Which extreme of a column is best.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sense {
    /// Larger is better (frequencies, `max_freq`, `controllability`).
    Max,
    /// Smaller is better (`j_vib`, `j_res`).
    Min,
}

impl Sense {
    /// The word written in result files: `"max"` or `"min"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Sense::Max => "max",
            Sense::Min => "min",
        }
    }
}

/// The sense of a known column name: `f<k>_hz` → max; a criterion's column → its sense
/// (from the criteria registry: `max_freq`, `controllability` → max; `j_vib`, `j_res` →
/// min); anything else (e.g. `mac_f1`) → `None`.
pub fn column_sense(name: &str) -> Option<Sense> {
    if is_frequency_column(name) {
        Some(Sense::Max)
    } else {
        super::criteria::Criterion::from_column(name).map(|c| c.sense())
    }
}

/// True for `f<k>_hz` column names.
pub fn is_frequency_column(name: &str) -> bool {
    name.strip_prefix('f')
        .and_then(|r| r.strip_suffix("_hz"))
        .is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
}

/// MAC of two sampled shapes, `(φ_aᵀφ_b)² / ((φ_aᵀφ_a)(φ_bᵀφ_b))` ∈ [0, 1], insensitive to
/// sign and scale; NaN if either shape is zero.
#[track_caller]
pub fn mac(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "MAC of shapes of different lengths");
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        ab += x * y;
        aa += x * x;
        bb += y * y;
    }
    if aa > 0.0 && bb > 0.0 {
        ab * ab / (aa * bb)
    } else {
        f64::NAN
    }
}

/// Checks the contract of [`Evaluator::evaluate_many`] on `layouts`: against
/// [`Evaluator::evaluate`] + [`Evaluator::note`] one after another with one workspace,
/// values and shapes bit for bit (rows that succeeded), notes and errors as strings; then
/// the workspaces evaluate `next` alike. Returns the results (errors as strings).
#[cfg(test)]
#[track_caller]
pub(crate) fn assert_many_is_one_by_one<E: Evaluator>(
    e: &E,
    layouts: &[Layout],
    next: &Layout,
) -> Vec<std::result::Result<Option<String>, String>> {
    let n = layouts.len();
    let cols = e.columns().len();
    let sl = e.shape_modes() * e.shape_points();
    let (mut one, mut many) = (e.workspace(), e.workspace());
    let (mut want_v, mut want_s) = (vec![0.0; n * cols], vec![0.0; n * sl]);
    let mut want = Vec::new();
    for (i, l) in layouts.iter().enumerate() {
        let vals = &mut want_v[i * cols..(i + 1) * cols];
        let r = e.evaluate(&mut one, l, vals, &mut want_s[i * sl..(i + 1) * sl]);
        want.push(r.map(|()| e.note(&mut one)).map_err(|x| x.to_string()));
    }
    let (mut got_v, mut got_s) = (vec![0.0; n * cols], vec![0.0; n * sl]);
    let mut out: Vec<Result<Option<String>>> = (0..n).map(|_| Ok(None)).collect();
    e.evaluate_many(&mut many, layouts, &mut got_v, &mut got_s, &mut out);
    let got: Vec<_> = out
        .into_iter()
        .map(|r| r.map_err(|x| x.to_string()))
        .collect();
    assert_eq!(got, want);
    let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    for i in (0..n).filter(|&i| want[i].is_ok()) {
        let (c, s) = (i * cols..(i + 1) * cols, i * sl..(i + 1) * sl);
        assert!(
            same(&want_v[c.clone()], &got_v[c]),
            "values of candidate {i}"
        );
        assert!(
            same(&want_s[s.clone()], &got_s[s]),
            "shapes of candidate {i}"
        );
    }
    let (mut a, mut b) = (vec![0.0; cols], vec![0.0; cols]);
    let ra = e
        .evaluate(&mut one, next, &mut a, &mut [])
        .map_err(|x| x.to_string());
    let rb = e
        .evaluate(&mut many, next, &mut b, &mut [])
        .map_err(|x| x.to_string());
    assert_eq!(ra, rb);
    assert!(same(&a, &b), "the next row after the group");
    want
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_sense_works() {
        assert_eq!(column_sense("f1_hz"), Some(Sense::Max));
        assert_eq!(column_sense("f12_hz"), Some(Sense::Max));
        assert_eq!(column_sense("max_freq"), Some(Sense::Max));
        assert_eq!(column_sense("j_res"), Some(Sense::Min));
        assert_eq!(column_sense("f_hz"), None);
        assert_eq!(column_sense("mac_f1"), None);
    }

    #[test]
    fn mac_works() {
        // Parallel (any sign/scale) → 1; orthogonal → 0; 45° → cos² = 1/2. Exact up to
        // a few roundings: 1e-15.
        assert!((mac(&[1.0, 2.0], &[-2.0, -4.0]) - 1.0).abs() < 1e-15);
        assert!(mac(&[1.0, 0.0], &[0.0, 3.0]).abs() < 1e-15);
        assert!((mac(&[1.0, 0.0], &[1.0, 1.0]) - 0.5).abs() < 1e-15);
        assert!(mac(&[0.0, 0.0], &[1.0, 1.0]).is_nan());
    }
}
