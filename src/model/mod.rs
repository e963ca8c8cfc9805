//! Physical data of the arm: beam, hub, tip mass, PZT actuator pairs and their layout.
//!
//! All quantities are SI. Positions are measured along the beam from its root (x = 0 at
//! the hub's rim) to the tip (x = L).
//!
//! Section properties (docs/model.md#sections): the bare beam has `EI_b = E_b b_b h_b³/12` and
//! `m_b = ρ_b b_b h_b`; over a pair's span
//! `EI = EI_b + 2 E_p (b_p h_p³/12 + b_p h_p d²)` with `d = (h_b + h_p)/2`, and
//! `m = m_b + 2 ρ_p b_p h_p`.

use crate::error::{Error, Result};

mod limits;
mod rig;
mod settings;
pub use limits::Limits;
pub use rig::*;
pub use settings::*;

/// The flexible beam (a thin strip bending in the plane of motion).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beam {
    /// Length L (m).
    pub length: f64,
    /// Width b_b (m).
    pub width: f64,
    /// Thickness h_b (m); bending is about the width axis.
    pub thickness: f64,
    /// Density ρ_b (kg/m³).
    pub density: f64,
    /// Young's modulus E_b (Pa).
    pub youngs_modulus: f64,
}

/// The motor hub at the beam's root.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hub {
    /// Hub inertia J_h (kg m²).
    pub inertia: f64,
    /// Hub radius r (m): the beam's root sits at distance r from the axis.
    pub radius: f64,
}

/// The payload at the beam's tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tip {
    /// Point mass m_L (kg) on the deflection at x = L.
    pub mass: f64,
    /// Rotary inertia J_L (kg m²) on the slope at x = L.
    pub rotary_inertia: f64,
}

/// How the pair's bending moment per volt κ is computed.
///
/// The built-in default is [`KappaModel::BlockForce`]: a 3-D solid model of the reference
/// arm with the patches' free strain applied (thermal analogy, `d31 = d32`, perfect bond,
/// converged mesh) bends inside the pair span with curvature 1.278e-4 1/(m V), 1.001 times
/// `κ_block/EI_c`; the `paper` κ of the reference formulation is about half of that
/// (2.52e-4 against 5.50e-4 N m/V on the reference arm). The published method pins
/// `"paper"` in its study file.
///
/// The 3-D model's tip deflection per volt is 0.92 (root pair) and 0.85 (elsewhere) times
/// the block-force figure: each free patch end loses about 3 mm of actuated length to the
/// load transfer between patch and beam. The correction — the moment acting on the
/// *active* span ([`Arm::active_span`] with [`Actuator::end_loss`], e.g.
/// [`Actuator::reference_end_loss`]) — is set per study (`actuator.end_loss`); the
/// built-in default is δ = 0 (geometric span).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum KappaModel {
    /// The reference formulation's κ (the published method).
    Paper,
    /// Perfect bonding, free strain `d31 U / h_p`: `κ = E_p b_p |d31| (h_b + h_p)` (default).
    #[default]
    BlockForce,
    /// κ given directly (N m/V), acting at the geometric span ends.
    Value(f64),
}

/// Actuated length lost at each free patch end, per unit patch thickness: `δ = 3.75 h_p`.
///
/// With a perfect bond there is no adhesive length scale, so the load-transfer (shear-lag)
/// zone at a free patch end scales with the thicknesses. The factor is the 3-D solid
/// model's figure for the reference arm: its tip deflection per volt is 0.85 times the
/// block-force value for a pair away from the root, i.e. `(L_p − 2δ)/L_p = 0.85`, `δ = 3 mm`
/// for `L_p = 40 mm`, `h_p = 0.8 mm`. It is calibrated at the reference's ratios
/// `h_b/h_p ≈ 3.4`, `E_p/E_b ≈ 2.3`; far from them it is an estimate.
pub const END_LOSS_PER_THICKNESS: f64 = 3.75;

/// One PZT patch of a pair (both patches of a pair are identical), and its drive limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    /// Patch length L_p (m).
    pub length: f64,
    /// Patch width b_p (m).
    pub width: f64,
    /// Patch thickness h_p (m).
    pub thickness: f64,
    /// Patch density ρ_p (kg/m³).
    pub density: f64,
    /// Patch Young's modulus E_p (Pa).
    pub youngs_modulus: f64,
    /// Piezoelectric constant d31 (m/V); negative for PZT.
    pub d31: f64,
    /// Voltage limit |U| ≤ U_max (V).
    pub max_voltage: f64,
    /// Model of κ.
    pub kappa_model: KappaModel,
    /// Actuated length δ (m) lost at each free patch end: the pair moment acts on
    /// [`Arm::active_span`]`(a, δ)` in the reduced model. 0 = the geometric span (default);
    /// [`Actuator::reference_end_loss`] is the 3-D solid model's figure.
    pub end_loss: f64,
}

