//! Exact natural frequencies of the stepped beam by the transfer-matrix method.
//!
//! On a uniform segment (EI, m) the free vibration `EI w'''' = ω² m w` has, with
//! `β⁴ = ω² m/EI` and the Krylov–Duncan functions `S = (cosh z + cos z)/2`,
//! `T = (sinh z + sin z)/2`, `U = (cosh z − cos z)/2`, `V = (sinh z − sin z)/2`, `z = βs`,
//! the transfer of the state `y = [w, w', M = EI w'', Q = EI w''']`:
//!
//! ```text
//! w(s)  = S w₀ + T/β w₀' + U/(β² EI) M₀ + V/(β³ EI) Q₀
//! w'(s) = β V w₀ + S w₀' + T/(β EI) M₀ + U/(β² EI) Q₀
//! M(s)  = EI β² U w₀ + EI β V w₀' + S M₀ + T/β Q₀
//! Q(s)  = EI β³ T w₀ + EI β² U w₀' + β V M₀ + S Q₀
//! ```
//!
//! (`w, w', M, Q` continuous across section changes). Root conditions:
//! - clamped: `y(0) = M₀ e₃ + Q₀ e₄`;
//! - hub (absolute deflection `u = (r+x)θ + w`): `u(0) = rθ`, `u'(0) = θ`,
//!   `EI u''(0) − r EI u'''(0) = −ω² J_h θ`, so `y(0) = θ [r, 1, −ω² J_h, 0] + Q₀ [0, 0, r, 1]`.
//!
//! Tip (from the variation of `½∫EI w''² − ½ω²(∫ m w² + m_L w(L)² + J_L w'(L)²)`):
//! `M(L) = ω² J_L w'(L)`, `Q(L) = −ω² m_L w(L)`. The frequency equation is the vanishing
//! 2×2 determinant of the tip residuals of the two root columns; its roots are bracketed
//! by a sign-change scan in `t = sqrt(ω/ω_ref)` (≈ βL of the bare beam,
//! `ω_ref = sqrt(EI_b/(m_b L⁴))`, step 0.01) and bisected to rounding level.
//!
//! # References
//! - E. C. Pestel, F. A. Leckie, *Matrix Methods in Elastomechanics*, McGraw-Hill 1963.
//! - S. S. Rao, *Vibration of Continuous Systems*, 2nd ed., Wiley 2019, ch. 11.

use super::mesh::Mesh;
use crate::error::{Error, Result};
use crate::model::{Arm, Boundary, Layout, Section};

/// Krylov–Duncan functions `(S, T, U, V)` at z ≥ 0 (power series for z < 1 to avoid the
/// cancellation in `U`, `V`).
fn krylov(z: f64) -> [f64; 4] {
    if z < 1.0 {
        let mut out = [0.0; 4];
        // term_k = z^k / k!, accumulated into out[k mod 4].
        let mut term = 1.0;
        for k in 0..40 {
            if k > 0 {
                term *= z / k as f64;
            }
            out[k % 4] += term;
        }
        out
    } else {
        let (ch, sh, c, s) = (z.cosh(), z.sinh(), z.cos(), z.sin());
        [
            0.5 * (ch + c),
            0.5 * (sh + s),
            0.5 * (ch - c),
            0.5 * (sh - s),
        ]
    }
}

/// Applies the transfer of a segment of length `len` to the state `y`.
fn transfer(sec: Section, len: f64, omega: f64, y: [f64; 4]) -> [f64; 4] {
    let b = (omega * omega * sec.m / sec.ei).sqrt().sqrt();
    let [s, t, u, v] = krylov(b * len);
    let ei = sec.ei;
    let [w, wp, m, q] = y;
    if b * len < 1e-300 {
        // ω = 0: static transfer (polynomials).
        return [
            w + wp * len + m * len * len / (2.0 * ei) + q * len.powi(3) / (6.0 * ei),
            wp + m * len / ei + q * len * len / (2.0 * ei),
            m + q * len,
            q,
        ];
    }
    [
        s * w + t / b * wp + u / (b * b * ei) * m + v / (b * b * b * ei) * q,
        b * v * w + s * wp + t / (b * ei) * m + u / (b * b * ei) * q,
        ei * b * b * u * w + ei * b * v * wp + s * m + t / b * q,
        ei * b * b * b * t * w + ei * b * b * u * wp + b * v * m + s * q,
    ]
}

