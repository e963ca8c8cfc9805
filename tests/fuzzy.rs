//! The Mamdani switching gain Ψ(S, DS) of docs/control.md, *Fuzzy switching gain*: range,
//! symmetry, hand-computed values, the closed-form centroid against the piecewise
//! trapezoid integration it replaced, and against a brute-force centroid computed from
//! the 49 rules alone.

use sfm_place::control::{aggregated_membership, fuzzy_gain, input_membership, RULES, TERMS};

/// Centroid by the midpoint rule on `n` points of [0, 1] (independent of the exact
/// piecewise integration).
fn sampled(s: f64, ds: f64, n: usize) -> f64 {
    let w = sfm_place::control::clip_levels(s, ds);
    let (mut a, mut m) = (0.0, 0.0);
    for k in 0..n {
        let y = (k as f64 + 0.5) / n as f64;
        let mu = aggregated_membership(&w, y);
        a += mu;
        m += y * mu;
    }
    m / a
}

#[test]
fn fuzzy_gain_origin_works() {
    // At (0, 0) only ZO ∧ ZO → NB fires (fully): μ(y) = 1 − 6y on [0, 1/6].
    // ∫μ = 1/12, ∫yμ = 1/72 − 1/108 = 1/216, centroid = 1/18.
    let v = fuzzy_gain(0.0, 0.0);
    assert!((v - 1.0 / 18.0).abs() < 1e-14, "{v}");
}

#[test]
fn fuzzy_gain_between_terms_works() {
    // S = 1/6 (ZO 0.5, PS 0.5), DS = 0 (ZO): NB and NM clipped at 0.5.
    // μ = 0.5 on [0, 1/4], then 2 − 6y down to 0 at 1/3: area 7/48, moment 37/1728,
    // centroid 37/252.
    let v = fuzzy_gain(1.0 / 6.0, 0.0);
    assert!((v - 37.0 / 252.0).abs() < 1e-14, "{v}");
    // A corner: S = 1, DS = 1 → only PB ∧ PB → PB: triangle 6y − 5 on [5/6, 1],
    // centroid 1 − 1/18.
    let c = fuzzy_gain(1.0, 1.0);
    assert!((c - 17.0 / 18.0).abs() < 1e-14, "{c}");
    // Inputs beyond ±1 are clamped (shoulders).
    assert!((fuzzy_gain(7.0, -3.0) - c).abs() < 1e-14);
}

#[test]
fn fuzzy_gain_range_and_symmetry_works() {
    // Ψ ∈ [0, 1]; Ψ(S, DS) = Ψ(−S, DS) = Ψ(S, −DS) (the rule table is symmetric);
    // the exact centroid equals the sampled one (midpoint rule on 200 001 points:
    // O(1/n²) ≈ 1e-10, plus kinks of μ, so 1e-8).
    let mut worst: f64 = 0.0;
    for i in 0..=40 {
        for j in 0..=40 {
            let s = -1.1 + 2.2 * i as f64 / 40.0 + 1e-3;
            let ds = -1.1 + 2.2 * j as f64 / 40.0 + 3e-4;
            let v = fuzzy_gain(s, ds);
            assert!((0.0..=1.0).contains(&v));
            assert!((v - fuzzy_gain(-s, ds)).abs() < 1e-13);
            assert!((v - fuzzy_gain(s, -ds)).abs() < 1e-13);
            if i % 4 == 0 && j % 4 == 0 {
                worst = worst.max((v - sampled(s, ds, 200_001)).abs());
            }
        }
    }
    assert!(worst < 1e-8, "exact vs sampled {worst:e}");
}

#[test]
fn fuzzy_gain_continuous_works() {
    // Mamdani with overlapping triangles is continuous: small input steps, small output
    // steps (Lipschitz bound ≈ a few, checked loosely).
    let mut prev = fuzzy_gain(-1.0, 0.2);
    for k in 1..=2000 {
        let s = -1.0 + 2.0 * k as f64 / 2000.0;
        let v = fuzzy_gain(s, 0.2);
        assert!((v - prev).abs() < 0.01);
        prev = v;
    }
}

