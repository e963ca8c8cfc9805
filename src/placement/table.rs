//! The table of a sweep in memory: the rows `a1_m … aP_m`, value columns, `status` of a
//! sweep CSV, as filled by [`super::TableSink`] (reading the file back lives with the file
//! formats, in the output layer).

use std::borrow::Cow;

/// A sweep CSV in memory: `a1_m … aP_m`, value columns, `status`.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepTable {
    /// The header fields.
    pub header: Vec<String>,
    /// Number of pairs P (the `a*_m` columns).
    pub pairs: usize,
    /// Names of the value columns (between the starts and `status`).
    pub columns: Vec<String>,
    /// Pair starts (m), row-major `rows × pairs`.
    pub starts: Vec<f64>,
    /// Values, row-major `rows × columns`; NaN where empty (failed candidates).
    pub values: Vec<f64>,
    /// Status of each row: `ok` (borrowed, so a table of millions of good rows holds no
    /// string per row) or the error message.
    pub status: Vec<Cow<'static, str>>,
}

impl SweepTable {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.status.len()
    }

    /// Pair starts of row `r` (m).
    pub fn start(&self, r: usize) -> &[f64] {
        &self.starts[r * self.pairs..(r + 1) * self.pairs]
    }

    /// Value of column `c` in row `r`.
    pub fn value(&self, r: usize, c: usize) -> f64 {
        self.values[r * self.columns.len() + c]
    }

    /// Index of the value column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}
