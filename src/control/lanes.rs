//! Values of several candidates side by side: [`Lane`] holds one `f64` per lane and does
//! `f64` arithmetic lane by lane, so that an expression on lanes performs, in every lane,
//! exactly the operations the same expression performs on `f64` (and the compiler maps
//! each to one vector instruction). [`LawValue`] is what the control laws need of their
//! number type, so that one law serves a single run (`f64`) and a lockstep run (`Lane`).

// Lane loops: index in parallel over the lanes.
#![allow(clippy::needless_range_loop)]

use super::fuzzy::fuzzy_gain;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// Candidates in one [`Lane`].
pub const LANES: usize = 4;

/// One value per lane.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Lane(pub [f64; LANES]);

impl Lane {
    /// The value `v` in every lane.
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Lane([v; LANES])
    }

    /// `f` lane by lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = f(self.0[l]);
        }
        Lane(r)
    }

    /// `f` lane by lane on two values.
    #[inline(always)]
    pub fn zip(self, o: Lane, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = f(self.0[l], o.0[l]);
        }
        Lane(r)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Lane {
            type Output = Lane;
            #[inline(always)]
            fn $f(self, o: Lane) -> Lane {
                let mut r = [0.0; LANES];
                for l in 0..LANES {
                    r[l] = self.0[l] $op o.0[l];
                }
                Lane(r)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for Lane {
    type Output = Lane;
    #[inline(always)]
    fn neg(self) -> Lane {
        self.map(|v| -v)
    }
}

impl AddAssign for Lane {
    #[inline(always)]
    fn add_assign(&mut self, o: Lane) {
        *self = *self + o;
    }
}

impl SubAssign for Lane {
    #[inline(always)]
    fn sub_assign(&mut self, o: Lane) {
        *self = *self - o;
    }
}

/// The number type of the control laws: `f64`, or [`Lane`] (the same operations lane by
/// lane).
pub trait LawValue:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
{
    /// The value `v` (in every lane).
    fn splat(v: f64) -> Self;
    /// The fuzzy switching gain Ψ(S, DS) ([`fuzzy_gain`]).
    fn fuzzy(s: Self, ds: Self) -> Self;
    /// The switching function of the sliding variable `s`: `sat(s/φ)` for a boundary
    /// layer `φ > 0`, `sgn(s)` (with `sgn(0) = 0`) for `φ = 0`.
    fn switching(s: Self, layer: f64) -> Self;
}

/// `sat(s/φ)`, or `sgn(s)` for `φ = 0` (see [`LawValue::switching`]).
#[inline(always)]
fn switching(s: f64, layer: f64) -> f64 {
    if layer > 0.0 {
        (s / layer).clamp(-1.0, 1.0)
    } else if s > 0.0 {
        1.0
    } else if s < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl LawValue for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn fuzzy(s: f64, ds: f64) -> f64 {
        fuzzy_gain(s, ds)
    }
    #[inline(always)]
    fn switching(s: f64, layer: f64) -> f64 {
        switching(s, layer)
    }
}

impl LawValue for Lane {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lane::splat(v)
    }
    #[inline(always)]
    fn fuzzy(s: Lane, ds: Lane) -> Lane {
        s.zip(ds, fuzzy_gain)
    }
    #[inline(always)]
    fn switching(s: Lane, layer: f64) -> Lane {
        s.map(|v| switching(v, layer))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_arithmetic_is_f64_lane_by_lane_works() {
        // Values whose operations round (and a signed zero, an infinity): each lane of a
        // lane expression has the bits of the f64 expression.
        let a = Lane([0.1, -3.7e-9, 1e300, -0.0]);
        let b = Lane([0.7, 2.5e-7, 1e10, 3.0]);
        let c = Lane([1.0 / 3.0, -1e-20, -1e300, f64::INFINITY]);
        let lane = (a + b * c - a / b).neg();
        for l in 0..LANES {
            let (x, y, z) = (a.0[l], b.0[l], c.0[l]);
            let scalar = -(x + y * z - x / y);
            assert_eq!(lane.0[l].to_bits(), scalar.to_bits(), "lane {l}");
        }
        for layer in [0.0, 0.05] {
            let s = Lane([0.01, -0.2, 0.0, 1e-3]);
            let sw = Lane::switching(s, layer);
            for l in 0..LANES {
                assert_eq!(sw.0[l].to_bits(), f64::switching(s.0[l], layer).to_bits());
            }
        }
    }
}
