//! Mamdani fuzzy switching gain of the sliding-mode controller (docs/control.md#fuzzy-switching-gain).
//!
//! Inputs `S = clamp(k1 s, −1, 1)`, `DS = clamp(k2 s', −1, 1)`; output `Ψ ∈ [0, 1]`,
//! `ψ = k3 Ψ`. Seven terms NB NM NS ZO PS PM PB:
//!
//! - input terms: triangles centred at `c_i = −1 + i/3` (i = 0…6) of half-width 1/3,
//!   the outer two (NB, PB) saturated to shoulders;
//! - output terms: triangles of half-width 1/6 centred at `j/6` (NB = 0 … PB = 1),
//!   restricted to the universe [0, 1];
//! - min for AND, min clipping (implication), max aggregation, centroid
//!   defuzzification, integrated exactly: on each interval `[j/6, (j+1)/6]` only the
//!   output terms j and j+1 are nonzero, the aggregated membership is the max of mins of
//!   the four lines `w_j, 1 − u, w_{j+1}, u` (`u` the local coordinate), so it is
//!   linear between their pairwise crossings, and the trapezoid rule on each linear piece
//!   integrates `∫μ` and `∫yμ` exactly.
//!
//! Rule table [`RULES`] `Ψ(DS row, S column)` as in docs/control.md#fuzzy-switching-gain.

/// Number of linguistic terms (NB NM NS ZO PS PM PB).
pub const TERMS: usize = 7;

/// Rule consequents (output term index, NB = 0 … PB = 6), indexed `[DS term][S term]`.
pub const RULES: [[usize; TERMS]; TERMS] = [
    [6, 5, 4, 3, 4, 5, 6], // DS = NB: PB PM PS ZO PS PM PB
    [5, 4, 3, 2, 3, 4, 5], // DS = NM: PM PS ZO NS ZO PS PM
    [4, 3, 2, 1, 2, 3, 4], // DS = NS: PS ZO NS NM NS ZO PS
    [3, 2, 1, 0, 1, 2, 3], // DS = ZO: ZO NS NM NB NM NS ZO
    [4, 3, 2, 1, 2, 3, 4], // DS = PS
    [5, 4, 3, 2, 3, 4, 5], // DS = PM
    [6, 5, 4, 3, 4, 5, 6], // DS = PB
];

/// Membership of input `x` in input term `i` (0 = NB … 6 = PB): triangle centred at
/// `−1 + i/3`, half-width 1/3; NB is 1 for `x ≤ −1`, PB is 1 for `x ≥ 1`.
#[inline]
pub fn input_membership(x: f64, i: usize) -> f64 {
    let c = -1.0 + i as f64 / 3.0;
    if (i == 0 && x <= c) || (i == TERMS - 1 && x >= c) {
        return 1.0;
    }
    (1.0 - 3.0 * (x - c).abs()).max(0.0)
}

/// Clip levels `w_j` of the seven output terms for inputs `(S, DS)` (clamped to [−1, 1]).
pub fn clip_levels(s: f64, ds: f64) -> [f64; TERMS] {
    let s = s.clamp(-1.0, 1.0);
    let ds = ds.clamp(-1.0, 1.0);
    // Only the (at most two) neighbouring terms of each input are nonzero.
    let lower = |x: f64| (((x + 1.0) * 3.0).floor().max(0.0) as usize).min(TERMS - 2);
    let (is, id) = (lower(s), lower(ds));
    let mut w = [0.0; TERMS];
    for (r, row) in RULES.iter().enumerate().skip(id).take(2) {
        let mu_ds = input_membership(ds, r);
        if mu_ds <= 0.0 {
            continue;
        }
        for (c, &out) in row.iter().enumerate().skip(is).take(2) {
            let fire = mu_ds.min(input_membership(s, c));
            if fire > w[out] {
                w[out] = fire;
            }
        }
    }
    w
}

