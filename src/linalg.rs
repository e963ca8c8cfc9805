//! Dense linear algebra through faer (the only module that calls faer).
//!
//! [`dense_generalized_eigen`] solves `K φ = λ M φ` (K symmetric, M symmetric positive
//! definite) by reduction with the Cholesky factor `M = L Lᵀ`: `C = L⁻¹ K L⁻ᵀ`,
//! `C ψ = λ ψ`, `φ = L⁻ᵀ ψ`. O(N³); it loses accuracy on the lowest eigenvalues as the mesh
//! is refined (the rounding of C is relative to its largest eigenvalue, ≈ 5e-7 on f₁ at
//! 160 elements), so it is only a loose cross-check of the banded solver.
//! faer runs with its global parallelism setting (sequential unless changed).

use crate::error::{Error, Result};
use faer::{Mat, Side};

/// Eigenpairs of a dense generalized symmetric problem.
#[derive(Debug, Clone)]
pub struct DenseEigen {
    /// Eigenvalues λ, ascending.
    pub values: Vec<f64>,
    /// Eigenvectors (columns), M-normalised, `vectors[k]` belongs to `values[k]`.
    pub vectors: Vec<Vec<f64>>,
}

/// Solves `K φ = λ M φ` for dense row-major `n × n` `k` and `m`.
///
/// Errors: M not positive definite ([`Error::NotPositiveDefinite`]), or the symmetric
/// eigensolver failing ([`Error::Numerical`]).
pub fn dense_generalized_eigen(k: &[f64], m: &[f64], n: usize) -> Result<DenseEigen> {
    assert!(
        k.len() == n * n && m.len() == n * n,
        "dense eigen: dimension mismatch"
    );
    let km = Mat::from_fn(n, n, |i, j| k[i * n + j]);
    let mm = Mat::from_fn(n, n, |i, j| m[i * n + j]);
    let llt = mm
        .llt(Side::Lower)
        .map_err(|_| Error::NotPositiveDefinite {
            what: "dense M",
            pivot: 0,
            value: f64::NAN,
        })?;
    let l = llt.L();
    // X = L⁻¹ K, then C = L⁻¹ Xᵀ = L⁻¹ K L⁻ᵀ.
    let mut x = km.clone();
    l.solve_lower_triangular_in_place(x.as_mut());
    let mut c = x.transpose().to_owned();
    l.solve_lower_triangular_in_place(c.as_mut());
    let c = Mat::from_fn(n, n, |i, j| 0.5 * (c[(i, j)] + c[(j, i)]));
    let evd = c
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| Error::Numerical(format!("dense symmetric eigen: {e:?}")))?;
    let s = evd.S().column_vector();
    let mut u = evd.U().to_owned();
    l.transpose().solve_upper_triangular_in_place(u.as_mut());
    let values = (0..n).map(|i| s[i]).collect();
    let vectors = (0..n)
        .map(|j| (0..n).map(|i| u[(i, j)]).collect())
        .collect();
    Ok(DenseEigen { values, vectors })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_generalized_eigen_works() {
        // K = diag(2, 12), M = diag(1, 3): λ = 2, 4.
        let k = [2.0, 0.0, 0.0, 12.0];
        let m = [1.0, 0.0, 0.0, 3.0];
        let e = dense_generalized_eigen(&k, &m, 2).unwrap();
        assert!((e.values[0] - 2.0).abs() < 1e-14 && (e.values[1] - 4.0).abs() < 1e-14);
        // M-normalised: φ₁ᵀ M φ₁ = 3 φ₁[1]² = 1.
        assert!((3.0 * e.vectors[1][1].powi(2) - 1.0).abs() < 1e-14);
        let bad = [1.0, 0.0, 0.0, -1.0];
        assert!(dense_generalized_eigen(&k, &bad, 2).is_err());
    }
}