/// Frequency determinant at ω (rad/s).
fn determinant(arm: &Arm, segments: &Mesh, boundary: Boundary, omega: f64) -> f64 {
    let w2 = omega * omega;
    let (mut c1, mut c2) = match boundary {
        Boundary::Clamped => ([0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
        Boundary::Hub => {
            let r = arm.hub.radius;
            ([r, 1.0, -w2 * arm.hub.inertia, 0.0], [0.0, 0.0, r, 1.0])
        }
    };
    for e in 0..segments.elements() {
        let len = segments.nodes[e + 1] - segments.nodes[e];
        c1 = transfer(segments.sections[e], len, omega, c1);
        c2 = transfer(segments.sections[e], len, omega, c2);
    }
    let (ml, jl) = (arm.tip.mass, arm.tip.rotary_inertia);
    let res = |y: [f64; 4]| (y[2] - w2 * jl * y[1], y[3] + w2 * ml * y[0]);
    let (a1, a2) = res(c1);
    let (b1, b2) = res(c2);
    a1 * b2 - b1 * a2
}

/// The `n_modes` lowest natural frequencies (Hz) of the stepped beam (bare and patched
/// segments of `layout`, tip mass and rotary inertia, `boundary` at the root; for the hub
/// boundary the rigid mode is excluded).
///
/// Errors: a layout that does not fit, or fewer than `n_modes` roots found below
/// `t = 400` (`Error::RootFinding`).
pub fn frequencies(
    arm: &Arm,
    layout: &Layout,
    boundary: Boundary,
    n_modes: usize,
) -> Result<Vec<f64>> {
    // One element per uniform segment.
    let segments = Mesh::build(arm, layout, 1)?;
    let bare = arm.bare_section();
    let l = arm.beam.length;
    let omega_ref = (bare.ei / (bare.m * l.powi(4))).sqrt();
    let om = |t: f64| t * t * omega_ref;
    let det = |w: f64| determinant(arm, &segments, boundary, w);
    let mut out = Vec::with_capacity(n_modes);
    let dt = 0.01;
    let mut t0 = 0.02;
    let mut d0 = det(om(t0));
    while out.len() < n_modes {
        let t1 = t0 + dt;
        if t1 > 400.0 {
            return Err(Error::RootFinding {
                reason: format!(
                    "found {} of {n_modes} frequencies below {:.3e} rad/s",
                    out.len(),
                    om(t1)
                ),
            });
        }
        let d1 = det(om(t1));
        if d0.is_nan() || d1.is_nan() {
            return Err(Error::RootFinding {
                reason: format!("frequency determinant is NaN near ω = {:.6e} rad/s", om(t1)),
            });
        }
        if (d0 < 0.0) != (d1 < 0.0) {
            // Bisection in ω to rounding level.
            let (mut a, mut b, mut da) = (om(t0), om(t1), d0);
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if m <= a || m >= b {
                    break;
                }
                let dm = det(m);
                if (dm < 0.0) == (da < 0.0) {
                    a = m;
                    da = dm;
                } else {
                    b = m;
                }
            }
            out.push(0.5 * (a + b) / (2.0 * std::f64::consts::PI));
        }
        t0 = t1;
        d0 = d1;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn krylov_works() {
        // Series and closed form agree at the switch point z = 1 (both accurate there).
        let z: f64 = 1.0;
        let s = krylov(z - 1e-12);
        let c = [
            0.5 * (z.cosh() + z.cos()),
            0.5 * (z.sinh() + z.sin()),
            0.5 * (z.cosh() - z.cos()),
            0.5 * (z.sinh() - z.sin()),
        ];
        for (a, b) in s.iter().zip(c) {
            assert!((a - b).abs() < 1e-11);
        }
    }

    #[test]
    fn exact_uniform_cantilever_works() {
        let mut arm = Arm::reference();
        arm.tip.mass = 0.0;
        let f = frequencies(&arm, &Layout::bare(), Boundary::Clamped, 3).unwrap();
        let s = arm.bare_section();
        let w = (s.ei / (s.m * 0.4f64.powi(4))).sqrt() / (2.0 * std::f64::consts::PI);
        for (fi, bl) in f
            .iter()
            .zip([1.875104068711961f64, 4.694091132974175, 7.854757438237613])
        {
            // Root of the transfer determinant to rounding (cancellation ~ cosh βL).
            assert!((fi - bl * bl * w).abs() < 1e-12 * fi);
        }
    }
}