/// Aggregated output membership `μ(y) = max_j min(w_j, tri_j(y))` at `y ∈ [0, 1]`.
#[inline]
pub fn aggregated_membership(w: &[f64; TERMS], y: f64) -> f64 {
    let mut mu: f64 = 0.0;
    for (j, &wj) in w.iter().enumerate() {
        let tri = (1.0 - 6.0 * (y - j as f64 / 6.0).abs()).max(0.0);
        mu = mu.max(wj.min(tri));
    }
    mu
}

/// Normalised switching gain `Ψ(S, DS) ∈ [0, 1]`: Mamdani inference and exact centroid.
///
/// Returns 0 if no rule fires (impossible for inputs in [−1, 1], as the terms cover it).
pub fn fuzzy_gain(s: f64, ds: f64) -> f64 {
    let w = clip_levels(s, ds);
    let mut area = 0.0;
    let mut moment = 0.0;
    let h = 1.0 / 6.0;
    for j in 0..TERMS - 1 {
        let (a, b) = (w[j], w[j + 1]);
        if a <= 0.0 && b <= 0.0 {
            continue;
        }
        // Breakpoints in the local coordinate u ∈ [0, 1]: pairwise crossings of the lines
        // a, 1 − u, b, u. Between them μ is linear, so the trapezoid rule is exact:
        // ∫μ = Σ Δ (μ0 + μ1)/2, ∫yμ = Σ Δ (y0 (2μ0 + μ1) + y1 (μ0 + 2μ1))/6.
        let mut pts = [
            0.0,
            1.0,
            (1.0 - a).clamp(0.0, 1.0),
            b.clamp(0.0, 1.0),
            0.5,
            a.clamp(0.0, 1.0),
            (1.0 - b).clamp(0.0, 1.0),
        ];
        // Insertion sort of seven numbers (no allocation, no comparator calls).
        for i in 1..pts.len() {
            let v = pts[i];
            let mut k = i;
            while k > 0 && pts[k - 1] > v {
                pts[k] = pts[k - 1];
                k -= 1;
            }
            pts[k] = v;
        }
        let mu = |u: f64| a.min(1.0 - u).max(b.min(u));
        let y0 = j as f64 * h;
        let (mut u0, mut m0) = (pts[0], mu(pts[0]));
        for &u1 in &pts[1..] {
            let m1 = mu(u1);
            let len = (u1 - u0) * h;
            if len > 0.0 {
                let (ya, yb) = (y0 + u0 * h, y0 + u1 * h);
                area += 0.5 * len * (m0 + m1);
                moment += len / 6.0 * (ya * (2.0 * m0 + m1) + yb * (m0 + 2.0 * m1));
            }
            (u0, m0) = (u1, m1);
        }
    }
    if area > 0.0 {
        moment / area
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rule_table_pattern_works() {
        // The table is |i − 3| + |j − 3| capped at 6 (a check that it was typed right).
        for (i, row) in RULES.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                let d = (i as i64 - 3).unsigned_abs() + (j as i64 - 3).unsigned_abs();
                assert_eq!(v, (d as usize).min(6));
            }
        }
    }

    #[test]
    fn clip_levels_match_all_rules_works() {
        // The two-term shortcut equals the loop over all 49 rules.
        for i in 0..=60 {
            for j in 0..=60 {
                let (s, ds) = (-1.0 + i as f64 / 30.0, -1.0 + j as f64 / 30.0);
                let mut w = [0.0f64; TERMS];
                for (r, row) in RULES.iter().enumerate() {
                    for (c, &out) in row.iter().enumerate() {
                        w[out] = w[out].max(input_membership(ds, r).min(input_membership(s, c)));
                    }
                }
                let fast = clip_levels(s, ds);
                for k in 0..TERMS {
                    assert!((w[k] - fast[k]).abs() < 1e-15);
                }
            }
        }
    }

    #[test]
    fn input_terms_partition_unity_works() {
        for k in 0..=200 {
            let x = -1.0 + k as f64 / 100.0;
            let sum: f64 = (0..TERMS).map(|i| input_membership(x, i)).sum();
            assert!((sum - 1.0).abs() < 1e-12);
        }
        assert!((input_membership(-3.0, 0) - 1.0).abs() < 1e-15);
        assert!((input_membership(3.0, 6) - 1.0).abs() < 1e-15);
    }
}
