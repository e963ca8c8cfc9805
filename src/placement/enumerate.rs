//! The one enumeration of feasible layouts: the feasibility rule, the uniform grid of a
//! placement sweep with its rank/unrank (shards, resume), and the ordered combinations of
//! arbitrary start values (the optimiser's grid method). Every loop over layouts walks
//! one of these.
//!
//! # Feasibility
//! P pairs of length `L_p` on a beam of length L, neighbours at least g (`min_gap`) apart:
//! the starts satisfy `0 ≤ a_1`, `a_{j+1} ≥ a_j + L_p + g`, `a_P ≤ L − L_p`
//! ([`Feasibility::contains`], with a round-off slack of 1e-12 L).
//!
//! # Grid
//! //! Pair starts lie on the grid `a = i·Δx`, `i = 0, 1, …, n − 1`, with
//! `n = ⌊(L − L_p)/Δx⌋ + 1` (the end point `L − L_p` is included when it is on the grid
//! within 1e-9 relative). A layout of P pairs is an index tuple `i_1 < i_2 < … < i_P` with
//! `i_{j+1} − i_j ≥ s`, `s = ⌈(L_p + g)/Δx⌉` (g = `min_gap`, again with a 1e-9 relative
//! slack), i.e. `a_{j+1} ≥ a_j + L_p + g`.
//!
//! Substituting `b_j = i_j − (j − 1)(s − 1)` maps layouts one-to-one and in order onto
//! strictly increasing P-subsets of `{0, …, n' − 1}`, `n' = n − (P − 1)(s − 1)`, so
//!
//! ```text
//! count = C(n', P)
//! ```
//!
//! and a layout's rank in lexicographic order is the rank of its combination. The grid is
//! therefore counted, sliced (shards, resume) and walked without materialising it.

use crate::error::{Error, Param, Result};
use crate::model::{Arm, Layout};

/// Relative round-off slack (of the beam length) of the feasibility rule.
const FEASIBLE_SLACK: f64 = 1e-12;

/// The feasibility rule of a layout (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feasibility {
    /// Beam length L (m).
    pub beam_length: f64,
    /// Patch length L_p (m).
    pub patch_length: f64,
    /// Minimum gap g between neighbouring pairs (m).
    pub min_gap: f64,
}

impl Feasibility {
    /// The rule for pairs of length `patch_length` (m) on a beam of `beam_length` (m),
    /// neighbours at least `min_gap` (m) apart.
    pub fn new(beam_length: f64, patch_length: f64, min_gap: f64) -> Self {
        Feasibility {
            beam_length,
            patch_length,
            min_gap,
        }
    }

    /// The rule for the arm's actuator on its beam.
    pub fn from_arm(arm: &Arm, min_gap: f64) -> Self {
        Self::new(arm.beam.length, arm.actuator.length, min_gap)
    }

    /// Round-off slack of the rule, 1e-12 L (m).
    pub fn tolerance(&self) -> f64 {
        FEASIBLE_SLACK * self.beam_length
    }

    /// The last admissible start `L − L_p` (m).
    pub fn last_start(&self) -> f64 {
        self.beam_length - self.patch_length
    }

    /// The pitch `L_p + g` (m): least distance between neighbouring starts.
    pub fn pitch(&self) -> f64 {
        self.patch_length + self.min_gap
    }

    /// True if one pair may start at `a` (m): `0 ≤ a ≤ L − L_p` within the slack.
    pub fn admits_start(&self, a: f64) -> bool {
        let tol = self.tolerance();
        a >= -tol && a <= self.last_start() + tol
    }

    /// True if a pair at `next` (m) may follow one at `prev`: `next − prev ≥ L_p + g`
    /// within the slack.
    pub fn admits_neighbours(&self, prev: f64, next: f64) -> bool {
        next - prev >= self.pitch() - self.tolerance()
    }

    /// True if `starts` (ascending, finite) is a feasible layout.
    pub fn contains(&self, starts: &[f64]) -> bool {
        starts.iter().all(|a| a.is_finite())
            && starts.first().is_some_and(|&a| self.admits_start(a))
            && starts.last().is_some_and(|&a| self.admits_start(a))
            && starts
                .windows(2)
                .all(|w| self.admits_neighbours(w[0], w[1]))
    }

