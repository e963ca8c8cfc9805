//! Fast exact frequencies and mode shapes of the stepped beam: transfer matrices with a
//! certified (Wittrick–Williams) mode count, warm-started along a sweep.
//!
//! # Model
//! The arm is piecewise uniform (bare and patched segments), Euler–Bernoulli, with the tip
//! mass `m_L` and rotary inertia `J_L` at the free end and a clamped or hub root, as in
//! [`crate::fe::exact`]. All quantities are made dimensionless with the bare beam:
//! `x̂ = x/L`, `ê = EI/EI_b`, `m̂ = m/m_b`, `Ω = ω/ω_ref` with
//! `ω_ref = sqrt(EI_b/(m_b L⁴))`, `m̂_L = m_L/(m_b L)`, `Ĵ = J/(m_b L³)`, `r̂ = r/L`.
//! The state `y = [u, u', M, Q]` (absolute deflection u; for the hub `u = (r+x)θ + w`) is
//! carried over each piece by the Krylov–Duncan transfer (see `piece.rs`).
//!
//! # Determinant, and its conditioning
//! The two root-admissible states (clamped: `e₃, e₄`; hub:
//! `[r̂, 1, −Ω² Ĵ_h, 0]`, `[0, 0, r̂, 1]`) are carried to the tip, and the frequency
//! equation is the vanishing of the 2×2 determinant of their tip residuals
//! `(M − Ω² Ĵ_L u', Q + Ω² m̂_L u)`. Carried naively, both columns grow like `cosh βx`
//! and become parallel: the determinant is a difference of products of size
//! `cosh² βL` with a result of size `cosh βL`, which loses `log₁₀ cosh βL` digits
//! (3–5 digits at βL ≈ 8–11, the cosh·cos cancellation). Here each segment is cut into
//! pieces with `z = βℓ ≤ 3`, and after every piece the two columns are re-orthonormalised
//! (Gram–Schmidt, `[c₁ c₂] = [q₁ q₂] R`, `R` upper triangular with a positive diagonal).
//! That multiplies the determinant by `1/det R > 0`: same zeros, same sign, and a value of
//! order one. Within a piece the columns lose at most `e^{3} ≈ 20` in their independent
//! parts, so the determinant near a root has a relative error of a few tens of ε per
//! piece and the roots come out to rounding level (checked against the bisection of
//! [`crate::fe::exact`] to 1e-10 over the reference sweeps).
//!
//! # Mode count
//! Wittrick–Williams: the number of eigenvalues below Ω is `J₀ + s{K(Ω)}`, with `s` the
//! number of negative pivots of the assembled dynamic stiffness `K(Ω)` (nodes at the piece
//! ends, `K₀₀ … K₁₁` of each piece, the tip's `−Ω² diag(m̂_L, Ĵ_L)`, for the hub the
//! root DOF θ with `(u, u') = (r̂, 1) θ` and `−Ω² Ĵ_h`) and `J₀` the clamped–clamped
//! eigenvalues of the pieces below Ω, which is 0 because every piece has `z ≤ 3 < 4.730`.
//! K is block tridiagonal, so `s` comes from the 2×2 block elimination root → tip in the
//! same pass as the determinant (Sylvester's inertia of each 2×2 pivot). For the hub the
//! rigid mode (Ω = 0) is among the eigenvalues below any Ω > 0 and is subtracted.
//!
//! # Root search
//! Two paths. The *warm* path, for a solve that follows other solves (sweep
//! neighbours differ by one grid step):
//! 1. Newton's method on the determinant from the linear extrapolation
//!    `2 Ω_k⁽ⁱ⁻¹⁾ − Ω_k⁽ⁱ⁻²⁾` of the two previous roots of mode k, until `|ΔΩ| ≤ 4 ε Ω`
//!    or the quadratic convergence of the last two steps `s₁, s₂` predicts an error
//!    `|s₂|³/s₁² ≤ ε Ω` (typically 2 passes). The derivative comes from the same pass in forward mode: each piece
//!    carries `(y, dy/dΩ)` by `T` and `dT/dΩ` (`piece.rs`: `T = D K D⁻¹`, and `dT/dΩ`
//!    from `dβ/dΩ = β/(2Ω)` and `S' = V, T' = S, U' = T, V' = U`). This lean pass carries
//!    no count and re-orthonormalises only after a wavenumber length `Σ z > 6` (the plain
//!    determinant of columns grown over `z ≤ 6` loses at most `log₁₀ cosh 6 ≈ 2.3`
//!    digits, a relative error ~200 ε near a root: the two lowest modes of the reference
//!    arm, `βL < 6`, need no orthonormalisation at all); the derivative columns get the
//!    same `R⁻¹`, which scales the determinant by the frozen `1/det R` and leaves the
//!    Newton step that of the plain determinant.
//! 2. Certification by the count at n points only: `N = k` at the midpoint of roots k
//!    and k + 1, and `N = n` at `Ω_n (1 + 10⁻⁶)`. With the zeros found in between, the
//!    k-th zero is the k-th eigenvalue, so no root is skipped or taken twice. If Newton
//!    fails or a count disagrees (modes closer than the extrapolation's error, a sweep
//!    jumping to a new line), the solve falls back to the *cold* path below
//!    ([`TransferSolver::fallbacks`] counts it).
//!
//! A warm result depends on the start at the rounding level (~1e-15 relative), so a
//! sweep makes the start a function of the candidate's rank: the sweep engine solves
//! chains of 64 consecutive ranks in order, each after [`TransferSolver::reset`] and a
//! cold solve of its predecessor.
//!
//! The *cold* path (the first solve, after [`TransferSolver::reset`], or with the warm
//! start off) is certified by the count at every step and does not depend on the start:
//! root k is bracketed by the count alone: a bracket `[a, b]` holds root k and no other
//! iff `N(a) = k − 1` and `N(b) = k`, so no root is skipped or taken twice, whatever the
//! determinant does (close modes, heavy tips).
//! 1. An approximation: a bracket by doubling, bisection on the count until root k is
//!    alone, and Illinois steps to 1e-6 (for a fallback, the warm extrapolation).
//! 2. The canonical cell: the floats whose 30 low bits are zero split the line into
//!    cells of relative width 2.4e-7 to 4.8e-7; the cell `[g_j, g_{j+1}]` with
//!    `N(g_j) < k ≤ N(g_{j+1})` is found from the cell of the approximation by secant
//!    steps on the grid points (doubling steps when they stall on one side, bisection
//!    on j when they stall inside a bracket). It depends on the count only, not on the
//!    start.
//! 3. In the cell: bisection on the count until root k is alone (only for modes closer
//!    than the cell), then a secant on the determinant kept inside the bracket by the
//!    determinant's sign (bisection when the step leaves it or stops shrinking), until
//!    `|Δω| ≤ 4 ε ω` (or, at the determinant's rounding level, until the steps stop
//!    shrinking below `64 ε ω`). The count certifies the cell; it is not used to locate
//!    the root inside it, because its pivots (Schur complements of short, stiff pieces)
//!    carry a rounding of up to ~1e-10 relative in the position of the sign change.
//!
//! Steps 2–3 are a function of the cell, so a cold result is the same, bit for bit, from
//! any start *where the count is monotone*. It is not always: where a piece is very
//! short (a patch ending 0.25 mm from the tip, on a 0.25 mm grid) the count flips back
//! and forth over several cells around the root, and a cell search started far from the
//! root (an earlier version started the cold solve after a reset from the roots solved
//! before it) can end in a cell next to the root, off by up to ~4e-6 relative, and even
//! from step 1 it can (3.3e-6 for a patch at 0.06425 m and one at 0.35975 m on the
//! reference arm). The warm path started from such a root converges to the root itself
//! (Newton on the determinant; that layout's sweep row agrees with 1,600-element FE to
//! 1e-12). The cold path always runs step 1, so it is a function of the arm and the
//! layout alone, and a sweep's rows do not depend on the thread count.
//!
//! # Piece functions
//! The Krylov–Duncan functions of a piece (`z ≤ 3`) come from their power series in
//! `z⁴`, whose terms are all positive (no cancellation, no transcendental call): 5 to 8
//! terms by the size of `z`, truncation below 1e-18 relative.
//!
//! # Mode shapes
//! The last pass at a root (the last Newton pass, or a stored pass of the cold path)
//! keeps each piece's basis and `R` (identity where the lean pass did not
//! re-orthonormalise); the null vector of the
//! tip residual matrix gives the mode in the tip basis and `c_{p−1} = R_p⁻¹ c_p` carries
//! it back (the stable direction of the recursion). Deflections at the sample points come
//! from the piece transfer over the partial length; the modal mass
//! `∫ m u² + m_L u(L)² + J_L u'(L)² + J_h θ²` (θ = u'(0)) uses the exact integral of
//! `piece.rs`, so the shapes are normalised as the FE modes (`φᵀ M φ = 1`, relative
//! deflection `w = u − (r + x) θ`, tip deflection positive).
//!
//! Main type: [`TransferSolver`].
//!
//! # References
//! - W. H. Wittrick, F. W. Williams, "A general algorithm for computing natural
//!   frequencies of elastic structures", *Q. J. Mech. Appl. Math.* 24 (1971) 263–284.
//! - F. W. Williams, W. H. Wittrick, "An automatic computational procedure for
//!   calculating natural frequencies of skeletal structures", *Int. J. Mech. Sci.* 12
//!   (1970) 781–791 (the `J₀` count of a clamped–clamped member).
//! - S. K. Godunov, "On the numerical solution of boundary-value problems for systems of
//!   linear ordinary differential equations", *Uspekhi Mat. Nauk* 16 (1961) 171–174
//!   (orthonormalisation of the carried solutions).
//! - E. C. Pestel, F. A. Leckie, *Matrix Methods in Elastomechanics*, McGraw-Hill 1963.

mod piece;
mod solver;

pub use solver::TransferSolver;