impl Actuator {
    /// The end loss δ (m) the 3-D solid model supports for [`KappaModel::BlockForce`]:
    /// [`END_LOSS_PER_THICKNESS`]` · h_p` (3 mm on the reference arm); 0 for `Paper` (the
    /// published method) and `Value` (a κ given directly acts on the geometric span).
    ///
    /// Not applied by default: set [`Actuator::end_loss`] to it (study key
    /// `actuator.end_loss`).
    pub fn reference_end_loss(&self) -> f64 {
        match self.kappa_model {
            KappaModel::BlockForce => END_LOSS_PER_THICKNESS * self.thickness,
            KappaModel::Paper | KappaModel::Value(_) => 0.0,
        }
    }
}

/// Bending stiffness and mass per length of a uniform piece of the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Bending stiffness EI (N m²).
    pub ei: f64,
    /// Mass per unit length m (kg/m).
    pub m: f64,
}

/// The whole mechanical system: beam, hub, tip mass and the actuator type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    /// The beam.
    pub beam: Beam,
    /// The hub.
    pub hub: Hub,
    /// The tip mass.
    pub tip: Tip,
    /// The PZT patch type used for every pair.
    pub actuator: Actuator,
}

impl Arm {
    /// The reference arm of the reference experiment, with the built-in default κ model
    /// ([`KappaModel::BlockForce`]; the `paper` study pins [`KappaModel::Paper`]).
    pub fn reference() -> Self {
        Arm {
            beam: Beam {
                length: 0.400,
                width: 0.035,
                thickness: 0.0027,
                density: 2030.0,
                youngs_modulus: 25.24e9,
            },
            hub: Hub {
                inertia: 2.5e-4,
                radius: 0.0175,
            },
            tip: Tip {
                mass: 0.03,
                rotary_inertia: 0.0,
            },
            actuator: Actuator {
                length: 0.04,
                width: 0.01,
                thickness: 0.0008,
                density: 7650.0,
                youngs_modulus: 57.3e9,
                d31: -2.74e-10,
                max_voltage: 200.0,
                kappa_model: KappaModel::default(),
                end_loss: 0.0,
            },
        }
    }

    /// Section of the bare beam: `EI_b = E_b b_b h_b³/12`, `m_b = ρ_b b_b h_b`.
    pub fn bare_section(&self) -> Section {
        let b = &self.beam;
        Section {
            ei: b.youngs_modulus * b.width * b.thickness.powi(3) / 12.0,
            m: b.density * b.width * b.thickness,
        }
    }

    /// Section over a pair's span (beam plus two patches, parallel-axis theorem).
    pub fn patched_section(&self) -> Section {
        let bare = self.bare_section();
        let p = &self.actuator;
        let d = 0.5 * (self.beam.thickness + p.thickness);
        let i_p = p.width * p.thickness.powi(3) / 12.0 + p.width * p.thickness * d * d;
        Section {
            ei: bare.ei + 2.0 * p.youngs_modulus * i_p,
            m: bare.m + 2.0 * p.density * p.width * p.thickness,
        }
    }

    /// Bending moment per volt κ (N m/V) of one pair, by the actuator's [`KappaModel`].
    pub fn kappa(&self) -> f64 {
        let (eb, hb, bb) = (
            self.beam.youngs_modulus,
            self.beam.thickness,
            self.beam.width,
        );
        let p = &self.actuator;
        let (ep, hp, bp, d31) = (p.youngs_modulus, p.thickness, p.width, p.d31.abs());
        match p.kappa_model {
            KappaModel::Paper => {
                (eb * hb.powi(3) * bb + 2.0 * ep * hp.powi(3) * bp)
                    * ep
                    * (hb * hp + hp * hp)
                    * (d31 / hp)
                    / (eb * hb.powi(3)
                        + ep * (6.0 * hb * hb * hp + 12.0 * hb * hp * hp + 8.0 * hp.powi(3)))
            }
            KappaModel::BlockForce => ep * bp * d31 * (hb + hp),
            KappaModel::Value(k) => k,
        }
    }

    /// Active span `[x_0, x_1]` (m) of the pair starting at `a` with end loss `delta` (m):
    /// the span the pair moment `κ U` acts on, `[a + δ_0, a + L_p − δ]` with
    /// `δ_0 = 0` for a pair at the root (`a ≤ 1e-12 L`: its root end is held by the
    /// clamp, not free), else `δ_0 = δ`. So `L_eff = L_p − n_free δ`, `n_free` = 1 at the
    /// root, 2 elsewhere. A clamped-root static solve gives the tip deflection per volt
    /// `κ/EI_c · L_eff · (L − (x_0 + x_1)/2)`.
    pub fn active_span(&self, a: f64, delta: f64) -> (f64, f64) {
        let lp = self.actuator.length;
        let root = a <= 1e-12 * self.beam.length;
        let x0 = if root { a } else { a + delta };
        (x0, a + lp - delta)
    }

