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

/// Krylov–Duncan functions `(S, T, U, V)` at `z ≥ 0`: `S = (cosh z + cos z)/2`,
/// `T = (sinh z + sin z)/2`, `U = (cosh z − cos z)/2`, `V = (sinh z − sin z)/2`.
/// For `z < 1` the power series (the closed forms of U, V cancel there); the 24 terms
/// leave a truncation below `1/24! ≈ 1.6e-24`.
pub(super) fn krylov(z: f64) -> [f64; 4] {
    if z < 1.0 {
        let mut out = [0.0; 4];
        let mut term = 1.0;
        for k in 0..24 {
            if k > 0 {
                term *= z / k as f64;
            }
            out[k % 4] += term;
        }
        out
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

/// `U² − TV = (1 − cosh z cos z)/2`, evaluated without the cancellation of the products.
fn det_b_numerator(z: f64, k: &[f64; 4]) -> f64 {
    if z < 1.0 {
        k[2] * k[2] - k[1] * k[3]
    } else {
        0.5 * (1.0 - z.cosh() * z.cos())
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

    /// Dynamic stiffness blocks `(K₀₀, K₀₁, K₁₀, K₁₁)` (module docs).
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
        // Series and closed form meet at z = 1: both are accurate there (1e-15).
        let a = krylov(1.0 - 1e-15);
        let z: f64 = 1.0;
        let b = [
            0.5 * (z.cosh() + z.cos()),
            0.5 * (z.sinh() + z.sin()),
            0.5 * (z.cosh() - z.cos()),
            0.5 * (z.sinh() - z.sin()),
        ];
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-14, "{x} vs {y}");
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