/// The previous implementation (kept here as a reference): clip levels from the two
/// firing terms of each input by `input_membership`, and on each interval
/// `[j/6, (j+1)/6]` the breakpoints of `max(min(a, 1 − u), min(b, u))` (pairwise
/// crossings of the four lines), sorted, with the trapezoid rule on each linear piece.
fn piecewise_trapezoid_gain(s: f64, ds: f64) -> f64 {
    let s = s.clamp(-1.0, 1.0);
    let ds = ds.clamp(-1.0, 1.0);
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
    let (mut area, mut moment) = (0.0, 0.0);
    let h = 1.0 / 6.0;
    for j in 0..TERMS - 1 {
        let (a, b) = (w[j], w[j + 1]);
        if a <= 0.0 && b <= 0.0 {
            continue;
        }
        let mut pts = [
            0.0,
            1.0,
            (1.0 - a).clamp(0.0, 1.0),
            b.clamp(0.0, 1.0),
            0.5,
            a.clamp(0.0, 1.0),
            (1.0 - b).clamp(0.0, 1.0),
        ];
        pts.sort_by(|x, y| x.total_cmp(y));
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

/// Centroid of the Mamdani union built from the rule base alone: clip levels by all 49
/// rules (`input_membership`, min, max), the union `max_j min(w_j, tri_j(y))` with its own
/// output triangles, and the midpoint rule on `n` cells of [0, 1]. Independent of
/// `clip_levels`, `aggregated_membership` and both centroid integrations.
fn brute_force_gain(s: f64, ds: f64, n: usize) -> f64 {
    let mut w = [0.0f64; TERMS];
    for (r, row) in RULES.iter().enumerate() {
        for (c, &out) in row.iter().enumerate() {
            w[out] = w[out].max(input_membership(ds, r).min(input_membership(s, c)));
        }
    }
    let (mut a, mut m) = (0.0, 0.0);
    for k in 0..n {
        let y = (k as f64 + 0.5) / n as f64;
        let mut mu: f64 = 0.0;
        for (j, &wj) in w.iter().enumerate() {
            let centre = j as f64 / 6.0;
            mu = mu.max(wj.min((1.0 - 6.0 * (y - centre).abs()).max(0.0)));
        }
        a += mu;
        m += y * mu;
    }
    m / a
}

/// Inputs `k/60` for k = −72 … 72 (step 1/60 on [−1.2, 1.2]): every input term centre
/// (multiples of 20/60 = 1/3), every crossing of neighbouring terms (odd multiples of
/// 10/60 = 1/6, where both fire at 0.5), the clamp at ±1 and beyond it.
fn grid() -> Vec<f64> {
    (-72..=72).map(|k| k as f64 / 60.0).collect()
}

#[test]
fn fuzzy_gain_equals_piecewise_trapezoid_works() {
    // The closed form and the breakpoint/trapezoid integration are both exact for the
    // piecewise-linear union; they differ only by rounding (a few ulp of quantities of
    // order 0.1–1: 1.1e-15 on this grid), so 1e-14 absolute. The dense grid is shifted by off-grid offsets too,
    // so that clip levels cross ½ and each other away from the term centres.
    let mut worst: f64 = 0.0;
    let g = grid();
    for shift in [0.0, 1.0 / 7.0 / 60.0, -0.37 / 60.0] {
        for &s in &g {
            for &ds in &g {
                let (s, ds) = (s + shift, ds - 0.5 * shift);
                let d = (fuzzy_gain(s, ds) - piecewise_trapezoid_gain(s, ds)).abs();
                worst = worst.max(d);
            }
        }
    }
    assert!(worst <= 1e-14, "closed form vs trapezoid {worst:e}");
}

#[test]
fn fuzzy_gain_equals_brute_force_centroid_works() {
    // The midpoint rule is exact on each linear piece of the union; a cell holding a kink
    // (slope jump at most 12 in y) is off by at most 12 h²/8 = 1.5e-10 in ∫μ and ∫yμ
    // (h = 1/n = 1e-5). With at most ~20 kinks and ∫μ ≥ 1/16 (some clip level is ≥ ½, and
    // the smallest such piece is the NB or PB half-triangle clipped at ½) the centroid is
    // off by at most ≈ 2 · 20 · 1.5e-10 · 16 ≈ 1e-7; the kinks' errors partly cancel and
    // the grid gives 1.5e-10, so 1e-9 (deterministic inputs). A wrong piece of the closed
    // form is off by ≥ 1e-4.
    let g = grid();
    let mut worst: f64 = 0.0;
    for s in g.iter().step_by(5) {
        for ds in g.iter().step_by(5) {
            let d = (fuzzy_gain(*s, *ds) - brute_force_gain(*s, *ds, 100_000)).abs();
            worst = worst.max(d);
        }
    }
    assert!(worst < 1e-9, "closed form vs brute force {worst:e}");
}
