//! Command-line overrides of study keys.

use super::StudyFile;
use crate::error::Param;
use crate::model::{Boundary, FeedbackKind};

/// Command-line values that override study keys (applied by [`StudyFile::apply`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--placement a1,a2,…` → `placement.pairs` (m).
    pub placement: Option<Vec<f64>>,
    /// `--elements N` → `mesh.elements`.
    pub elements: Option<usize>,
    /// `--boundary clamped|hub` → `mesh.boundary`.
    pub boundary: Option<Boundary>,
    /// `--modes N` → `modes.count` (as the key: `modes.plant` follows unless set).
    pub modes: Option<usize>,
    /// `--feedback state|output` → `control.feedback`.
    pub feedback: Option<FeedbackKind>,
}

impl StudyFile {
    /// Applies command-line overrides (they win over the file, and count as set keys).
    /// Validation in [`StudyFile::resolve`] then checks them like file values, naming the
    /// flag. `--modes N` sets `modes.count` exactly as the key does: `modes.plant` follows
    /// it unless the study sets `modes.plant`.
    pub fn apply(&mut self, o: &Overrides) {
        if let Some(p) = &o.placement {
            self.placement.pairs = Some(p.clone());
            self.set_by(Param::Placement);
        }
        if let Some(n) = o.elements {
            self.mesh.elements = n;
            self.set_by(Param::Elements);
        }
        if let Some(b) = o.boundary {
            self.mesh.boundary = b;
            self.set_by(Param::Boundary);
        }
        if let Some(n) = o.modes {
            self.modes.count = n;
            self.set_by(Param::Modes);
        }
        if let Some(f) = o.feedback {
            self.control.feedback = f;
            self.set_by(Param::Feedback);
        }
    }

    /// Records that the command-line flag of `param` set its study key: errors on that key
    /// name the flag (both from [`crate::config::PARAMS`]). For command-specific flags
    /// that write into the raw study.
    ///
    /// Panics if `param` has no study key (a programming error: such a flag writes nothing
    /// into the study).
    pub fn set_by(&mut self, param: Param) {
        let name = crate::config::params::param_name(param);
        let key = name
            .key
            .unwrap_or_else(|| panic!("parameter {param:?} has no study key"));
        self.overridden.retain(|(k, _)| *k != key);
        self.overridden.push((key, name.flag));
    }
}
