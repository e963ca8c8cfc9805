//! Hermite cubic Euler–Bernoulli beam element (DOFs `w, w'` at both ends).
//!
//! On an element of length `l` with local coordinate `ξ = (x − x_e)/l ∈ [0, 1]` the
//! deflection is `w = N₁ w_a + N₂ w'_a + N₃ w_b + N₄ w'_b` with
//! `N₁ = 1 − 3ξ² + 2ξ³`, `N₂ = l (ξ − 2ξ² + ξ³)`, `N₃ = 3ξ² − 2ξ³`, `N₄ = l (ξ³ − ξ²)`.
//! Stiffness `K_e = ∫ EI N''ᵀ N'' dx`, consistent mass `M_e = ∫ m Nᵀ N dx` (closed forms).

use crate::model::Section;

/// Element stiffness `K_e = EI/l³ [12, 6l, −12, 6l; …]` (N/m in w, N m in w') as a 4×4
/// row-major array.
pub fn stiffness(section: Section, l: f64) -> [[f64; 4]; 4] {
    let c = section.ei / (l * l * l);
    let l2 = l * l;
    [
        [12.0 * c, 6.0 * l * c, -12.0 * c, 6.0 * l * c],
        [6.0 * l * c, 4.0 * l2 * c, -6.0 * l * c, 2.0 * l2 * c],
        [-12.0 * c, -6.0 * l * c, 12.0 * c, -6.0 * l * c],
        [6.0 * l * c, 2.0 * l2 * c, -6.0 * l * c, 4.0 * l2 * c],
    ]
}

/// Consistent element mass `M_e = m l/420 [156, 22l, 54, −13l; …]` (kg, kg m, kg m²).
pub fn mass(section: Section, l: f64) -> [[f64; 4]; 4] {
    let c = section.m * l / 420.0;
    let l2 = l * l;
    [
        [156.0 * c, 22.0 * l * c, 54.0 * c, -13.0 * l * c],
        [22.0 * l * c, 4.0 * l2 * c, 13.0 * l * c, -3.0 * l2 * c],
        [54.0 * c, 13.0 * l * c, 156.0 * c, -22.0 * l * c],
        [-13.0 * l * c, -3.0 * l2 * c, -22.0 * l * c, 4.0 * l2 * c],
    ]
}

/// Shape functions `N`, `dN/dx`, `d²N/dx²` at local coordinate `ξ` on an element of length `l`.
pub fn shape(l: f64, xi: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    let n = [
        1.0 - 3.0 * x2 + 2.0 * x3,
        l * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        l * (x3 - x2),
    ];
    let d = [
        (-6.0 * xi + 6.0 * x2) / l,
        1.0 - 4.0 * xi + 3.0 * x2,
        (6.0 * xi - 6.0 * x2) / l,
        3.0 * x2 - 2.0 * xi,
    ];
    let dd = [
        (-6.0 + 12.0 * xi) / (l * l),
        (-4.0 + 6.0 * xi) / l,
        (6.0 - 12.0 * xi) / (l * l),
        (-2.0 + 6.0 * xi) / l,
    ];
    (n, d, dd)
}

/// Strain energy `2U = ∫ EI w''² dx = EI l/3 (κ_a² + κ_a κ_b + κ_b²)` of an element with
/// DOFs `v`, from the end curvatures κ_a = w''(0), κ_b = w''(l) (the curvature is linear).
///
/// Equal to `vᵀ K_e v` in exact arithmetic, but without the cancellation of the
/// rigid-body part that makes `vᵀ K_e v` lose about `1/(βl)⁴` of relative accuracy
/// for a smooth mode (≈ 1e-8 on λ₁ at 160 elements).
pub fn strain_energy(section: Section, l: f64, v: [f64; 4]) -> f64 {
    let ka = (-6.0 * v[0] - 4.0 * l * v[1] + 6.0 * v[2] - 2.0 * l * v[3]) / (l * l);
    let kb = (6.0 * v[0] + 2.0 * l * v[1] - 6.0 * v[2] + 4.0 * l * v[3]) / (l * l);
    section.ei * l / 3.0 * (ka * ka + ka * kb + kb * kb)
}

/// Three-point Gauss–Legendre rule on [0, 1] (exact for degree ≤ 5): (ξ, weight).
const GAUSS3: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];

/// Hub coupling of one element starting at `x_a` (distance `r + x_a` from the axis):
/// `∫ m (r+x) N dx` (4 entries, degree-4 integrand) and `∫ m (r+x)² dx`, both exact.
pub fn hub_coupling(section: Section, l: f64, arm_radius_at_start: f64) -> ([f64; 4], f64) {
    let mut c = [0.0; 4];
    let mut jj = 0.0;
    for &(xi, wt) in &GAUSS3 {
        let rad = arm_radius_at_start + xi * l;
        let (n, _, _) = shape(l, xi);
        let f = section.m * l * wt;
        for (ci, ni) in c.iter_mut().zip(n) {
            *ci += f * rad * ni;
        }
        jj += f * rad * rad;
    }
    (c, jj)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn element_matrices_work() {
        let s = Section { ei: 2.0, m: 3.0 };
        let l = 0.7;
        let k = stiffness(s, l);
        let m = mass(s, l);
        // Rigid body modes: translation (1, 0, 1, 0) and rotation (−l/2…): K·v = 0.
        let t = [1.0, 0.0, 1.0, 0.0];
        let r = [0.0, 1.0, l, 1.0];
        for row in &k {
            let a: f64 = row.iter().zip(t).map(|(x, y)| x * y).sum();
            let b: f64 = row.iter().zip(r).map(|(x, y)| x * y).sum();
            assert!(a.abs() < 1e-12 && b.abs() < 1e-12);
        }
        // Total mass: tᵀ M t = m l (exact to rounding).
        let tmt: f64 = (0..4)
            .map(|i| (0..4).map(|j| t[i] * m[i][j] * t[j]).sum::<f64>())
            .sum();
        assert!((tmt - 3.0 * 0.7).abs() < 1e-14);
        // Strain energy equals vᵀ K v (random-ish v, well-conditioned case).
        let v = [0.3, -1.1, 0.7, 2.0];
        let vkv: f64 = (0..4)
            .map(|i| (0..4).map(|j| v[i] * k[i][j] * v[j]).sum::<f64>())
            .sum();
        assert!((strain_energy(s, l, v) - vkv).abs() < 1e-12 * vkv.abs());
        // Coupling integrals against hand values (the Gauss rule is exact for degree 5).
        let (c, jj) = hub_coupling(s, l, 0.0);
        // ∫_0^l m x N₃ dx with N₃ = 3ξ² − 2ξ³: m l² ∫ ξ(3ξ² − 2ξ³) dξ = m l² (3/4 − 2/5).
        assert!((c[2] - 3.0 * l * l * (0.75 - 0.4)).abs() < 1e-14);
        // ∫_0^l m x² dx = m l³/3.
        assert!((jj - 3.0 * l.powi(3) / 3.0).abs() < 1e-14);
    }
}
