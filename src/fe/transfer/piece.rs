//! One uniform piece of the stepped beam in the dimensionless variables of the
//! [transfer solver](super): Krylov–Duncan functions, the field transfer, the dynamic
//! stiffness and the exact kinetic-energy integral.
//!
//! With `β⁴ = Ω² m̂/ê` on a piece of length `ℓ` (dimensionless, `z = βℓ`) the state
//! `y = [w, w', M, Q]` (`M = ê w''`, `Q = ê w'''`) is carried by
//!
//! ```text
//! T = ⎡ S      T/β     U/(β²ê)  V/(β³ê) ⎤      ⎡A  B⎤
//!     ⎢ βV     S       T/(βê)   U/(β²ê) ⎥  =   ⎣C  A⎦  (2×2 blocks)
//!     ⎢ êβ²U   êβV     S        T/β     ⎥
//!     ⎣ êβ³T   êβ²U    βV       S       ⎦
//! ```
//!
//! The dynamic stiffness of the piece maps the end displacements `d = [w₀, w₀', w₁, w₁']`
//! to the end forces conjugate to them in `δ(U − Ω² T) = [M δw' − Q δw]₀^ℓ`, i.e.
//! `[Q₀, −M₀, −Q₁, M₁]`. From `f₀ = B⁻¹ (d₁ − A d₀)`, `f₁ = C d₀ + A f₀` and
//! `J = [[0, 1], [−1, 0]]`:
//! `K₀₀ = −J B⁻¹ A`, `K₀₁ = J B⁻¹`, `K₁₀ = −J (C − A B⁻¹ A)`, `K₁₁ = −J A B⁻¹`, symmetric.
//! `det B = (U² − TV)/(β⁴ê²) = (1 − cosh z cos z)/(2β⁴ê²)` vanishes at the
//! clamped–clamped eigenvalues of the piece, the first of which is `z = 4.7300`; pieces
//! are kept at `z ≤ Z_MAX = 3`, so K is finite and the Wittrick–Williams `J₀` term is 0.
//!
//! Kinetic energy: for `w'''' = β⁴ w`,
//! `d/ds [s (β⁴ w² − 2 w' w''' + w''²) + 3 w w''' − w' w''] = 4 β⁴ w²`, so
//! `∫₀^ℓ m̂ w² ds` follows from the end states alone.

/// Largest `z = βℓ` of one piece. Below the first clamped–clamped root 4.730 (so a piece
/// contributes no `J₀`), and small enough that the columns of the transfer over one piece
/// keep their independent parts: `e^{z} ≈ 20`, i.e. at most 1.3 digits are lost per piece.
pub(super) const Z_MAX: f64 = 3.0;

/// Most terms of the power series of [`krylov`]: `k = 0 … SERIES_TERMS − 1` in `z⁴`.
const SERIES_TERMS: usize = 8;

/// `1/(4k + j)!` for `k < SERIES_TERMS`, `j = 0 … 3` (row j).
const INV_FACT: [[f64; SERIES_TERMS]; 4] = {
    let mut out = [[0.0; SERIES_TERMS]; 4];
    let mut f = 1.0;
    let mut n = 0;
    while n < 4 * SERIES_TERMS {
        if n > 0 {
            f *= n as f64;
        }
        out[n % 4][n / 4] = 1.0 / f;
        n += 1;
    }
    out
};

/// The first `N` terms of the four series of [`krylov`] (Horner in `w = z⁴`).
#[inline]
fn series<const N: usize>(z: f64) -> [f64; 4] {
    let w = z * z * z * z;
    let mut out = [0.0; 4];
    for (o, c) in out.iter_mut().zip(&INV_FACT) {
        let mut acc = c[N - 1];
        for k in (0..N - 1).rev() {
            acc = acc * w + c[k];
        }
        *o = acc;
    }
    let z2 = z * z;
    [out[0], z * out[1], z2 * out[2], z2 * z * out[3]]
}

