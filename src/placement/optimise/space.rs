//! The search space: the feasible layouts of P pairs and their unconstrained
//! reparametrisation `z ↦ S · sorted(fold(z))` (see the folder's module docs).

use crate::model::{Arm, Layout};
use crate::placement::Feasibility;
use crate::{Error, Param, Result};

/// The feasible set of p-pair layouts on a beam, with its reparametrisation (module docs).
#[derive(Clone, Debug)]
pub struct PlacementSpace {
    pub(super) beam_length: f64,
    pub(super) patch_length: f64,
    pub(super) min_gap: f64,
    pub(super) pairs: usize,
    pub(super) slack: f64,
    pub(super) resolution: f64,
}

impl PlacementSpace {
    /// `pairs` pairs of length `patch_length` (m) on a beam of `beam_length` (m), neighbours
    /// at least `min_gap` (m) apart.
    ///
    /// Errors: [`Error::InvalidParameter`] (parameter [`Param::Pairs`]) if `pairs = 0` or the
    /// pairs do not fit (`S < 0`); key `placement.min_gap` if the gap is negative; key
    /// `beam.length` / `actuator.length` for non-positive lengths.
    pub fn new(beam_length: f64, patch_length: f64, pairs: usize, min_gap: f64) -> Result<Self> {
        if !(beam_length.is_finite() && beam_length > 0.0) {
            return Err(Error::invalid(
                "beam.length",
                format!("{beam_length} m must be > 0"),
            ));
        }
        if !(patch_length.is_finite() && patch_length > 0.0) {
            return Err(Error::invalid(
                "actuator.length",
                format!("{patch_length} m must be > 0"),
            ));
        }
        if !(min_gap.is_finite() && min_gap >= 0.0) {
            return Err(Error::invalid(
                "placement.min_gap",
                format!("{min_gap} m must be ≥ 0"),
            ));
        }
        if pairs == 0 {
            return Err(Error::param(Param::Pairs, "at least one pair is needed"));
        }
        let p = pairs as f64;
        let slack = beam_length - p * patch_length - (p - 1.0) * min_gap;
        if slack < -1e-12 * beam_length {
            return Err(Error::param(
                Param::Pairs,
                format!(
                    "{pairs} pairs of {patch_length} m with gaps of {min_gap} m do not fit on \
                     {beam_length} m"
                ),
            ));
        }
        Ok(PlacementSpace {
            beam_length,
            patch_length,
            min_gap,
            pairs,
            slack: slack.max(0.0),
            resolution: 0.0,
        })
    }

    /// Placement resolution r (m, ≥ 0): the free offsets `s_i` of [`Self::layout`] are
    /// rounded to multiples of r (and kept ≤ S), so every layout lies on a lattice of
    /// spacing r shifted by the pitch `L_p + g`, and neighbouring pairs either touch or
    /// leave at least r between them. This keeps the FE mesh free of the needle elements
    /// that a pair end a few nanometres from the root or from a neighbour would create
    /// (their stiffness ~ 1/l³ ruins the conditioning: spurious frequency changes and
    /// failed eigen-solves). 0: no rounding. Defaults to 0.
    pub fn with_resolution(mut self, resolution: f64) -> Result<Self> {
        if !(resolution.is_finite() && resolution >= 0.0) {
            return Err(Error::param(
                Param::Resolution,
                format!("{resolution} m must be ≥ 0"),
            ));
        }
        self.resolution = resolution;
        Ok(self)
    }

    /// The placement resolution (m), 0 for none.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The space of `pairs` pairs of the arm's actuator on its beam.
    pub fn from_arm(arm: &Arm, pairs: usize, min_gap: f64) -> Result<Self> {
        Self::new(arm.beam.length, arm.actuator.length, pairs, min_gap)
    }

    /// Number of pairs p (= number of search coordinates).
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// The slack `S = L − p L_p − (p − 1) g` (m): free length to distribute.
    pub fn slack(&self) -> f64 {
        self.slack
    }

    /// The layout of search coordinates `z` (any reals; see the module docs).
    #[track_caller]
    pub fn layout(&self, z: &[f64]) -> Layout {
        assert_eq!(
            z.len(),
            self.pairs,
            "{} coordinates for {} pairs",
            z.len(),
            self.pairs
        );
        let mut u: Vec<f64> = z.iter().map(|&x| fold(x)).collect();
        u.sort_by(f64::total_cmp);
        let pitch = self.patch_length + self.min_gap;
        let last = self.beam_length - self.patch_length;
        let r = self.resolution;
        let starts = u
            .iter()
            .enumerate()
            .map(|(i, &ui)| {
                let mut s = self.slack * ui;
                if r > 0.0 {
                    s = ((s / r).round() * r).min(self.slack);
                }
                (i as f64 * pitch + s).clamp(0.0, last.max(0.0))
            })
            .collect();
        Layout::new(starts)
    }

