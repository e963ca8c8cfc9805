//! Physical validity of a closed-loop run, and the feasibility of the move before it.
//!
//! A run's numbers only mean something while the arm model holds and the hardware
//! survives the run. [`Validity::assess`] checks a finished run against
//! [`Limits`](crate::model::Limits):
//!
//! - saturation: the fraction of control samples with the hub torque at `τ_max`, and with
//!   any PZT voltage at `U_max` (counted by the driver from the controller's command);
//! - tracking: the final error |e(T)| and the peak error max |e|;
//! - small deflections: the peak tip deflection max |w_tip| against `ratio · L`;
//! - strain: the peak surface strain of the beam and at the patches' outer surfaces.
//!   Bending strain at distance `z` from the neutral axis is `ε = z w''(x)`, and with the
//!   assumed modes `w(x, t) = Σ_k φ_k(x) q_k(t)`,
//!
//!   `ε(x, z, t) = z Σ_k φ_k''(x) q_k(t)`,
//!
//!   with `z = h_b/2` on the beam surface and `z = h_b/2 + h_p` on a patch's outer surface
//!   (the pairs are symmetric about the mid-plane, so the neutral axis stays there).
//!   [`StrainProbes`] holds `z φ_k''(x_j)` at a set of points (rows) per mode; the driver
//!   takes the peak of `|Σ_k c_jk q_k|` over the points after every integrator sub-step.
//!
//! Before anything is simulated, [`MoveCheck`] bounds the move itself: the rigid-body
//! torque of the desired motion is `J_0 θ̈_d(t)` (J_0 the arm's total inertia about the
//! hub), and the quintic `θ_d = θ_0 + Δ (10 s³ − 15 s⁴ + 6 s⁵)`, `s = t/t_e`, has
//! `θ̈_d = Δ/t_e² (60 s − 180 s² + 120 s³)`, largest in magnitude at `s = 1/2 ∓ √3/6`:
//! `max|θ̈_d| = (10√3/3) |Δ| / t_e²`. When `J_0 max|θ̈_d|` exceeds
//! `fraction · τ_max`, the move is flagged, and since that torque scales as `1/t_e²`
//! the move time that brings it to the bound is
//! `t_e' = t_e √(J_0 max|θ̈_d| / (fraction · τ_max))`.

use super::Metrics;
use crate::control::Quintic;
use crate::model::Limits;
use serde::Serialize;

/// Strain per unit modal coordinate at a set of points: `c_jk = z_j φ_k''(x_j)`, one row
/// per point (the beam surface points and the patch surface points apart).
///
/// The peak `max_j |c_j · q|` of a linear functional over the rows is attained at a
/// vertex of the convex hull of `{±c_j}`, so with two modes [`StrainProbes::new`] keeps
/// only the rows that are hull vertices (one of each ± pair): the same peak (to
/// round-off for a row on a hull edge) from a handful of rows instead of 41 + 5 p.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StrainProbes {
    modes: usize,
    beam: Vec<f64>,
    patch: Vec<f64>,
    /// Per mode k the largest `|c_jk|` over the beam rows and over the patch rows,
    /// interleaved `[beam_0, patch_0, beam_1, …]` (infinite, i.e. no skipping in
    /// [`StrainProbes::raise`], above [`SKIP_MAX_COEFF`]).
    coeff_max: Vec<f64>,
}

/// Largest coefficient for which [`StrainProbes::raise`] skips rows (with
/// [`SKIP_MIN_PEAK`], underflow in the bound stays far below its margin).
const SKIP_MAX_COEFF: f64 = 1e100;

/// Smallest running peak for which [`StrainProbes::raise`] skips rows.
const SKIP_MIN_PEAK: f64 = 1e-100;

/// Relative margin of the skip bound of [`StrainProbes::raise`] over the rounding of the
/// row sums and of the bound itself (`(2n + 2) u` for n modes, u = 2⁻⁵³: 1e-8 covers
/// n up to 10⁷).
const SKIP_MARGIN: f64 = 1e-8;