/// Krylov–Duncan functions `(S, T, U, V)` at `z ≥ 0`: `S = (cosh z + cos z)/2`,
/// `T = (sinh z + sin z)/2`, `U = (cosh z − cos z)/2`, `V = (sinh z − sin z)/2`.
///
/// For `z ≤ Z_MAX` (every piece, and every partial piece of the shape sampling) the power
/// series `S = Σ z⁴ᵏ/(4k)!`, `T = z Σ z⁴ᵏ/(4k+1)!`, `U = z² Σ z⁴ᵏ/(4k+2)!`,
/// `V = z³ Σ z⁴ᵏ/(4k+3)!`: all terms are positive, so Horner's rule in `z⁴` has no
/// cancellation (relative error ≤ 2·8 ε), and no transcendental function is called.
/// Terms: 5 for `z ≤ 1` (the first omitted one below `1/20! ≈ 4e-19` of the sum), 7 for
/// `z ≤ 2` (`16⁷/28! ≈ 9e-22`), 8 for `z ≤ 3` (`81⁸/32! ≈ 7e-21`). Above `Z_MAX` (not
/// used by the solver) the closed forms.
pub(super) fn krylov(z: f64) -> [f64; 4] {
    if z <= 1.0 {
        series::<5>(z)
    } else if z <= 2.0 {
        series::<7>(z)
    } else if z <= Z_MAX {
        series::<SERIES_TERMS>(z)
    } else {
        let ez = z.exp();
        let (ch, sh) = (0.5 * (ez + 1.0 / ez), 0.5 * (ez - 1.0 / ez));
        let (s, c) = z.sin_cos();
        [
            0.5 * (ch + c),
            0.5 * (sh + s),
            0.5 * (ch - c),
            0.5 * (sh - s),
        ]
    }
}

/// `U² − TV = (1 − cosh z cos z)/2`. The products of the closed form cancel for small
/// `z` (the value is `z⁴/12 + …`), so below `z = 1` the Krylov values are used, whose
/// difference loses only the factor `U²/(U² − TV) ≈ 3` there; above, `cosh z = S + U`,
/// `cos z = S − U` (rounding of a few ε of `cosh z`, and `1 − cosh z cos z ≥ 0.17`
/// on `1 ≤ z ≤ 3`).
fn det_b_numerator(z: f64, k: &[f64; 4]) -> f64 {
    if z < 1.0 {
        k[2] * k[2] - k[1] * k[3]
    } else {
        0.5 * (1.0 - (k[0] + k[2]) * (k[0] - k[2]))
    }
}

/// The field transfer of one piece at one frequency.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Transfer {
    /// Krylov–Duncan functions at z = βℓ.
    pub k: [f64; 4],
    /// β (1 per unit dimensionless length).
    pub beta: f64,
    /// Dimensionless bending stiffness ê.
    pub e: f64,
    /// z = βℓ.
    pub z: f64,
}

impl Transfer {
    /// Transfer over `len` of a section (ê, m̂) at Ω.
    pub fn new(e: f64, m: f64, omega: f64, len: f64) -> Self {
        let beta = (omega * omega * m / e).sqrt().sqrt();
        let z = beta * len;
        Transfer {
            k: krylov(z),
            beta,
            e,
            z,
        }
    }

    /// Transfer over `len` of a section of stiffness ê with the wavenumber β given.
    pub fn with_beta(e: f64, beta: f64, len: f64) -> Self {
        let z = beta * len;
        Transfer {
            k: krylov(z),
            beta,
            e,
            z,
        }
    }

    /// The transfer with its Ω-derivative at Ω, for the forward-mode passes (module docs
    /// of the [transfer solver](super)).
    pub fn dual(&self, omega: f64) -> Dual {
        let (b, e) = (self.beta, self.e);
        let d = [1.0, b, e * b * b, e * b * b * b];
        let f = self.k;
        let mut km = [[0.0; 4]; 4];
        let mut gm = [[0.0; 4]; 4];
        let half = 0.5 / omega;
        for i in 0..4 {
            for j in 0..4 {
                let n = (j + 4 - i) % 4;
                // Stored by columns (`km[j][i] = K_ij`), for `apply`.
                km[j][i] = f[n];
                gm[j][i] = half * ((i as f64 - j as f64) * f[n] + self.z * f[(n + 3) % 4]);
            }
        }
        Dual { d, km, gm }
    }

