//! The Mamdani switching gain Ψ(S, DS) of docs/control.md, *Fuzzy switching gain*: range,
//! symmetry, hand-computed values, the exact closed-form centroid (`fuzzy_gain_exact`)
//! against the piecewise trapezoid integration it replaced and against a brute-force
//! centroid computed from the 49 rules alone, and the precomputed polynomial form
//! (`fuzzy_gain`, the one the sliding-mode law uses) against the exact one: dense grid,
//! random points, clamps, symmetries bit for bit, continuity across its pieces.

use sfm_place::control::{
    aggregated_membership, fuzzy_gain, fuzzy_gain_exact, input_membership, RULES, TERMS,
};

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

/// An evaluation of Ψ(S, DS).
type Gain = fn(f64, f64) -> f64;

/// Both evaluations of Ψ, for the tests that hold for each.
const FORMS: [(&str, Gain); 2] = [("exact", fuzzy_gain_exact), ("polynomial", fuzzy_gain)];

#[test]
fn fuzzy_gain_origin_works() {
    // At (0, 0) only ZO ∧ ZO → NB fires (fully): μ(y) = 1 − 6y on [0, 1/6].
    // ∫μ = 1/12, ∫yμ = 1/72 − 1/108 = 1/216, centroid = 1/18.
    for (name, gain) in FORMS {
        let v = gain(0.0, 0.0);
        assert!((v - 1.0 / 18.0).abs() < 1e-14, "{name}: {v}");
    }
}

#[test]
fn fuzzy_gain_between_terms_works() {
    // S = 1/6 (ZO 0.5, PS 0.5), DS = 0 (ZO): NB and NM clipped at 0.5.
    // μ = 0.5 on [0, 1/4], then 2 − 6y down to 0 at 1/3: area 7/48, moment 37/1728,
    // centroid 37/252.
    for (name, gain) in FORMS {
        let v = gain(1.0 / 6.0, 0.0);
        assert!((v - 37.0 / 252.0).abs() < 1e-14, "{name}: {v}");
        // A corner: S = 1, DS = 1 → only PB ∧ PB → PB: triangle 6y − 5 on [5/6, 1],
        // centroid 1 − 1/18.
        let c = gain(1.0, 1.0);
        assert!((c - 17.0 / 18.0).abs() < 1e-14, "{name}: {c}");
        // Inputs beyond ±1 are clamped (shoulders).
        assert!((gain(7.0, -3.0) - c).abs() < 1e-14, "{name}");
    }
}