impl StrainProbes {
    /// Probes over `modes` modes: `beam` and `patch` hold rows of `modes` coefficients
    /// (strain per unit q_k) each.
    #[track_caller]
    pub fn new(modes: usize, beam: Vec<f64>, patch: Vec<f64>) -> Self {
        assert!(
            modes > 0 && beam.len() % modes == 0 && patch.len() % modes == 0,
            "strain probe rows must have one coefficient per mode"
        );
        let (beam, patch) = if modes == 2 {
            (hull_rows(&beam), hull_rows(&patch))
        } else {
            (beam, patch)
        };
        let col_max = |rows: &[f64], k: usize| {
            let a = rows
                .chunks_exact(modes)
                .map(|r| r[k].abs())
                .fold(0.0, f64::max);
            if a <= SKIP_MAX_COEFF {
                a
            } else {
                f64::INFINITY
            }
        };
        let coeff_max = (0..modes)
            .flat_map(|k| [col_max(&beam, k), col_max(&patch, k)])
            .collect();
        StrainProbes {
            modes,
            beam,
            patch,
            coeff_max,
        }
    }

    /// Number of rows kept (beam, patch).
    pub fn rows(&self) -> (usize, usize) {
        (self.beam.len() / self.modes, self.patch.len() / self.modes)
    }

    /// Number of modes of a row.
    pub fn modes(&self) -> usize {
        self.modes
    }

    /// The peak |strain| over the beam rows and over the patch rows for the modal
    /// coordinates `q` (the first [`StrainProbes::modes`] are used; missing ones are 0).
    pub fn peaks(&self, q: &[f64]) -> (f64, f64) {
        let n = self.modes.min(q.len());
        let m = self.modes;
        // Plain loops (the iterator chain cost ~35 instructions per row); two modes, the
        // default plant, unrolled. The same sums in the same order as the general path.
        let peak = |rows: &[f64]| {
            let mut best = 0.0f64;
            if n == 2 && m == 2 {
                let (q0, q1) = (q[0], q[1]);
                for r in rows.chunks_exact(2) {
                    best = best.max((r[0] * q0 + r[1] * q1).abs());
                }
            } else {
                for r in rows.chunks_exact(m) {
                    let mut v = 0.0;
                    for (c, x) in r[..n].iter().zip(q) {
                        v += c * x;
                    }
                    best = best.max(v.abs());
                }
            }
            best
        };
        (peak(&self.beam), peak(&self.patch))
    }

    /// Raises the running peaks `beam`, `patch` (≥ 0) to the peaks of
    /// [`StrainProbes::peaks`] at `q`: exactly `beam.max(peaks(q).0)` and
    /// `patch.max(peaks(q).1)`, but a set of rows is skipped when no row can exceed its
    /// running peak. With `A_k = max_j |c_jk|`, `|c_j · q| ≤ B = Σ_k A_k |q_k|`; the
    /// rounded sum of n products exceeds the exact one by at most the factor `(1 + u)^n`
    /// and the rounded B (non-negative terms) falls short of the exact one by at most
    /// `(1 − u)^n`, so the test `B (1 + 1e-8) < peak` (rounded) proves every rounded
    /// `|c_j · q| < peak` (the guards on `A_k` and the peak keep underflow out of the
    /// bound; NaN never skips). After the move, when the vibration has decayed below its
    /// peak, most sub-steps skip both sets.
    #[inline]
    pub fn raise(&self, q: &[f64], beam: &mut f64, patch: &mut f64) {
        let n = self.modes.min(q.len());
        let (mut bb, mut bp) = (0.0, 0.0);
        for (a, v) in self.coeff_max.chunks_exact(2).zip(&q[..n]) {
            bb += a[0] * v.abs();
            bp += a[1] * v.abs();
        }
        let skip =
            |bound: f64, peak: f64| peak >= SKIP_MIN_PEAK && bound * (1.0 + SKIP_MARGIN) < peak;
        let (skip_beam, skip_patch) = (skip(bb, *beam), skip(bp, *patch));
        if skip_beam && skip_patch {
            return;
        }
        let (b, p) = self.peaks(q);
        if !skip_beam {
            *beam = beam.max(b);
        }
        if !skip_patch {
            *patch = patch.max(p);
        }
    }
}