    /// Every feasible layout of `pairs` pairs whose starts are taken, in increasing
    /// order, from `values` (sorted ascending, distinct); lexicographic order (depth
    /// first). Infeasible combinations are never produced.
    pub fn combinations(&self, values: &[f64], pairs: usize) -> Vec<Layout> {
        let mut out = Vec::new();
        let mut current = Vec::with_capacity(pairs);
        self.extend(values, pairs, 0, &mut current, &mut out);
        out
    }

    fn extend(
        &self,
        values: &[f64],
        pairs: usize,
        from: usize,
        current: &mut Vec<f64>,
        out: &mut Vec<Layout>,
    ) {
        if current.len() == pairs {
            if self.contains(current) {
                out.push(Layout::new(current.clone()));
            }
            return;
        }
        for (i, &v) in values.iter().enumerate().skip(from) {
            if current
                .last()
                .is_some_and(|&prev| !self.admits_neighbours(prev, v))
                || !self.admits_start(v)
            {
                continue;
            }
            current.push(v);
            self.extend(values, pairs, i + 1, current, out);
            current.pop();
        }
    }
}

/// Relative slack on grid arithmetic (end point on the grid, separation in steps).
const GRID_SLACK: f64 = 1e-9;

/// The grid of ordered, non-overlapping layouts of `pairs` pairs (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    step: f64,
    pairs: usize,
    points: usize,
    separation: usize,
    /// `Some(N)` when `1/Δx` is an integer N within 1e-9: positions are then `i / N`,
    /// which is the correctly rounded decimal (e.g. exactly the double nearest 0.255).
    inverse: Option<f64>,
    count: u64,
}

impl Grid {
    /// The grid for `pairs` pairs of the arm's actuator at step `step` (m), keeping
    /// `min_gap` (m) between neighbouring pairs.
    ///
    /// Errors (`InvalidParameter`) if the step is not positive and finite, `pairs` is 0,
    /// the gap is negative, the count overflows u64, or no layout fits.
    pub fn new(arm: &Arm, step: f64, pairs: usize, min_gap: f64) -> Result<Self> {
        if !(step.is_finite() && step > 0.0) {
            return Err(Error::param(
                Param::GridStep,
                format!("step {step} m must be positive"),
            ));
        }
        if pairs == 0 {
            return Err(Error::param(
                Param::Pairs,
                "a sweep needs at least one pair",
            ));
        }
        if !(min_gap.is_finite() && min_gap >= 0.0) {
            return Err(Error::invalid(
                "placement.min_gap",
                format!("min_gap {min_gap} m must be ≥ 0"),
            ));
        }
        let rule = Feasibility::from_arm(arm, min_gap);
        let span = rule.last_start();
        if span < -GRID_SLACK * arm.beam.length {
            return Err(Error::invalid(
                "actuator.length",
                format!(
                    "the patch length {} m exceeds the beam length {} m",
                    arm.actuator.length, arm.beam.length
                ),
            ));
        }
        let points = (span.max(0.0) / step * (1.0 + GRID_SLACK)).floor() as usize + 1;
        let sep_steps = rule.pitch() / step * (1.0 - GRID_SLACK);
        let separation = (sep_steps.ceil() as usize).max(1);
        let grid = Self::from_parts(step, pairs, points, separation)?;
        if grid.count == 0 {
            return Err(Error::param(
                Param::Pairs,
                format!(
                    "no layout of {pairs} pairs of length {} m with gap {min_gap} m fits on the {} m beam at step {step} m",
                    arm.actuator.length, arm.beam.length
                ),
            ));
        }
        Ok(grid)
    }

