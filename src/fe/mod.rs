//! Euler–Bernoulli beam finite elements with PZT pair sections, modal solution (SPEC §2).
