//! Mesh of the beam: nodes at the root, the tip and every patch end.

use crate::error::{Error, Result};
use crate::model::{Arm, Layout, Section};

/// Largest accepted target element count.
///
/// The modal solver applies `K⁻¹` by the flexibility sweeps (no assembled or factored K),
/// so its lowest eigenvalues do not degrade like `ε κ(K) ∝ ε N⁴` as the mesh is refined.
/// With the reference arm, pairs at 0 and 0.255 m, the four lowest frequencies agreed with
/// the exact stepped-beam solution to 3e-12 (clamped and hub) at 2000 elements, 1.2e-11
/// at 5000 and 2.6e-11 (hub) at 10000; the bare clamped beam to 6.5e-10 at 20000. (The
/// earlier banded LDLᵀ of K − σM had 3e-8 at 2000 hub elements and 63 % at 20000.) The cap
/// bounds memory and time (about 2 µs per element and candidate) of a valid but extreme
/// input; the discretisation error at 1000 elements (≈ 1e-15 on f₁) is already far below
/// rounding.
pub const MAX_ELEMENTS: usize = 10_000;

/// A 1-D mesh of `[0, L]`: `nodes.len() = elements + 1` positions (m), ascending, and per
/// element its [`Section`] and whether it lies under a PZT pair.
///
/// Construction ([`Mesh::build`]): the break points `0`, `L` and every patch end `a_i`,
/// `a_i + L_p` (merged when closer than `1e-9 L`) split the beam into uniform segments; a
/// segment of length `s` gets `max(1, round(s/h))` equal elements, `h = L/target`. So each
/// element is bare or fully patched; in a segment with `s ≥ h/2` every element has a length
/// in `[h/2, 1.5 h)`, and a shorter segment is a single element, so an element is shorter
/// than `h/5` only where two break points (patch ends, root, tip) are closer than that. The
/// element count is the target up to the rounding in each segment (exactly the target for
/// the bare beam).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    /// Node positions x (m), `nodes[0] = 0`, last = L.
    pub nodes: Vec<f64>,
    /// Section of each element.
    pub sections: Vec<Section>,
    /// True where the element lies under a pair.
    pub patched: Vec<bool>,
}

impl Mesh {
    /// Builds the mesh for `arm` with the pairs of `layout`, aiming at `target_elements`.
    ///
    /// Errors: `target_elements` not in `1..=`[`MAX_ELEMENTS`], or a layout that does not
    /// fit on the beam.
    pub fn build(arm: &Arm, layout: &Layout, target_elements: usize) -> Result<Mesh> {
        let mut mesh = Mesh::default();
        let mut scratch = Vec::new();
        mesh.rebuild(arm, layout, target_elements, &mut scratch)?;
        Ok(mesh)
    }

    /// Number of elements.
    pub fn elements(&self) -> usize {
        self.sections.len()
    }

    /// Beam length L (m).
    pub fn length(&self) -> f64 {
        *self.nodes.last().expect("mesh has nodes")
    }

    /// Index of the element containing `x`: the right element at an interior node, the
    /// last element at `x = L`. `x` outside `[0, L]` is clamped.
    pub fn element_at(&self, x: f64) -> usize {
        let n = self.elements();
        // partition_point: first node index with nodes[i] > x.
        let i = self.nodes.partition_point(|&xn| xn <= x);
        i.clamp(1, n) - 1
    }

    /// Rebuilds in place, reusing capacity (no allocation once warm).
    pub(crate) fn rebuild(
        &mut self,
        arm: &Arm,
        layout: &Layout,
        target: usize,
        breaks: &mut Vec<f64>,
    ) -> Result<()> {
        if !(1..=MAX_ELEMENTS).contains(&target) {
            return Err(Error::invalid(
                "mesh.elements",
                format!("the element count must be between 1 and {MAX_ELEMENTS} (got {target})"),
            ));
        }
        layout.validate(arm, 0.0)?;
        let l = arm.beam.length;
        let lp = arm.actuator.length;
        let merge = 1e-9 * l;
        breaks.clear();
        breaks.push(0.0);
        breaks.push(l);
        for (a, b) in layout.spans(lp) {
            breaks.push(a.clamp(0.0, l));
            breaks.push(b.clamp(0.0, l));
        }
        breaks.sort_unstable_by(f64::total_cmp);
        // Merge near-duplicates, keeping the exact 0 and L.
        let mut k = 0;
        for i in 1..breaks.len() {
            if breaks[i] - breaks[k] > merge {
                k += 1;
                breaks[k] = breaks[i];
            } else if (breaks[i] - l).abs() <= merge {
                breaks[k] = l;
            }
        }
        breaks.truncate(k + 1);
        if breaks.len() < 2 {
            breaks.push(l);
        }
        let h = l / target as f64;
        let bare = arm.bare_section();
        let patched = arm.patched_section();
        self.nodes.clear();
        self.sections.clear();
        self.patched.clear();
        self.nodes.push(0.0);
        for w in breaks.windows(2) {
            let (x0, x1) = (w[0], w[1]);
            let mid = 0.5 * (x0 + x1);
            let under = layout.starts().iter().any(|&a| mid > a && mid < a + lp);
            let count = ((x1 - x0) / h).round().max(1.0) as usize;
            for j in 1..=count {
                let x = if j == count {
                    x1
                } else {
                    x0 + (x1 - x0) * j as f64 / count as f64
                };
                self.nodes.push(x);
                self.sections.push(if under { patched } else { bare });
                self.patched.push(under);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_build_works() {
        let arm = Arm::reference();
        let mesh = Mesh::build(&arm, &Layout::new(vec![0.0, 0.255]), 100).unwrap();
        let h = 0.4 / 100.0;
        assert_eq!(mesh.elements(), 100);
        assert_eq!(mesh.nodes.len(), 101);
        for x in [0.0, 0.04, 0.255, 0.295, 0.4] {
            assert!(mesh.nodes.iter().any(|&n| (n - x).abs() < 1e-15));
        }
        for (e, w) in mesh.nodes.windows(2).enumerate() {
            assert!(w[1] - w[0] > h / 5.0);
            let mid = 0.5 * (w[0] + w[1]);
            let under = mid < 0.04 || (mid > 0.255 && mid < 0.295);
            assert_eq!(mesh.patched[e], under);
        }
        assert_eq!(mesh.element_at(0.0), 0);
        assert_eq!(mesh.element_at(0.4), 99);
        assert_eq!(mesh.element_at(mesh.nodes[5]), 5);
    }

    #[test]
    fn mesh_build_captures_errors() {
        let arm = Arm::reference();
        assert!(Mesh::build(&arm, &Layout::bare(), 0).is_err());
        // An absurd count is an error, not an attempt to allocate it.
        assert!(Mesh::build(&arm, &Layout::bare(), 1_000_000_000).is_err());
        assert!(Mesh::build(&arm, &Layout::bare(), MAX_ELEMENTS).is_ok());
        assert!(Mesh::build(&arm, &Layout::new(vec![0.39]), 10).is_err());
    }
}
