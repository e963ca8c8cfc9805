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
//!   output terms j and j+1 are nonzero and the aggregated membership is
//!   `max(min(w_j, 1 − u), min(w_{j+1}, u))` (`u` the local coordinate), whose area and
//!   first moment have a closed form (see [`fuzzy_gain`]).
//!
//! Per call: the four rules of the two firing terms of each input, and the closed form on
//! the (at most four) intervals with a nonzero clip level; no table, no quadrature.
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

/// Index of the lower of the (at most two) firing terms of a clamped input `x ∈ [−1, 1]`
/// and the local coordinate `t ∈ [0, 1]` between its centre and the next one:
/// `x = c_i + t/3`, so the memberships are `1 − t` (term i) and `t` (term i + 1).
#[inline]
fn cell(x: f64) -> (usize, f64) {
    let v = (x + 1.0) * 3.0;
    // v ≥ 0, so truncation is the floor (no libm call); x = 1 falls in the last cell.
    let i = (v as usize).min(TERMS - 2);
    (i, v - i as f64)
}

/// Clip levels `w_j` of the seven output terms for inputs `(S, DS)` (clamped to [−1, 1]).
///
/// Only the (at most two) neighbouring terms of each input fire, so only the four rules
/// of their cells are evaluated.
#[inline]
pub fn clip_levels(s: f64, ds: f64) -> [f64; TERMS] {
    clip_levels_and_span(s, ds).0
}

/// [`clip_levels`] and the smallest and largest output term of the four rules evaluated
/// (every other level is 0).
#[inline]
fn clip_levels_and_span(s: f64, ds: f64) -> ([f64; TERMS], usize, usize) {
    let (is, ts) = cell(s.clamp(-1.0, 1.0));
    let (id, td) = cell(ds.clamp(-1.0, 1.0));
    let mu_s = [1.0 - ts, ts];
    let mu_ds = [1.0 - td, td];
    let mut w = [0.0f64; TERMS];
    let (mut lo, mut hi) = (TERMS - 1, 0);
    for (r, &md) in mu_ds.iter().enumerate() {
        let row = &RULES[id + r];
        for (c, &ms) in mu_s.iter().enumerate() {
            let out = row[is + c];
            w[out] = w[out].max(md.min(ms));
            lo = lo.min(out);
            hi = hi.max(out);
        }
    }
    (w, lo, hi)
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

/// `(∫ g, ∫ u g)` over `u ∈ [0, 1]` of `g(u) = max(min(a, 1 − u), min(b, u))` for clip
/// levels in [0, 1]. For `a ≥ b`:
///
/// - `b ≤ ½`: `g = a` on `[0, 1 − a]`, `1 − u` on `[1 − a, 1 − b]`, `b` on `[1 − b, 1]`;
/// - `b > ½`: `g = a` on `[0, 1 − a]`, `1 − u` on `[1 − a, ½]`, `u` on `[½, b]`, `b` on `[b, 1]`;
///
/// i.e. with `q = max(1 − b, ½)`, `r = max(b, ½)`, `e = max(b, 1 − b)`: `a` on `[0, 1 − a]`,
/// `1 − u` on `[1 − a, q]`, `u` on `[½, r]` (empty for `b ≤ ½`), `b` on `[e, 1]` — one
/// branch-free formula. `a < b` is its mirror image `u → 1 − u`: the same area, moment
/// `area − moment`. Both levels 0 give (0, 0).
#[inline]
fn interval_moments(a: f64, b: f64) -> (f64, f64) {
    let (hi, lo) = (a.max(b), a.min(b));
    let p = 1.0 - hi;
    let q = (1.0 - lo).max(0.5);
    let r = lo.max(0.5);
    let e = lo.max(1.0 - lo);
    // Antiderivatives: ∫(1 − u) = u − u²/2, ∫u(1 − u) = u²/2 − u³/3, ∫u = u²/2, ∫u² = u³/3.
    let (p2, q2, r2, e2) = (p * p, q * q, r * r, e * e);
    let fall = 0.5 * (q2 - p2);
    let area = hi * p + (q - p - fall) + 0.5 * (r2 - 0.25) + lo * (1.0 - e);
    // The two cubic terms −(q³ − p³)/3 and (r³ − ⅛)/3 share one division.
    let moment =
        0.5 * hi * p2 + fall + (r2 * r - 0.125 - q2 * q + p2 * p) / 3.0 + 0.5 * lo * (1.0 - e2);
    if a >= b {
        (area, moment)
    } else {
        (area, area - moment)
    }
}

/// Normalised switching gain `Ψ(S, DS) ∈ [0, 1]`: Mamdani inference and exact centroid.
///
/// On the interval `[j/6, (j+1)/6]` (local coordinate `u`, `y = (j + u)/6`) only the
/// output terms j and j + 1 are nonzero and the aggregated membership is
/// `g(u) = max(min(w_j, 1 − u), min(w_{j+1}, u))`; its area `A_j` and first moment `M_j`
/// are the closed forms of [`interval_moments`], so `∫μ dy = Σ A_j/6` and
/// `∫yμ dy = Σ (j A_j + M_j)/36`. Only the intervals next to the fired output terms are
/// visited (the others are 0).
///
/// Returns 0 if no rule fires (impossible for inputs in [−1, 1], as the terms cover it).
pub fn fuzzy_gain(s: f64, ds: f64) -> f64 {
    let (w, lo, hi) = clip_levels_and_span(s, ds);
    // Σ A_j and Σ (j A_j + M_j); the common factors 1/6 and 1/36 give the centroid
    // (Σ (j A_j + M_j)/36) / (Σ A_j/6) = (Σ (j A_j + M_j)) / (6 Σ A_j).
    let (mut area, mut moment) = (0.0, 0.0);
    for j in lo.saturating_sub(1)..hi.min(TERMS - 2) + 1 {
        let (aj, mj) = interval_moments(w[j], w[j + 1]);
        area += aj;
        moment += j as f64 * aj + mj;
    }
    if area > 0.0 {
        moment / (6.0 * area)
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
    fn interval_moments_match_quadrature_works() {
        // Midpoint rule on 20 000 cells of g(u) = max(min(a, 1 − u), min(b, u)): exact on
        // each linear piece, ≤ 2 h²/8 per kink (slope jump ≤ 2, h = 5e-5), at most four
        // kinks: ≤ 3e-9. Levels on a 1/20 grid (0, ½, 1, a = b included).
        let n = 20_000;
        for i in 0..=20 {
            for k in 0..=20 {
                let (a, b) = (i as f64 / 20.0, k as f64 / 20.0);
                let (mut qa, mut qm) = (0.0, 0.0);
                for c in 0..n {
                    let u = (c as f64 + 0.5) / n as f64;
                    let g = a.min(1.0 - u).max(b.min(u));
                    qa += g / n as f64;
                    qm += u * g / n as f64;
                }
                let (area, moment) = interval_moments(a, b);
                assert!((area - qa).abs() < 3e-9, "a {a} b {b}: area {area} vs {qa}");
                assert!(
                    (moment - qm).abs() < 3e-9,
                    "a {a} b {b}: moment {moment} vs {qm}"
                );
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