/// The two-mode rows `rows` (flattened pairs) reduced to the vertices of the convex hull
/// of `{±c_j}`, one of each ± pair (Andrew's monotone chain; collinear points dropped, as
/// a linear functional's maximum on an edge is at an end).
fn hull_rows(rows: &[f64]) -> Vec<f64> {
    let mut pts: Vec<[f64; 2]> = rows
        .chunks_exact(2)
        .flat_map(|r| [[r[0], r[1]], [-r[0], -r[1]]])
        .collect();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts.iter().flatten().copied().collect();
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(pts.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        for i in 0..pts.len() {
            let p = if pass == 0 {
                pts[i]
            } else {
                pts[pts.len() - 1 - i]
            };
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    // One of each ± pair: x > 0, or x = 0 and y ≥ 0.
    let mut out: Vec<f64> = hull
        .iter()
        .filter(|p| p[0] > 0.0 || (p[0] == 0.0 && p[1] >= 0.0))
        .flatten()
        .copied()
        .collect();
    if out.is_empty() {
        out = hull.iter().flatten().copied().collect();
    }
    out
}

/// The extremes of a run that the [`Metrics`] do not carry, for [`Validity::assess`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RunExtremes {
    /// Peak |w_tip| over the sub-steps (m).
    pub peak_tip_m: f64,
    /// Peak |ε| at the beam surface (-); 0 without [`StrainProbes`].
    pub peak_beam_strain: f64,
    /// Peak |ε| at a patch's outer surface (-); 0 without [`StrainProbes`].
    pub peak_patch_strain: f64,
    /// Fraction of control samples whose commanded |τ| exceeded τ_max.
    pub torque_saturation: f64,
    /// Fraction of control samples with some commanded |U_i| above U_max.
    pub voltage_saturation: f64,
    /// Whether strain was tracked (probes were set).
    pub strain_tracked: bool,
}

/// One checked quantity of a run: its value, its bound, and whether it is inside.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// What is checked, e.g. `tip deflection`.
    pub name: &'static str,
    /// The run's value (unit as `unit`).
    pub value: f64,
    /// The bound.
    pub limit: f64,
    /// Unit of `value` and `limit` (`m`, `rad`, `-`, `µε`).
    pub unit: &'static str,
    /// How the bound was set, e.g. `0.1 L`.
    pub basis: String,
    /// `value ≤ limit`.
    pub ok: bool,
}

/// The physical validity of one closed-loop run (`simulation.json` `validity`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Validity {
    /// Every check, in a fixed order (saturation, tracking, deflection, strain).
    pub checks: Vec<Check>,
    /// True when every check passed.
    pub valid: bool,
}

impl Validity {
    /// Checks the run with `metrics` and `extremes` on a beam of length `beam_length` (m)
    /// and Young's modulus `beam_modulus` (Pa) against `limits`.
    pub fn assess(
        metrics: &Metrics,
        extremes: &RunExtremes,
        beam_length: f64,
        beam_modulus: f64,
        limits: &Limits,
    ) -> Self {
        let check = |name, value: f64, limit: f64, unit, basis: String| Check {
            name,
            value,
            limit,
            unit,
            basis,
            // NaN values fail.
            ok: value <= limit,
        };
        let mut checks = vec![
            check(
                "torque saturation",
                extremes.torque_saturation,
                limits.max_torque_saturation,
                "-",
                "limits.max_torque_saturation".into(),
            ),
            check(
                "voltage saturation",
                extremes.voltage_saturation,
                limits.max_voltage_saturation,
                "-",
                "limits.max_voltage_saturation".into(),
            ),
            check(
                "final tracking error",
                metrics.final_error_rad,
                limits.max_final_error,
                "rad",
                "limits.max_final_error".into(),
            ),
            check(
                "peak tracking error",
                metrics.max_error_rad,
                limits.max_peak_error,
                "rad",
                "limits.max_peak_error".into(),
            ),
            check(
                "tip deflection",
                extremes.peak_tip_m,
                limits.tip_deflection_ratio * beam_length,
                "m",
                format!(
                    "limits.tip_deflection_ratio = {} L",
                    limits.tip_deflection_ratio
                ),
            ),
        ];
        if extremes.strain_tracked {
            checks.push(check(
                "beam surface strain",
                extremes.peak_beam_strain * 1e6,
                limits.beam_strain(beam_modulus) * 1e6,
                "µε",
                format!(
                    "limits.beam_strain_fraction = {} of σ_y/E_b, limits.beam_yield_stress = {:.3e} Pa",
                    limits.beam_strain_fraction, limits.beam_yield_stress
                ),
            ));
            checks.push(check(
                "patch surface strain",
                extremes.peak_patch_strain * 1e6,
                limits.patch_strain * 1e6,
                "µε",
                "limits.patch_strain".into(),
            ));
        }
        let valid = checks.iter().all(|c| c.ok);
        Validity { checks, valid }
    }

