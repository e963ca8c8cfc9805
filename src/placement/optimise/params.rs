//! Search method and settings, with their defaults written once.

use crate::{Error, Result};

/// The search method.
#[derive(Clone, Debug)]
pub enum Method {
    /// Nelder–Mead simplex from a random point (per start).
    NelderMead,
    /// Particle swarm (argmin's default weights), population evaluated in parallel.
    ParticleSwarm,
    /// Simulated annealing with exponential cooling and uniform moves shrinking with the
    /// temperature.
    SimulatedAnnealing,
    /// Every ordered feasible combination of these start values (m), then Nelder–Mead from
    /// the best one. Infeasible combinations are skipped without evaluation.
    Grid(Vec<f64>),
}

/// Settings of a search. Build with [`OptimiseParams::new`] and the `with_*` setters.
#[derive(Clone, Debug)]
pub struct OptimiseParams {
    pub(super) method: Method,
    pub(super) starts: usize,
    pub(super) seed: u64,
    pub(super) budget: usize,
    pub(super) parallel: bool,
    pub(super) particles: Option<usize>,
    pub(super) tolerance: f64,
    pub(super) temperature: f64,
    pub(super) polish: f64,
    pub(super) screen: Option<usize>,
}

impl Method {
    /// The default evaluation budget of a search by this method over `pairs` pairs with
    /// `starts` starts: for the grid, its `grid_layouts` plus `100 P` for the refinement;
    /// `60 P` per start for Nelder–Mead; `100 P` per start for particle swarm and
    /// annealing. The one place where the per-method budgets are written.
    pub fn default_budget(&self, pairs: usize, starts: usize, grid_layouts: usize) -> usize {
        match self {
            Method::Grid(_) => grid_layouts + 100 * pairs,
            Method::NelderMead => 60 * pairs * starts,
            Method::ParticleSwarm | Method::SimulatedAnnealing => 100 * pairs * starts,
        }
    }
}

impl OptimiseParams {
    /// Defaults for `method` (see each setter).
    pub fn new(method: Method) -> Self {
        OptimiseParams {
            method,
            starts: 4,
            seed: 0,
            budget: 2000,
            parallel: true,
            particles: None,
            tolerance: 1e-12,
            temperature: 0.1,
            polish: 0.2,
            screen: None,
        }
    }

    /// Random points drawn and evaluated at the beginning of each Nelder–Mead or annealing
    /// start; the run starts from the best of them (0 or 1: from one random point).
    /// Defaults to `min(10 P, budget per start / 4)`: on the multimodal placement
    /// landscapes a local solver from one random point ends in a secondary maximum for a
    /// good share of the starts, a short screen puts it in the main basin.
    pub fn with_screen(mut self, points: usize) -> Self {
        self.screen = Some(points);
        self
    }

    /// Fraction of each particle-swarm / annealing run's budget spent on a final Nelder–Mead
    /// polish from the run's best point (0: none, pure global method; < 1). Both global
    /// methods locate the basin well but converge slowly inside it. Defaults to 0.2.
    pub fn with_polish(mut self, fraction: f64) -> Result<Self> {
        if !(fraction.is_finite() && (0.0..1.0).contains(&fraction)) {
            return Err(Error::invalid("optimise.polish", "must be in [0, 1)"));
        }
        self.polish = fraction;
        Ok(self)
    }

    /// Number of independent starts (≥ 1; the grid method always uses one refinement from
    /// the best grid point). Defaults to 4.
    pub fn with_starts(mut self, starts: usize) -> Result<Self> {
        if starts == 0 {
            return Err(Error::invalid("optimise.starts", "must be ≥ 1"));
        }
        self.starts = starts;
        Ok(self)
    }

    /// Seed of all random choices (starting points, swarm, annealing). Defaults to 0.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Total number of objective evaluations (all starts together; for the grid, grid points
    /// included). Defaults to 2000.
    pub fn with_budget(mut self, budget: usize) -> Result<Self> {
        if budget == 0 {
            return Err(Error::invalid("optimise.budget", "must be ≥ 1"));
        }
        self.budget = budget;
        Ok(self)
    }

    /// Evaluate starts, swarm populations and grid points in parallel (rayon). Results do not
    /// depend on it. Defaults to true.
    pub fn with_parallel(mut self, parallel: bool) -> Self {
        self.parallel = parallel;
        self
    }

    /// Swarm size (≥ 2). Defaults to `max(12, 6 p)`.
    pub fn with_particles(mut self, particles: usize) -> Result<Self> {
        if particles < 2 {
            return Err(Error::invalid("optimise.particles", "must be ≥ 2"));
        }
        self.particles = Some(particles);
        Ok(self)
    }

    /// Nelder–Mead stopping tolerance on the standard deviation of the simplex values,
    /// relative to `|f(z₀)|` (> 0). Defaults to 1e-12.
    pub fn with_tolerance(mut self, tolerance: f64) -> Result<Self> {
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(Error::invalid("optimise.tolerance", "must be > 0"));
        }
        self.tolerance = tolerance;
        Ok(self)
    }

    /// Initial annealing temperature relative to `|f(z₀)|` (> 0); it cools exponentially to
    /// 1e-4 of that over the run's budget. Defaults to 0.1.
    pub fn with_temperature(mut self, temperature: f64) -> Result<Self> {
        if !(temperature.is_finite() && temperature > 0.0) {
            return Err(Error::invalid("optimise.temperature", "must be > 0"));
        }
        self.temperature = temperature;
        Ok(self)
    }

    /// The method.
    pub fn method(&self) -> &Method {
        &self.method
    }
}