    /// A grid from its parts: step (m), pairs, number of grid points n and the minimum
    /// index separation s (as reported by [`Grid::points`], [`Grid::separation`]).
    /// Used to rebuild a grid from a sweep's metadata. The count may be 0.
    pub fn from_parts(step: f64, pairs: usize, points: usize, separation: usize) -> Result<Self> {
        assert!(
            pairs > 0 && separation > 0,
            "grid needs pairs ≥ 1 and separation ≥ 1"
        );
        let inv = 1.0 / step;
        let inverse = ((inv - inv.round()).abs() <= GRID_SLACK * inv && inv.round() >= 1.0)
            .then(|| inv.round());
        let reduced = points as i128 - (pairs as i128 - 1) * (separation as i128 - 1);
        let count = if reduced < pairs as i128 {
            0
        } else {
            binomial(reduced as u64, pairs as u64).ok_or_else(|| {
                Error::param(
                    Param::GridStep,
                    format!("the grid of {pairs} pairs on {points} points is too large to count"),
                )
            })?
        };
        Ok(Grid {
            step,
            pairs,
            points,
            separation,
            inverse,
            count,
        })
    }

    /// Grid step Δx (m).
    pub fn step(&self) -> f64 {
        self.step
    }

    /// Number of pairs P.
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// Number of grid points n of one pair start.
    pub fn points(&self) -> usize {
        self.points
    }

    /// Minimum index separation s of neighbouring pairs.
    pub fn separation(&self) -> usize {
        self.separation
    }

    /// Number of layouts, `C(n − (P − 1)(s − 1), P)`.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Position (m) of grid point `i`: `i/N` when `Δx = 1/N`, else `i·Δx`.
    pub fn position(&self, i: usize) -> f64 {
        match self.inverse {
            Some(n) => i as f64 / n,
            None => i as f64 * self.step,
        }
    }

    fn reduced(&self) -> usize {
        self.points - (self.pairs - 1) * (self.separation - 1)
    }

    /// Grid indices of the layout of rank `rank` (lexicographic order) into `idx` (len P).
    #[track_caller]
    pub fn unrank(&self, mut rank: u64, idx: &mut [usize]) {
        assert_eq!(idx.len(), self.pairs, "index buffer length ≠ pairs");
        assert!(rank < self.count, "rank {rank} ≥ count {}", self.count);
        let n = self.reduced() as u64;
        let p = self.pairs as u64;
        let mut v = 0u64;
        for j in 0..p {
            loop {
                // Combinations with b_j = v: choose the remaining p−1−j from above v.
                let c = binomial(n - 1 - v, p - 1 - j).expect("fits: ≤ count");
                if rank < c {
                    break;
                }
                rank -= c;
                v += 1;
            }
            idx[j as usize] = v as usize + j as usize * (self.separation - 1);
            v += 1;
        }
    }

    /// Advances `idx` to the next layout in lexicographic order; false after the last.
    #[track_caller]
    pub fn advance(&self, idx: &mut [usize]) -> bool {
        assert_eq!(idx.len(), self.pairs, "index buffer length ≠ pairs");
        let p = self.pairs;
        let n = self.reduced();
        let gap = self.separation - 1;
        for j in (0..p).rev() {
            let b = idx[j] - j * gap;
            if b < n - p + j {
                let b = b + 1;
                for (k, slot) in idx.iter_mut().enumerate().skip(j) {
                    *slot = b + (k - j) + k * gap;
                }
                return true;
            }
        }
        false
    }

    /// The positions (m) of the grid points `0 … n − 1`.
    pub fn positions(&self) -> Vec<f64> {
        (0..self.points).map(|i| self.position(i)).collect()
    }

    /// Every layout of the grid, in rank (lexicographic) order.
    pub fn layouts(&self) -> Vec<Layout> {
        let mut out = Vec::with_capacity(usize::try_from(self.count).unwrap_or(0));
        if self.count == 0 {
            return out;
        }
        let mut idx = vec![0; self.pairs];
        let mut starts = vec![0.0; self.pairs];
        self.unrank(0, &mut idx);
        loop {
            self.starts(&idx, &mut starts);
            out.push(Layout::new(starts.clone()));
            if !self.advance(&mut idx) {
                break;
            }
        }
        out
    }

