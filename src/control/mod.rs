//! Riccati equations, LQR, fuzzy switching gain, sliding-mode and composite controllers (SPEC §5).
