//! The Mamdani switching gain Ψ(S, DS) of docs/control.md, *Fuzzy switching gain*: range,
//! symmetry, hand-computed values, and the exact centroid against a dense sampled centroid.

use sfm_place::control::{aggregated_membership, fuzzy_gain};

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