#[test]
fn fuzzy_gain_range_and_symmetry_works() {
    // Ψ ∈ [0, 1]; Ψ(S, DS) = Ψ(−S, DS) = Ψ(S, −DS) = Ψ(DS, S) on the exact form (the rule
    // table and the memberships are symmetric; the folding of the polynomial form rests
    // on it); the exact centroid equals the sampled one (midpoint rule on 200 001
    // points: O(1/n²) ≈ 1e-10, plus kinks of μ, so 1e-8).
    let mut worst: f64 = 0.0;
    for i in 0..=40 {
        for j in 0..=40 {
            let s = -1.1 + 2.2 * i as f64 / 40.0 + 1e-3;
            let ds = -1.1 + 2.2 * j as f64 / 40.0 + 3e-4;
            let v = fuzzy_gain_exact(s, ds);
            assert!((0.0..=1.0).contains(&v));
            assert!((v - fuzzy_gain_exact(-s, ds)).abs() < 1e-13);
            assert!((v - fuzzy_gain_exact(s, -ds)).abs() < 1e-13);
            assert!((v - fuzzy_gain_exact(ds, s)).abs() < 1e-13);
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
    for (name, gain) in FORMS {
        let mut prev = gain(-1.0, 0.2);
        for k in 1..=2000 {
            let s = -1.0 + 2.0 * k as f64 / 2000.0;
            let v = gain(s, 0.2);
            assert!((v - prev).abs() < 0.01, "{name} at S = {s}");
            prev = v;
        }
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
                let d = (fuzzy_gain_exact(s, ds) - piecewise_trapezoid_gain(s, ds)).abs();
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
            let d = (fuzzy_gain_exact(*s, *ds) - brute_force_gain(*s, *ds, 100_000)).abs();
            worst = worst.max(d);
        }
    }
    assert!(worst < 1e-9, "closed form vs brute force {worst:e}");
}

/// xorshift64*: a fixed-seed stream of uniform numbers in [0, 1) (no dependency, the same
/// points on every run).
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn fuzzy_gain_equals_exact_dense_works() {
    // The polynomial pieces are the exact area and moment (a quadratic and a cubic on each
    // triangle, interpolated on lattices that determine them), so the two forms differ by
    // rounding only: a few ulp of the area and moment (order 1) through the division,
    // observed ≤ 2e-15; bound 1e-13. A piece taken for another misses by ≥ 1e-3 (the unit
    // test `every_other_piece_is_far_off_works`), a wrong cell by ≥ 1/6. Grid: 2001 × 2001
    // points on [−1.1, 1.1]² (the clamped band beyond ±1 included); 10⁶ random points on
    // [−1, 1]²; 10⁵ on [−50, 50]² (mostly clamped).
    let mut worst: f64 = 0.0;
    let mut check = |s: f64, ds: f64| {
        let v = fuzzy_gain(s, ds);
        assert!((0.0..=1.0).contains(&v), "Ψ({s}, {ds}) = {v}");
        worst = worst.max((v - fuzzy_gain_exact(s, ds)).abs());
    };
    let n = 2001;
    for i in 0..n {
        for j in 0..n {
            let s = -1.1 + 2.2 * i as f64 / (n - 1) as f64;
            let ds = -1.1 + 2.2 * j as f64 / (n - 1) as f64;
            check(s, ds);
        }
    }
    let mut r = Uniform(0x9e37_79b9_7f4a_7c15);
    for _ in 0..1_000_000 {
        check(2.0 * r.next() - 1.0, 2.0 * r.next() - 1.0);
    }
    for _ in 0..100_000 {
        check(100.0 * r.next() - 50.0, 100.0 * r.next() - 50.0);
    }
    assert!(worst <= 1e-13, "polynomial vs exact {worst:e}");
}

#[test]
fn fuzzy_gain_symmetry_and_clamps_bitwise_works() {
    // The inputs are folded (|S|, |DS|, then min/max of the cell coordinates) before any
    // arithmetic, so the symmetries hold bit for bit; beyond ±1 the value is the one at ±1
    // bit for bit; infinities clamp like any large input.
    let mut r = Uniform(12345);
    for _ in 0..100_000 {
        let (s, ds) = (2.4 * r.next() - 1.2, 2.4 * r.next() - 1.2);
        let v = fuzzy_gain(s, ds).to_bits();
        assert_eq!(v, fuzzy_gain(-s, ds).to_bits(), "({s}, {ds})");
        assert_eq!(v, fuzzy_gain(s, -ds).to_bits(), "({s}, {ds})");
        assert_eq!(v, fuzzy_gain(ds, s).to_bits(), "({s}, {ds})");
        let clamped = fuzzy_gain(s.clamp(-1.0, 1.0), ds.clamp(-1.0, 1.0)).to_bits();
        assert_eq!(v, clamped, "({s}, {ds})");
    }
    let edge = fuzzy_gain(1.0, 0.4).to_bits();
    assert_eq!(fuzzy_gain(f64::INFINITY, 0.4).to_bits(), edge);
    assert_eq!(fuzzy_gain(f64::NEG_INFINITY, -0.4).to_bits(), edge);
}

#[test]
fn fuzzy_gain_continuous_across_pieces_works() {
    // The pieces meet on the cell edges (|S| or |DS| = 1/3, 2/3), the diagonal
    // |S| = |DS| (swap) and the cross diagonal t_a + t_b = 1 of each cell. Either side of
    // each, 1e-9 apart, Ψ differs by at most its slope times the gap: |∂Ψ/∂S| ≤ 1.9 (a
    // scan at 1e-7 steps gives 1.83), so ≤ 4e-9 plus rounding; bound 1e-8 (observed
    // 2.0e-9).
    let eps = 1e-9;
    let mut worst: f64 = 0.0;
    let along: Vec<f64> = (0..=300).map(|k| k as f64 / 300.0 + 1e-4).collect();
    for &t in &along {
        let t = t.min(1.0);
        for edge in [1.0 / 3.0, 2.0 / 3.0] {
            worst = worst.max((fuzzy_gain(edge - eps, t) - fuzzy_gain(edge + eps, t)).abs());
            worst = worst.max((fuzzy_gain(t, edge - eps) - fuzzy_gain(t, edge + eps)).abs());
        }
        // Diagonal |S| = |DS|: just off it against on it.
        worst = worst.max((fuzzy_gain(t + eps, t - eps) - fuzzy_gain(t, t)).abs());
        // Cross diagonal of cell (i_a, i_b): 3|S| − i_a + 3|DS| − i_b = 1.
        for (ia, ib) in [
            (0.0, 0.0),
            (1.0, 0.0),
            (0.0, 1.0),
            (1.0, 1.0),
            (2.0, 1.0),
            (2.0, 2.0),
        ] {
            let ta = t.clamp(1e-3, 1.0 - 1e-3);
            let s = (ia + ta) / 3.0;
            let below = (ib + 1.0 - ta - 3.0 * eps) / 3.0;
            let above = (ib + 1.0 - ta + 3.0 * eps) / 3.0;
            worst = worst.max((fuzzy_gain(s, below) - fuzzy_gain(s, above)).abs());
        }
    }
    assert!(worst < 1e-8, "jump across a piece boundary {worst:e}");
}