    /// Search coordinates in `[0, 1]^p` of a feasible layout (the inverse of [`Self::layout`]
    /// on sorted coordinates). Errors (`placement.pairs`) if the layout is not feasible.
    pub fn coordinates(&self, layout: &Layout) -> Result<Vec<f64>> {
        if !self.is_feasible(layout.starts()) {
            return Err(Error::invalid(
                "placement.pairs",
                format!("layout {:?} is not feasible", layout.starts()),
            ));
        }
        let pitch = self.patch_length + self.min_gap;
        Ok(layout
            .starts()
            .iter()
            .enumerate()
            .map(|(i, &a)| {
                if self.slack > 0.0 {
                    ((a - i as f64 * pitch) / self.slack).clamp(0.0, 1.0)
                } else {
                    0.0
                }
            })
            .collect())
    }

    /// The feasibility rule of this space's pairs.
    pub fn rule(&self) -> Feasibility {
        Feasibility::new(self.beam_length, self.patch_length, self.min_gap)
    }

    /// True if `starts` (ascending) is a feasible layout of this space's pairs
    /// ([`Feasibility::contains`], slack 1e-12 L for round-off as [`Layout::validate`]).
    pub fn is_feasible(&self, starts: &[f64]) -> bool {
        starts.len() == self.pairs && self.rule().contains(starts)
    }
}

/// Triangle wave of period 2: `x` reflected into `[0, 1]` (identity on `[0, 1]`).
pub(super) fn fold(x: f64) -> f64 {
    if !x.is_finite() {
        return 0.5;
    }
    let r = x.rem_euclid(2.0);
    if r > 1.0 {
        2.0 - r
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::placement::optimise::engine::unit;
    use rand_xoshiro::rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn reparametrisation_is_feasible_works() {
        // Random z of any size map to feasible layouts; the boundary points are reached.
        let space = PlacementSpace::new(0.5, 0.05, 3, 0.01).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        for _ in 0..10_000 {
            let z: Vec<f64> = (0..3)
                .map(|_| 10.0 * (2.0 * unit(&mut rng) - 1.0))
                .collect();
            let l = space.layout(&z);
            assert!(space.is_feasible(l.starts()), "{z:?} → {:?}", l.starts());
        }
        let l = space.layout(&[0.0, 0.0, 1.0]);
        assert!(l.starts()[0].abs() < 1e-15);
        assert!((l.starts()[1] - 0.06).abs() < 1e-15);
        assert!((l.starts()[2] - 0.45).abs() < 1e-15);
        // Inverse on sorted coordinates.
        let z = space.coordinates(&space.layout(&[0.7, 0.2, 0.4])).unwrap();
        assert!(
            (z[0] - 0.2).abs() < 1e-12 && (z[1] - 0.4).abs() < 1e-12 && (z[2] - 0.7).abs() < 1e-12
        );
        assert!((fold(-0.25) - 0.25).abs() < 1e-15 && (fold(1.25) - 0.75).abs() < 1e-15);
    }

    #[test]
    fn resolution_works() {
        // Offsets on multiples of 1e-4 m; pairs touch or keep ≥ 1e-4 m; always feasible.
        let space = PlacementSpace::new(0.4, 0.04, 2, 0.0)
            .unwrap()
            .with_resolution(1e-4)
            .unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        for _ in 0..10_000 {
            let z: Vec<f64> = (0..2).map(|_| 3.0 * unit(&mut rng) - 1.0).collect();
            let a = space.layout(&z);
            let a = a.starts();
            assert!(space.is_feasible(a));
            for (i, &ai) in a.iter().enumerate() {
                let q = (ai - 0.04 * i as f64) / 1e-4;
                // Round-off of one multiplication and one addition only.
                assert!((q - q.round()).abs() < 1e-9, "{a:?}");
            }
            let gap = a[1] - a[0] - 0.04;
            assert!(gap.abs() < 1e-12 || gap > 1e-4 - 1e-12, "{a:?}");
        }
        assert!((space.layout(&[1e-7, 0.5]).starts()[0]).abs() < 1e-15);
        assert!(space.clone().with_resolution(-1.0).is_err());
    }

    #[test]
    fn placement_space_captures_errors() {
        assert!(PlacementSpace::new(0.5, 0.2, 3, 0.0).is_err());
        assert!(PlacementSpace::new(0.5, 0.05, 0, 0.0).is_err());
        assert!(PlacementSpace::new(0.5, 0.05, 2, -0.1).is_err());
        assert!(PlacementSpace::new(0.5, 0.25, 2, 0.0).is_ok()); // exactly fits: S = 0
    }
}