    /// Pair starts (m) of the layout with grid indices `idx` into `starts`.
    #[track_caller]
    pub fn starts(&self, idx: &[usize], starts: &mut [f64]) {
        assert_eq!(
            idx.len(),
            starts.len(),
            "index and start buffers differ in length"
        );
        for (a, &i) in starts.iter_mut().zip(idx) {
            *a = self.position(i);
        }
    }
}

/// The rank range `[start, end)` of shard `k` (1-based) of `n` over `count` candidates:
/// `start = ⌊(k−1)·count/n⌋`, `end = ⌊k·count/n⌋`.
pub fn shard_range(count: u64, shard: Option<(usize, usize)>) -> Result<(u64, u64)> {
    match shard {
        None => Ok((0, count)),
        Some((k, n)) => {
            if n == 0 || k == 0 || k > n {
                return Err(Error::param(
                    Param::Shard,
                    format!("shard {k}/{n}: need 1 ≤ K ≤ N"),
                ));
            }
            let at = |j: usize| ((j as u128 * count as u128) / n as u128) as u64;
            Ok((at(k - 1), at(k)))
        }
    }
}

/// Binomial coefficient C(n, k), `None` on u64 overflow.
fn binomial(n: u64, k: u64) -> Option<u64> {
    if k > n {
        return Some(0);
    }
    let k = k.min(n - k);
    let mut c: u128 = 1;
    for i in 0..k {
        // c·(n−i)/(i+1) is exact: c = C(n, i) and C(n, i+1) = C(n, i)(n−i)/(i+1).
        c = c.checked_mul((n - i) as u128)? / (i as u128 + 1);
    }
    u64::try_from(c).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binomial_works() {
        assert_eq!(binomial(5, 2), Some(10));
        assert_eq!(binomial(322, 2), Some(51681));
        assert_eq!(binomial(3, 5), Some(0));
        assert_eq!(binomial(10, 0), Some(1));
        assert_eq!(binomial(1000, 500), None);
    }

    #[test]
    fn feasibility_works() {
        // L = 1, L_p = 0.1, g = 0.05: pitch 0.15, last start 0.9.
        let rule = Feasibility::new(1.0, 0.1, 0.05);
        assert!(rule.contains(&[0.0, 0.15, 0.9]));
        assert!(!rule.contains(&[0.0, 0.149]));
        assert!(!rule.contains(&[-0.001, 0.5]));
        assert!(!rule.contains(&[0.2, 0.901]));
        assert!(!rule.contains(&[0.2, f64::NAN]));
        assert!(!rule.contains(&[]));
    }

    #[test]
    fn combinations_match_grid_works() {
        // The combinations of a grid's positions are the grid's layouts, in order; their
        // number is the closed-form count C(n', P).
        let rule = Feasibility::new(1.0, 0.1, 0.05);
        for pairs in 1..=3 {
            let g = Grid::from_parts(0.05, pairs, 19, 3).unwrap();
            let combos = rule.combinations(&g.positions(), pairs);
            let layouts = g.layouts();
            assert_eq!(combos.len() as u64, g.count());
            for (c, l) in combos.iter().zip(&layouts) {
                for (x, y) in c.starts().iter().zip(l.starts()) {
                    assert!((x - y).abs() <= 1e-15, "{x} vs {y}");
                }
            }
        }
        // P = 2 on n = 19 points, s = 3: C(19 − 2, 2) = 136.
        assert_eq!(Grid::from_parts(0.05, 2, 19, 3).unwrap().count(), 136);
    }

    #[test]
    fn unrank_advance_agree_works() {
        for (points, pairs, sep) in [(10, 1, 1), (12, 2, 3), (15, 3, 4), (9, 3, 1)] {
            let g = Grid::from_parts(0.01, pairs, points, sep).unwrap();
            let mut walk = vec![0; pairs];
            g.unrank(0, &mut walk);
            let mut ranked = vec![0; pairs];
            for r in 0..g.count() {
                g.unrank(r, &mut ranked);
                assert_eq!(ranked, walk, "rank {r}");
                let more = g.advance(&mut walk);
                assert_eq!(more, r + 1 < g.count());
            }
        }
    }
}
