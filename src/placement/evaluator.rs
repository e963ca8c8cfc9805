//! What a sweep computes per candidate layout: the [`Evaluator`] role.
//!
//! An evaluator names its value columns (frequencies `f1_hz … fm_hz` first, then criteria
//! such as `max_freq`, `controllability`, `j_vib`, `j_res`) and fills one row per layout.
//! It may also sample mode shapes at fixed points so the sweep can check mode identity
//! between neighbouring candidates with the modal assurance criterion (MAC).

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