    /// The failed checks, e.g. `tip deflection 0.26 m > 0.08 m (0.1 L)`, joined by `; `
    /// (empty when valid).
    pub fn summary(&self) -> String {
        self.checks
            .iter()
            .filter(|c| !c.ok)
            .map(|c| {
                format!(
                    "{} {:.3} {} > {:.3} {} ({})",
                    c.name, c.value, c.unit, c.limit, c.unit, c.basis
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// The move's rigid-body torque against the torque limit, checked before a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MoveCheck {
    /// `J_0 max|θ̈_d|` (N m).
    pub rigid_torque_nm: f64,
    /// `control.max_torque` τ_max (N m).
    pub max_torque_nm: f64,
    /// `rigid_torque_nm / max_torque_nm`.
    pub fraction: f64,
    /// The allowed fraction (`limits.rigid_torque_fraction`).
    pub allowed_fraction: f64,
    /// The move time t_e (s).
    pub t_end: f64,
    /// The move time at which the rigid torque equals the allowed fraction of τ_max (s);
    /// above `t_end` when the move is too fast.
    pub advised_t_end: f64,
}

impl MoveCheck {
    /// The peak acceleration of the quintic `trajectory`: `(10√3/3) |Δθ| / t_e²` (rad/s²).
    pub fn peak_acceleration(trajectory: &Quintic) -> f64 {
        10.0 * 3f64.sqrt() / 3.0 * (trajectory.theta_end - trajectory.theta0).abs()
            / (trajectory.t_end * trajectory.t_end)
    }

    /// The check of `trajectory` on an arm of total hub inertia `j0` (kg m²) with torque
    /// limit `max_torque` (N m) and allowed fraction `allowed_fraction`.
    pub fn new(j0: f64, trajectory: &Quintic, max_torque: f64, allowed_fraction: f64) -> Self {
        let rigid = j0 * Self::peak_acceleration(trajectory);
        let fraction = rigid / max_torque;
        MoveCheck {
            rigid_torque_nm: rigid,
            max_torque_nm: max_torque,
            fraction,
            allowed_fraction,
            t_end: trajectory.t_end,
            advised_t_end: trajectory.t_end * (fraction / allowed_fraction).sqrt(),
        }
    }

    /// True when the rigid torque is within the allowed fraction of τ_max.
    pub fn is_feasible(&self) -> bool {
        self.fraction <= self.allowed_fraction
    }

    /// The warning with the advice, or `None` when feasible.
    pub fn warning(&self) -> Option<String> {
        (!self.is_feasible()).then(|| {
            format!(
                "move too fast for the arm: its rigid-body torque J_0 max|θ̈_d| = {:.3} N m is \
                 {:.0} % of control.max_torque = {} N m (allowed {:.0} %, \
                 limits.rigid_torque_fraction); lengthen trajectory.t_end from {} s to at \
                 least {:.3} s (the torque scales as 1/t_end²)",
                self.rigid_torque_nm,
                100.0 * self.fraction,
                self.max_torque_nm,
                100.0 * self.allowed_fraction,
                self.t_end,
                self.advised_t_end.ceil_to(3),
            )
        })
    }
}

/// What to change when no closed-loop run is valid, from the first problem's status (a
/// sweep row's `status` or an evaluation's error): the `limits.*` keys of the failed
/// checks for a run outside the limits, the design keys for an unstable or diverged loop.
///
/// # Examples
/// ```
/// let a = sfm_place::sim::remedy(
///     "invalid: torque saturation 0.4 - > 0.2 - (limits.max_torque_saturation)",
/// );
/// assert!(a.contains("`limits.max_torque_saturation`") && a.contains("`trajectory.t_end`"));
/// ```
pub fn remedy(problem: &str) -> String {
    let mut keys: Vec<&str> = Vec::new();
    for (i, _) in problem.match_indices("limits.") {
        let key = &problem[i..];
        let end = key
            .char_indices()
            .skip("limits.".len())
            .find(|(_, c)| !(c.is_ascii_lowercase() || *c == '_'))
            .map_or(key.len(), |(j, _)| j);
        if !keys.contains(&&key[..end]) {
            keys.push(&key[..end]);
        }
    }
    if problem.contains("invalid: ") {
        let quoted: Vec<String> = keys.iter().map(|k| format!("`{k}`")).collect();
        format!(
            "every run is outside the physical limits ({}): slow the move (a longer \
             `trajectory.t_end`) or raise `control.max_torque` if the motor allows it; relax \
             those `[limits]` keys only if the hardware can take it",
            quoted.join(", ")
        )
    } else {
        "the closed loop fails (unstable sampled loop or a diverged run): try \
         `control.lqr.preset = \"bryson\"`, a higher `simulation.control_rate` (with a \
         `simulation.step` that divides its period), a smaller `control.pzt.rate_gain` \
         (smc-pzt), or a slower move (`trajectory.t_end`)"
            .to_string()
    }
}

/// Rounding up to a number of decimals (so that the advised move time clears the flag).
trait CeilTo {
    fn ceil_to(self, decimals: i32) -> f64;
}

impl CeilTo for f64 {
    fn ceil_to(self, decimals: i32) -> f64 {
        let s = 10f64.powi(decimals);
        (self * s).ceil() / s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The peaks against the sums written out row by row, for the unrolled two-mode path
    /// and the general one (three modes, and two of three modes given).
    #[test]
    fn strain_peaks_work() {
        let rows = |n: usize, count: usize| -> Vec<f64> {
            (0..n * count)
                .map(|i| ((i as f64 * 0.7548).fract() - 0.5) * 1e-3)
                .collect()
        };
        for n in [2usize, 3] {
            let (beam, patch) = (rows(n, 41), rows(n, 10));
            let p = StrainProbes::new(n, beam.clone(), patch.clone());
            for q in [vec![0.3, -1.2, 0.05], vec![-2.0, 0.4, 1.0], vec![0.7, 0.1]] {
                let used = n.min(q.len());
                let brute = |r: &[f64]| {
                    let mut best = 0.0f64;
                    for row in r.chunks(n) {
                        let v: f64 = (0..used).map(|k| row[k] * q[k]).sum();
                        best = best.max(v.abs());
                    }
                    best
                };
                let (b, pz) = p.peaks(&q);
                assert!(
                    (b - brute(&beam)).abs() <= 1e-15 * b.max(1e-300),
                    "{n} {q:?}"
                );
                assert!((pz - brute(&patch)).abs() <= 1e-15 * pz.max(1e-300));
                assert!(b > 0.0 && pz > 0.0);
            }
            if n == 2 {
                // Two modes: only hull rows are kept, and the peaks still match the brute
                // force over all rows in every direction (round-off: 1e-15 relative).
                let (kb, kp) = p.rows();
                assert!(kb < 41 && kp <= 10 && kb >= 1 && kp >= 1, "{kb} {kp}");
                for k in 0..3600 {
                    let a = k as f64 * std::f64::consts::PI / 1800.0;
                    let q = [a.cos() * 0.01, a.sin() * 0.003];
                    let brute = |r: &[f64]| {
                        r.chunks(2)
                            .map(|c| (c[0] * q[0] + c[1] * q[1]).abs())
                            .fold(0.0, f64::max)
                    };
                    let (b, pz) = p.peaks(&q);
                    assert!((b - brute(&beam)).abs() <= 1e-15 * b, "{a}");
                    assert!((pz - brute(&patch)).abs() <= 1e-15 * pz, "{a}");
                }
            }
        }
        // Degenerate rows: all zero, and all collinear.
        let z = StrainProbes::new(2, vec![0.0; 8], vec![1.0, 2.0, -2.0, -4.0, 0.5, 1.0]);
        let (b, pz) = z.peaks(&[0.3, -0.7]);
        assert!(b.abs() < 1e-300);
        assert!((pz - (2.0 * 0.3 - 4.0 * 0.7f64).abs()).abs() < 1e-15);
        assert_eq!(z.rows().1, 1);
    }

    /// [`StrainProbes::raise`] against the running maximum of [`StrainProbes::peaks`],
    /// bit for bit, along a growing then decaying oscillation (most late steps skip), and
    /// at the bound's edge: `q` along the longest row, scaled so that `|c_j · q|` is the
    /// running peak times `1 ± 1e-15` (equal bits, or the larger value, must come out).
    #[test]
    fn strain_raise_matches_peaks_works() {
        // Running peaks `run = [raised beam, raised patch, max beam, max patch]`.
        fn step(p: &StrainProbes, q: &[f64], run: &mut [f64; 4]) {
            let [rb, rp, mb, mp] = run;
            p.raise(q, rb, rp);
            let (b, pz) = p.peaks(q);
            *mb = mb.max(b);
            *mp = mp.max(pz);
            assert_eq!(rb.to_bits(), mb.to_bits(), "beam {q:?}");
            assert_eq!(rp.to_bits(), mp.to_bits(), "patch {q:?}");
        }
        for n in [2usize, 3, 5] {
            let rows = |count: usize, seed: f64| -> Vec<f64> {
                (0..n * count)
                    .map(|i| ((i as f64 * 0.7548 + seed).fract() - 0.5) * 1e-3)
                    .collect()
            };
            let p = StrainProbes::new(n, rows(41, 0.1), rows(10, 0.37));
            let mut run = [0.0f64; 4];
            let check = |q: &[f64], run: &mut [f64; 4]| step(&p, q, run);
            for k in 0..4000 {
                let t = k as f64 * 5e-4;
                let amp = if t < 0.5 {
                    t
                } else {
                    0.5 * (-(t - 0.5) * 3.0).exp()
                };
                let q: Vec<f64> = (0..n)
                    .map(|j| amp * (t * (40.0 + 97.0 * j as f64)).sin() / (1.0 + j as f64))
                    .collect();
                check(&q, &mut run);
            }
            check(&vec![0.0; n], &mut run);
            check(&vec![f64::NAN; n], &mut run);
            // A beam row at the column maxima (bound attained: `c · q = Σ A_k |q_k|` for
            // q along +1), q scaled so that this row's value is the running peak times
            // 1 ± 1e-15 and 1 + 1e-12.
            let mut beam = rows(41, 0.1);
            let top: Vec<f64> = (0..n)
                .map(|k| beam.chunks(n).map(|r| r[k].abs()).fold(0.0, f64::max))
                .collect();
            beam.extend_from_slice(&top);
            let p = StrainProbes::new(n, beam, rows(10, 0.37));
            let mut run = [0.0f64; 4];
            let check = |q: &[f64], run: &mut [f64; 4]| step(&p, q, run);
            check(&vec![0.5; n], &mut run);
            let sum: f64 = top.iter().sum();
            for f in [1.0 - 1e-15, 1.0, 1.0 + 1e-15, 1.0 - 1e-12, 1.0 + 1e-12] {
                let t = f * run[0] / sum;
                check(&vec![t; n], &mut run);
            }
        }
    }

    /// The closed-form peak acceleration against the quintic's own acceleration sampled on
    /// 200 001 points: the sampled maximum is below the peak by O(h²) ≈ 1e-9 relative.
    #[test]
    fn remedy_works() {
        let a = remedy(
            "invalid: tip deflection 0.3 m > 0.1 m (limits.tip_deflection_ratio = 0.1 L); \
             torque saturation 0.4 - > 0.2 - (limits.max_torque_saturation)",
        );
        assert!(
            a.contains("(`limits.tip_deflection_ratio`, `limits.max_torque_saturation`)"),
            "{a}"
        );
        let b = remedy("closed loop failed: sampled closed loop unstable: spectral radius 1.2");
        assert!(b.contains("`control.lqr.preset"), "{b}");
        assert!(!b.contains("limits."), "{b}");
    }

    #[test]
    fn peak_acceleration_works() {
        let q = Quintic {
            theta0: 0.2,
            theta_end: -1.1,
            t_end: 1.7,
        };
        let n = 200_000;
        let sampled = (0..=n)
            .map(|i| q.at(q.t_end * i as f64 / n as f64).accel.abs())
            .fold(0.0, f64::max);
        let exact = MoveCheck::peak_acceleration(&q);
        assert!(
            (sampled - exact).abs() < 1e-8 * exact,
            "{sampled} vs {exact}"
        );
    }

    /// The advised move time brings the rigid torque to the allowed fraction exactly
    /// (torque ∝ 1/t_e²), and the rounded-up advice clears the flag.
    #[test]
    fn move_check_advice_works() {
        let q = Quintic {
            theta0: 0.0,
            theta_end: 1.0,
            t_end: 0.5,
        };
        let c = MoveCheck::new(0.3, &q, 5.0, 0.5);
        // 0.3 · 5.7735 · 1 / 0.25 = 6.928 N m > 2.5 N m.
        assert!(!c.is_feasible());
        assert!(c.warning().unwrap().contains("trajectory.t_end"));
        let slower = Quintic {
            t_end: c.advised_t_end,
            ..q
        };
        let c2 = MoveCheck::new(0.3, &slower, 5.0, 0.5);
        assert!((c2.fraction - 0.5).abs() < 1e-12);
        let rounded = Quintic {
            t_end: c.advised_t_end.ceil_to(3),
            ..q
        };
        assert!(MoveCheck::new(0.3, &rounded, 5.0, 0.5).is_feasible());
    }

    /// Peaks over rows: |Σ c q| per row, max over rows, beam and patch apart.
    #[test]
    fn strain_probe_peaks_work() {
        let p = StrainProbes::new(2, vec![1.0, 2.0, -3.0, 0.5], vec![0.25, 0.0]);
        let (b, pt) = p.peaks(&[1.0, -1.0]);
        assert!((b - 3.5).abs() < 1e-15);
        assert!((pt - 0.25).abs() < 1e-15);
    }

    /// A run beyond the deflection bound is invalid and says so in the summary.
    #[test]
    fn validity_assess_captures_errors() {
        let m = Metrics {
            final_error_rad: 1e-4,
            max_error_rad: 0.01,
            ..Metrics::default()
        };
        let mut x = RunExtremes {
            peak_tip_m: 0.26,
            ..RunExtremes::default()
        };
        let v = Validity::assess(&m, &x, 0.8, 25e9, &Limits::default());
        assert!(!v.valid);
        let s = v.summary();
        assert!(
            s.contains("tip deflection 0.260 m > 0.080 m (limits.tip_deflection_ratio = 0.1 L)"),
            "{s}"
        );
        x.peak_tip_m = 0.01;
        x.strain_tracked = true;
        x.peak_patch_strain = 1400e-6;
        let v = Validity::assess(&m, &x, 0.8, 25e9, &Limits::default());
        assert!(!v.valid && v.summary().starts_with("patch surface strain 1400.000 µε"));
        x.peak_patch_strain = 100e-6;
        assert!(Validity::assess(&m, &x, 0.8, 25e9, &Limits::default()).valid);
    }
}