    /// `T y`.
    #[inline]
    pub fn apply(&self, y: [f64; 4]) -> [f64; 4] {
        let [s, t, u, v] = self.k;
        let (b, e) = (self.beta, self.e);
        let (b2, b3) = (b * b, b * b * b);
        let [w, wp, m, q] = y;
        [
            s * w + t / b * wp + u / (b2 * e) * m + v / (b3 * e) * q,
            b * v * w + s * wp + t / (b * e) * m + u / (b2 * e) * q,
            e * b2 * u * w + e * b * v * wp + s * m + t / b * q,
            e * b3 * t * w + e * b2 * u * wp + b * v * m + s * q,
        ]
    }

    /// The deflection `(T y)₀` alone.
    #[inline]
    pub fn deflection(&self, y: [f64; 4]) -> f64 {
        let [s, t, u, v] = self.k;
        let (b, e) = (self.beta, self.e);
        s * y[0] + t / b * y[1] + u / (b * b * e) * y[2] + v / (b * b * b * e) * y[3]
    }

    /// Dynamic stiffness blocks `(K₀₀, K₀₁, K₁₀, K₁₁)` (module docs).
    #[inline]
    pub fn stiffness(&self) -> [[[f64; 2]; 2]; 4] {
        let [s, t, u, v] = self.k;
        let (b, e) = (self.beta, self.e);
        let (b2, b3) = (b * b, b * b * b);
        let a = [[s, t / b], [b * v, s]];
        let c = [[e * b2 * u, e * b * v], [e * b3 * t, e * b2 * u]];
        let det = det_b_numerator(self.z, &self.k) / (b2 * b2 * e * e);
        let bi = [
            [u / (b2 * e) / det, -v / (b3 * e) / det],
            [-t / (b * e) / det, u / (b2 * e) / det],
        ];
        let bia = mul(&bi, &a);
        let abi = mul(&a, &bi);
        let abia = mul(&a, &bia);
        let jm = |x: [[f64; 2]; 2]| [x[1], [-x[0][0], -x[0][1]]];
        let neg = |x: [[f64; 2]; 2]| [[-x[0][0], -x[0][1]], [-x[1][0], -x[1][1]]];
        let cma = [
            [c[0][0] - abia[0][0], c[0][1] - abia[0][1]],
            [c[1][0] - abia[1][0], c[1][1] - abia[1][1]],
        ];
        [neg(jm(bia)), jm(bi), neg(jm(cma)), neg(jm(abi))]
    }

    /// `∫ m̂ w² ds` over the piece from its end states (module docs); `len` its length.
    pub fn kinetic(&self, m: f64, len: f64, y0: [f64; 4], y1: [f64; 4]) -> f64 {
        let b4 = self.beta.powi(4);
        let e = self.e;
        let f = |s: f64, y: [f64; 4]| {
            let (w, wp, w2, w3) = (y[0], y[1], y[2] / e, y[3] / e);
            s * (b4 * w * w - 2.0 * wp * w3 + w2 * w2) + 3.0 * w * w3 - wp * w2
        };
        m * (f(len, y1) - f(0.0, y0)) / (4.0 * b4)
    }
}

/// A piece transfer and its derivative in the factored form `T = D K D⁻¹`,
/// `dT/dΩ = D G D⁻¹`, with `D = diag(1, β, êβ², êβ³)`, `K_ij = F_{(j−i) mod 4}(z)`
/// (`F = (S, T, U, V)`) and, from `dβ/dΩ = β/(2Ω)` and `F' = (V, S, T, U)`,
/// `G_ij = ((i − j) F_{(j−i) mod 4} + z F'_{(j−i) mod 4}) / (2Ω)`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Dual {
    d: [f64; 4],
    /// `K` by columns: `km[j][i] = K_ij`.
    km: [[f64; 4]; 4],
    /// `G` by columns.
    gm: [[f64; 4]; 4],
}