    /// Total mass of the bare beam (kg), `m_b L`.
    pub fn beam_mass(&self) -> f64 {
        self.bare_section().m * self.beam.length
    }
}

/// Boundary condition at the root (docs/model.md#boundary-conditions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Boundary {
    /// w(0) = w'(0) = 0: the hub is held.
    Clamped,
    /// The hub turns freely; the hub angle θ is a degree of freedom.
    Hub,
}

impl std::fmt::Display for Boundary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Boundary::Clamped => "clamped",
            Boundary::Hub => "hub",
        })
    }
}

/// Starts `a_1 < a_2 < …` (m) of the PZT pairs; pair i covers `[a_i, a_i + L_p]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Layout {
    starts: Vec<f64>,
}

impl Layout {
    /// A layout from pair starts (m), sorted ascending. Use [`Layout::validate`] to check it
    /// against an arm.
    pub fn new(mut starts: Vec<f64>) -> Self {
        starts.sort_by(f64::total_cmp);
        Layout { starts }
    }

    /// Replaces the pair starts (m) in place, sorted ascending, reusing the allocation
    /// (for hot loops that evaluate many layouts).
    pub fn set_starts(&mut self, starts: &[f64]) {
        self.starts.clear();
        self.starts.extend_from_slice(starts);
        self.starts.sort_by(f64::total_cmp);
    }

    /// The bare beam (no pairs).
    pub fn bare() -> Self {
        Layout { starts: Vec::new() }
    }

    /// Pair starts a_i (m), ascending.
    pub fn starts(&self) -> &[f64] {
        &self.starts
    }

    /// Number of pairs.
    pub fn pairs(&self) -> usize {
        self.starts.len()
    }

    /// Spans `[a_i, a_i + L_p]` of the pairs (m).
    pub fn spans(&self, patch_length: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.starts.iter().map(move |&a| (a, a + patch_length))
    }

    /// Checks that every pair lies on the beam (`0 ≤ a_i ≤ L − L_p`, with a relative slack
    /// of 1e-12 L for grid round-off) and that neighbouring pairs keep `min_gap` (m).
    ///
    /// Errors name the key `placement.pairs`.
    pub fn validate(&self, arm: &Arm, min_gap: f64) -> Result<()> {
        let l = arm.beam.length;
        let lp = arm.actuator.length;
        let slack = 1e-12 * l;
        for (i, &a) in self.starts.iter().enumerate() {
            if !a.is_finite() {
                return Err(Error::invalid(
                    "placement.pairs",
                    format!("pair {} start {a} is not a finite number", i + 1),
                ));
            }
            if a < -slack || a + lp > l + slack {
                return Err(Error::invalid(
                    "placement.pairs",
                    format!(
                        "pair {} at {a} m does not fit on the beam: a pair spans [a, a + {lp}] and must lie within [0, {l}] m",
                        i + 1
                    ),
                ));
            }
        }
        for (i, w) in self.starts.windows(2).enumerate() {
            if w[1] < w[0] + lp + min_gap - slack {
                return Err(Error::invalid(
                    "placement.pairs",
                    format!(
                        "pairs {} (at {} m) and {} (at {} m) overlap: starts must differ by at least the patch length {lp} m plus min_gap {min_gap} m",
                        i + 1,
                        w[0],
                        i + 2,
                        w[1]
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patched_section_works() {
        let arm = Arm::reference();
        let bare = arm.bare_section();
        let p = arm.patched_section();
        // EI_b = 25.24e9 * 0.035 * 0.0027^3 / 12
        assert!((bare.ei - 25.24e9 * 0.035 * 0.0027f64.powi(3) / 12.0).abs() < 1e-12 * bare.ei);
        assert!(p.ei > bare.ei && p.m > bare.m);
        let d: f64 = (0.0027 + 0.0008) / 2.0;
        let extra = 2.0 * 57.3e9 * (0.01 * 0.0008f64.powi(3) / 12.0 + 0.01 * 0.0008 * d * d);
        assert!((p.ei - bare.ei - extra).abs() < 1e-12 * p.ei);
    }

    #[test]
    fn layout_validate_captures_errors() {
        let arm = Arm::reference();
        assert!(Layout::new(vec![0.0, 0.255]).validate(&arm, 0.0).is_ok());
        assert!(Layout::new(vec![0.0, 0.03]).validate(&arm, 0.0).is_err());
        assert!(Layout::new(vec![0.37]).validate(&arm, 0.0).is_err());
        assert!(Layout::new(vec![-0.01]).validate(&arm, 0.0).is_err());
        assert!(Layout::new(vec![f64::NAN]).validate(&arm, 0.0).is_err());
        assert!(Layout::new(vec![0.36]).validate(&arm, 0.0).is_ok());
    }
}
