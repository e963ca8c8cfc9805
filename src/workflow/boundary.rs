//! The note a closed-loop command gives when the study sets the hub boundary.

use crate::model::{Boundary, Study};

/// The note for a closed-loop command when the study sets `mesh.boundary = "hub"`, `None`
/// for the clamped boundary.
///
/// The closed-loop model does not read `mesh.boundary`: its assumed modes are always the
/// clamped-root modes of the patched beam, and the hub angle θ is its own coordinate with
/// the hub inertia in `J_0` and the coupling `m_θq`, so the free hub is already in the
/// dynamics. Linearised at rest without control, the model's nonzero frequencies are the
/// free-hub (`"hub"` boundary) frequencies of the frequency model, up to the truncation of
/// the clamped-mode basis (see `tests/hub_boundary.rs`). The boundary key chooses only the
/// frequencies of the frequency criteria and of `modes`; a closed-loop run with `"hub"` is
/// the same run as with `"clamped"`.
pub fn boundary_note(study: &Study) -> Option<String> {
    (study.mesh.boundary == Boundary::Hub).then(|| {
        "mesh.boundary = \"hub\" does not change the closed-loop run: the rigid–flexible \
         model always has the hub angle as a coordinate (clamped assumed modes plus the free \
         hub), so its free-hub frequencies already are the \"hub\" ones; the key sets the \
         boundary of the frequency criteria only"
            .to_string()
    })
}
