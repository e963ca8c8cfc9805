//! Placement: layout grids, criteria, sweeps and optimisers (SPEC §7).
