//! The checked study written back as TOML, and warnings about a study run not quite as written.

use super::StudyFile;
use crate::model::{Layout, Study};

/// Warnings about a checked study that is valid but not run quite as written: the mesh of
/// the study's layout cannot have exactly `mesh.elements` elements when the pairs' edges
/// need more nodes (each segment between edges gets at least one element) or when the
/// per-segment rounding adds or drops one. Empty when the mesh is as asked.
pub fn mesh_warnings(study: &Study) -> Vec<String> {
    let asked = study.mesh.elements;
    let Ok(mesh) = crate::fe::Mesh::build(&study.arm, &study.layout, asked) else {
        return Vec::new();
    };
    let used = mesh.elements();
    if used == asked {
        return Vec::new();
    }
    let segments = study.layout.pairs() * 2 + 1;
    let why = if used > asked {
        format!(
            "the pairs' edges split the beam into up to {segments} segments and each segment needs at least one element"
        )
    } else {
        "each segment between the pairs' edges gets a whole number of elements (rounded)"
            .to_string()
    };
    let bare = crate::fe::Mesh::build(&study.arm, &Layout::bare(), asked)
        .map(|m| m.elements())
        .unwrap_or(asked);
    vec![format!(
        "mesh.elements = {asked} asked, but the mesh with the pairs has {used} elements ({why}); the bare beam it is compared with has {bare}. Set mesh.elements ≥ {used} for meshes of a similar size"
    )]
}

/// The checked study as TOML (the content of `study.resolved.toml`): every key, with the
/// values actually used. [`parse_study`](super::parse_study) + [`StudyFile::into_study`] of this text give
/// `study` back exactly (floats are written in shortest round-trip form).
pub fn study_to_toml(study: &Study) -> String {
    let body = toml::to_string(&StudyFile::from(study))
        // A checked study holds only finite numbers, strings and arrays: always serialisable.
        .expect("a checked study serialises to TOML");
    format!(
        "# Resolved study: reference defaults < study file < command-line flags.\n\
         # Written by sfm-place {}; use it as --study to repeat the run.\n\n{body}",
        env!("CARGO_PKG_VERSION")
    )
}
