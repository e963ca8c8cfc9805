//! Loop health of a closed-loop run.
//!
//! The sampled closed loop is linearised about the run (the metrics carry the spectral
//! radius of its transition matrix before the stop and, with the brake, after it). Before
//! the stop the loop must be strictly stable (radius < 1). After a braked stop the beam
//! alone is left, and an undamped beam is marginal: its radius is 1 up to round-off, so
//! up to 1 + [`MARGINAL_RADIUS_TOL`] counts as stable there. A NaN radius (eigenvalues
//! not computable) counts as unstable.

use super::Metrics;
use crate::error::{Error, Result};

/// How far above 1 the spectral radius after a braked stop may be and still count as
/// marginal (undamped modes, see the module docs), not unstable: 1e-9. The linearisation's
/// round-off on the lossless arm under `smc` is ≈ 1e-15 (measured over the reference
/// sweeps); a real slow instability is larger: the composite gain (designed for the free
/// hub) on a pair at a ≈ 0.076 m, where the pair hardly reaches mode 2, gives 1 + 1.6e-6,
/// and a 60 s run shows that mode's energy growing at the matching rate.
pub const MARGINAL_RADIUS_TOL: f64 = 1e-9;

/// Error when the sampled closed loop of a run is unstable (spectral radius ≥ 1 before the
/// stop, or > 1 + [`MARGINAL_RADIUS_TOL`] after a braked stop; NaN counts as unstable):
/// such a run's metrics are not to be ranked. See the module docs.
pub fn check_loop(m: &Metrics) -> Result<()> {
    let before = m.loop_spectral_radius;
    let after = m.loop_spectral_radius_after_stop.unwrap_or(0.0);
    // NaN radii (eigenvalues not computable) fail both comparisons.
    let stable_before = before.is_finite() && before < 1.0;
    let stable_after = after.is_finite() && after <= 1.0 + MARGINAL_RADIUS_TOL;
    if !stable_before || !stable_after {
        return Err(Error::Numerical(format!(
            "sampled closed loop unstable: spectral radius {:.6}{}",
            m.loop_spectral_radius,
            m.loop_spectral_radius_after_stop
                .map(|r| format!(", after the stop {r:.6}"))
                .unwrap_or_default()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The health rule on hand-set radii: strictly inside before the stop; after the stop
    /// up to 1 + tol (marginal) is accepted, beyond it or NaN is not.
    #[test]
    fn check_loop_captures_errors() {
        let m = |before: f64, after: Option<f64>| Metrics {
            loop_spectral_radius: before,
            loop_spectral_radius_after_stop: after,
            ..Metrics::default()
        };
        assert!(check_loop(&m(0.997, None)).is_ok());
        assert!(check_loop(&m(0.997, Some(0.99))).is_ok());
        assert!(check_loop(&m(0.997, Some(1.0 + 1e-15))).is_ok());
        assert!(check_loop(&m(0.997, Some(1.0 + 0.5 * MARGINAL_RADIUS_TOL))).is_ok());
        assert!(check_loop(&m(0.997, Some(1.0 + 2.0 * MARGINAL_RADIUS_TOL))).is_err());
        assert!(check_loop(&m(1.0, None)).is_err());
        assert!(check_loop(&m(1.58, Some(0.99))).is_err());
        assert!(check_loop(&m(f64::NAN, None)).is_err());
        assert!(check_loop(&m(0.997, Some(f64::NAN))).is_err());
        let msg = check_loop(&m(1.5837, Some(0.9965)))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("unstable") && msg.contains("1.583700") && msg.contains("0.996500"));
    }
}