impl Dual {
    /// `(T y, T dy + (dT/dΩ) y)`.
    #[inline]
    pub fn apply(&self, y: [f64; 4], dy: [f64; 4]) -> ([f64; 4], [f64; 4]) {
        let d = self.d;
        let u = [y[0], y[1] / d[1], y[2] / d[2], y[3] / d[3]];
        let du = [dy[0], dy[1] / d[1], dy[2] / d[2], dy[3] / d[3]];
        // Column by column, the four rows at once (vector lanes): row i's sums are formed
        // in the order j = 0 … 3, `a += K_ij u_j`, `b += K_ij du_j + G_ij u_j`.
        let mut a = [0.0; 4];
        let mut b = [0.0; 4];
        for j in 0..4 {
            let (k, g) = (&self.km[j], &self.gm[j]);
            for i in 0..4 {
                a[i] += k[i] * u[j];
                b[i] += k[i] * du[j] + g[i] * u[j];
            }
        }
        let mut out = [0.0; 4];
        let mut dout = [0.0; 4];
        for i in 0..4 {
            out[i] = d[i] * a[i];
            dout[i] = d[i] * b[i];
        }
        (out, dout)
    }
}

fn mul(a: &[[f64; 2]; 2], b: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [
        [
            a[0][0] * b[0][0] + a[0][1] * b[1][0],
            a[0][0] * b[0][1] + a[0][1] * b[1][1],
        ],
        [
            a[1][0] * b[0][0] + a[1][1] * b[1][0],
            a[1][0] * b[0][1] + a[1][1] * b[1][1],
        ],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn krylov_works() {
        // Series and closed form meet at z = Z_MAX: both are accurate there (1e-15).
        let a = krylov(Z_MAX);
        let b = krylov(Z_MAX * (1.0 + f64::EPSILON));
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-14 * y, "{x} vs {y}");
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn stiffness_works() {
        // Static limit: K → the Hermite element stiffness ê/ℓ³ [12, 6ℓ; …] (relative
        // O(z⁴) = 1e-12 at z = 1e-3); symmetric at any z ≤ Z_MAX (rounding, 1e-12).
        let (e, len) = (1.7f64, 0.3f64);
        let tr = Transfer::new(e, 1.0, 1e-6 / len.powi(2) / 1.0, len);
        let k = tr.stiffness();
        let c = e / len.powi(3);
        // Forces [Q₀, −M₀, −Q₁, M₁] against [w₀, w₀', w₁, w₁']: the diagonal terms and
        // the couplings of the Hermite element, the w–w' couplings up to the sign of M.
        assert!((k[0][0][0] - 12.0 * c).abs() < 1e-8 * c);
        assert!((k[0][1][1] - 4.0 * len * len * c).abs() < 1e-8 * c);
        assert!((k[3][0][0] - 12.0 * c).abs() < 1e-8 * c);
        assert!((k[3][1][1] - 4.0 * len * len * c).abs() < 1e-8 * c);
        assert!((k[1][0][0] + 12.0 * c).abs() < 1e-8 * c);
        assert!((k[1][1][1] - 2.0 * len * len * c).abs() < 1e-8 * c);
        assert!((k[0][0][1].abs() - 6.0 * len * c).abs() < 1e-8 * c);
        for omega in [1.0, 10.0, 40.0] {
            let tr = Transfer::new(e, 2.0, omega, len);
            assert!(tr.z <= Z_MAX);
            let k = tr.stiffness();
            let scale = k[0][0][0].abs().max(k[0][1][1].abs());
            for i in 0..2 {
                for j in 0..2 {
                    assert!((k[0][i][j] - k[0][j][i]).abs() < 1e-12 * scale);
                    assert!((k[3][i][j] - k[3][j][i]).abs() < 1e-12 * scale);
                    assert!((k[1][i][j] - k[2][j][i]).abs() < 1e-12 * scale);
                }
            }
        }
    }

    #[test]
    fn dual_works() {
        // T y against `apply`, and the derivative against a central difference
        // (step h = 1e-5 Ω: truncation ~ h² |T‴|/6 ≈ 1e-10, rounding ~ ε/h ≈ 1e-11,
        // relative to the largest entry).
        let (e, m, len) = (1.7, 0.6, 0.35);
        let y = [0.3, -1.2, 2.0, 0.7];
        let dy = [0.1, 0.4, -0.3, 0.2];
        for omega in [0.5, 8.0, 30.0] {
            let tr = Transfer::new(e, m, omega, len);
            let (ty, dty) = tr.dual(omega).apply(y, dy);
            let direct = tr.apply(y);
            let h = 1e-5 * omega;
            let up = Transfer::new(e, m, omega + h, len).apply(y);
            let down = Transfer::new(e, m, omega - h, len).apply(y);
            let tdy = tr.apply(dy);
            let scale = direct
                .iter()
                .chain(&tdy)
                .fold(1.0f64, |s, v| s.max(v.abs()));
            for i in 0..4 {
                assert!((ty[i] - direct[i]).abs() < 1e-14 * scale, "{omega} {i}");
                let fd = (up[i] - down[i]) / (2.0 * h) + tdy[i];
                assert!(
                    (dty[i] - fd).abs() < 1e-8 * scale,
                    "{omega} {i}: {} vs {fd}",
                    dty[i]
                );
            }
        }
    }

    #[test]
    fn krylov_series_works() {
        // The series against the closed forms on 1 ≤ z ≤ 3 (no cancellation there;
        // both to a few ε relative), and the leading terms at small z (U ≈ z²/2,
        // V ≈ z³/6 to relative O(z⁴)).
        for i in 0..=40 {
            // Across the branch points z = 1, 2 and up to Z_MAX.
            let z = 1.0 + 0.05 * i as f64 - if i == 0 { 1e-15 } else { 0.0 };
            let a = krylov(z);
            let b = [
                0.5 * (z.cosh() + z.cos()),
                0.5 * (z.sinh() + z.sin()),
                0.5 * (z.cosh() - z.cos()),
                0.5 * (z.sinh() - z.sin()),
            ];
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-14 * y.abs(), "z {z}: {x} vs {y}");
            }
        }
        let z = 1e-3;
        let k = krylov(z);
        assert!((k[2] - z * z / 2.0).abs() < 1e-12 * z * z);
        assert!((k[3] - z * z * z / 6.0).abs() < 1e-12 * z * z * z);
        // Below 1: the 5-term series against the full 8-term one (truncation 4e-19).
        for i in 1..=20 {
            let z = 0.05 * i as f64;
            let (a, b) = (krylov(z), series::<SERIES_TERMS>(z));
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= 4.0 * f64::EPSILON * y, "z {z}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn kinetic_works() {
        // ∫ w² ds against a 2000-interval Simpson rule on the transferred state
        // (quadrature error ~ h⁴ ≈ 1e-15 relative).
        let (e, m, omega, len) = (1.3, 0.8, 20.0, 0.4);
        let y0 = [0.3, -1.2, 2.0, 0.7];
        let tr = Transfer::new(e, m, omega, len);
        let y1 = tr.apply(y0);
        let n = 2000;
        let h = len / n as f64;
        let mut sum = 0.0;
        for i in 0..=n {
            let w = Transfer::new(e, m, omega, i as f64 * h).apply(y0)[0];
            let wt = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            sum += wt * w * w;
        }
        let simpson = m * sum * h / 3.0;
        let exact = tr.kinetic(m, len, y0, y1);
        assert!(
            (exact - simpson).abs() < 1e-11 * simpson,
            "{exact} vs {simpson}"
        );
    }
}
