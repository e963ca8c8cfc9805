//! The argmin adapters: the objective of one run as an argmin problem (cost, annealing
//! moves), with the run's budget enforced per evaluation.

use std::sync::Mutex;

use argmin::core::{CostFunction, SyncAlias};
use argmin::solver::simulatedannealing::Anneal;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

use super::engine::{unit, Eval, Evaluation};
use super::space::{fold, PlacementSpace};
use crate::model::Layout;
use crate::Result;

/// The budget of a run is spent (stops the argmin executor).
#[derive(Debug)]
pub(super) struct BudgetSpent;

impl std::fmt::Display for BudgetSpent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("evaluation budget spent")
    }
}

impl std::error::Error for BudgetSpent {}

/// The argmin problem of one run: maps coordinates to layouts, records every evaluation.
pub(super) struct RunProblem<'a, F> {
    pub(super) space: &'a PlacementSpace,
    pub(super) ev: &'a Eval<'a, F>,
    pub(super) budget: usize,
    pub(super) parallel: bool,
    /// Objective divisor `|f(z₀)|` (1 if that is 0 or not finite).
    pub(super) scale: f64,
    pub(super) record: &'a Mutex<Vec<Evaluation>>,
    /// Initial annealing temperature (relative).
    pub(super) t0: f64,
    /// Move generator of the annealing (sequential solver: one lock per move).
    pub(super) rng: Mutex<Xoshiro256PlusPlus>,
}

impl<F> RunProblem<'_, F>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    fn remaining(&self) -> usize {
        self.budget
            .saturating_sub(self.record.lock().expect("history lock").len())
    }
}

impl<F> CostFunction for RunProblem<'_, F>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, z: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        if self.remaining() == 0 {
            return Err(argmin::core::Error::new(BudgetSpent));
        }
        let e = self.ev.evaluate(&self.space.layout(z));
        let v = e.value / self.scale;
        self.record.lock().expect("history lock").push(e);
        Ok(v)
    }

    fn bulk_cost<P>(&self, params: &[P]) -> std::result::Result<Vec<f64>, argmin::core::Error>
    where
        P: std::borrow::Borrow<Vec<f64>> + SyncAlias,
        f64: argmin::core::SendAlias,
        Self: SyncAlias,
    {
        let k = self.remaining().min(params.len());
        let layouts: Vec<Layout> = params[..k]
            .iter()
            .map(|z| self.space.layout(z.borrow()))
            .collect();
        let ev = self.ev;
        let evals: Vec<Evaluation> = if self.parallel {
            layouts.par_iter().map(|l| ev.evaluate(l)).collect()
        } else {
            layouts.iter().map(|l| ev.evaluate(l)).collect()
        };
        let values = evals.iter().map(|e| e.value / self.scale).collect();
        self.record.lock().expect("history lock").extend(evals);
        if k < params.len() {
            return Err(argmin::core::Error::new(BudgetSpent));
        }
        Ok(values)
    }
}

impl<F> Anneal for RunProblem<'_, F>
where
    F: Fn(&Layout) -> Result<f64> + Sync,
{
    type Param = Vec<f64>;
    type Output = Vec<f64>;
    type Float = f64;

    /// Uniform move of half-width `0.25 · T/T₀` (at least 1e-7) in every coordinate, folded
    /// back into `[0, 1]`; `extent` is the current temperature T.
    fn anneal(
        &self,
        z: &Vec<f64>,
        extent: f64,
    ) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        let mut rng = self.rng.lock().expect("rng lock");
        let width = (0.25 * extent / self.t0).max(1e-7);
        Ok(z.iter()
            .map(|&x| fold(x + width * (2.0 * unit(&mut rng) - 1.0)))
            .collect())
    }
}
