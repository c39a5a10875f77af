//! What an optimiser minimises.

use super::Gene;

/// A single-objective problem: minimise `objective` over the genes' domain.
pub trait Problem: Sync {
    fn genes(&self) -> &[Gene];
    /// The value to minimise. A failed or diverging evaluation returns `f64::INFINITY` (or NaN);
    /// it is ranked worst and never poisons the population.
    fn objective(&self, x: &[f64]) -> f64;
}

/// A problem with several objectives, all minimised (MOGA).
pub trait MultiProblem: Sync {
    fn genes(&self) -> &[Gene];
    fn objective_count(&self) -> usize;
    /// One value per objective; non-finite values mark a failed evaluation.
    fn objectives(&self, x: &[f64]) -> Vec<f64>;
}

/// `objective(x)` with a panic turned into `+∞` (ranked worst).
pub fn evaluate(problem: &dyn Problem, x: &[f64]) -> f64 {
    let v = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| problem.objective(x)))
        .unwrap_or(f64::INFINITY);
    if v.is_nan() { f64::INFINITY } else { v }
}

/// `objectives(x)` with a panic, NaN or wrong length turned into all `+∞`.
pub fn evaluate_multi(problem: &dyn MultiProblem, x: &[f64]) -> Vec<f64> {
    let m = problem.objective_count();
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| problem.objectives(x))) {
        Ok(v) if v.len() == m => v
            .into_iter()
            .map(|f| if f.is_nan() { f64::INFINITY } else { f })
            .collect(),
        _ => vec![f64::INFINITY; m],
    }
}
