//! Sampled-data closed-loop simulation, trajectories and metrics (SPEC §6).
