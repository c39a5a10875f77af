//! What an optimiser minimises.

use rayon::prelude::*;

use super::Gene;

/// A single-objective problem: minimise `objective` over the genes' domain.
pub trait Problem: Sync {
    fn genes(&self) -> &[Gene];
    /// The value to minimise. A failed or diverging evaluation returns `f64::INFINITY` (or NaN);
    /// it is ranked worst and never poisons the population.
    fn objective(&self, x: &[f64]) -> f64;
    /// The objectives of a whole generation, in order: by default each candidate on its own,
    /// in parallel. Problems that share work across candidates (several legs in one physics
    /// world) override it; the values must not depend on how `xs` is split.
    fn objectives(&self, xs: &[Vec<f64>]) -> Vec<f64> {
        xs.par_iter().map(|x| self.objective(x)).collect()
    }
}

/// A problem with several objectives, all minimised (MOGA).
pub trait MultiProblem: Sync {
    fn genes(&self) -> &[Gene];
    fn objective_count(&self) -> usize;
    /// One value per objective; non-finite values mark a failed evaluation.
    fn objectives(&self, x: &[f64]) -> Vec<f64>;
    /// A whole generation, in order (default: each in parallel).
    fn objectives_all(&self, xs: &[Vec<f64>]) -> Vec<Vec<f64>> {
        xs.par_iter().map(|x| self.objectives(x)).collect()
    }
}

/// A least-squares problem: residuals whose mean square is the objective (Levenberg–Marquardt
/// polishes it; every other optimiser sees it through [`MeanSquare`]).
pub trait LeastSquares: Sync {
    fn genes(&self) -> &[Gene];
    /// The residual vector of each candidate, in order; `None` where the evaluation failed.
    /// Every vector of one problem has the same length.
    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>>;
    /// The lengths of the consecutive series a residual vector of length `m` is made of, in
    /// order: each one trial's samples in time order, whose errors may be correlated from
    /// sample to sample (and not across series). By default one series.
    fn series(&self, m: usize) -> Vec<usize> {
        vec![m]
    }
    /// The residuals of `xs`, each a small move of `base` whose residuals `base_r` are known
    /// (a Jacobian's columns), as [`LeastSquares::residuals`] gives them. A problem may answer
    /// a move it can tell changes nothing, bit for bit, with `base_r` itself and not evaluate
    /// it; by default every move is evaluated.
    fn moved(&self, base: (&[f64], &[f64]), xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        let _ = base;
        self.residuals(xs)
    }
}

/// Mean square of a residual vector; `+∞` for a failed evaluation or a non-finite residual.
pub fn mean_square(r: Option<&[f64]>) -> f64 {
    match r {
        Some(r) if !r.is_empty() => {
            let v = r.iter().map(|e| e * e).sum::<f64>() / r.len() as f64;
            if v.is_finite() { v } else { f64::INFINITY }
        }
        _ => f64::INFINITY,
    }
}

/// A least-squares problem seen as a single objective: the mean square of its residuals.
pub struct MeanSquare<'a, L: ?Sized>(pub &'a L);

impl<L: LeastSquares + ?Sized> Problem for MeanSquare<'_, L> {
    fn genes(&self) -> &[Gene] {
        self.0.genes()
    }
    fn objective(&self, x: &[f64]) -> f64 {
        self.objectives(&[x.to_vec()])[0]
    }
    fn objectives(&self, xs: &[Vec<f64>]) -> Vec<f64> {
        self.0
            .residuals(xs)
            .iter()
            .map(|r| mean_square(r.as_deref()))
            .collect()
    }
}

fn guarded<T>(f: impl FnOnce() -> T) -> Option<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).ok()
}

/// `objective(x)` with a panic turned into `+∞` (ranked worst).
pub fn evaluate(problem: &dyn Problem, x: &[f64]) -> f64 {
    let v = guarded(|| problem.objective(x)).unwrap_or(f64::INFINITY);
    if v.is_nan() { f64::INFINITY } else { v }
}

/// A generation's objectives, in order; NaN becomes `+∞`. If the batch panics, each candidate
/// is evaluated on its own so that only the one that panics ranks worst.
pub fn evaluate_all(problem: &dyn Problem, xs: &[Vec<f64>]) -> Vec<f64> {
    match guarded(|| problem.objectives(xs)) {
        Some(v) if v.len() == xs.len() => v
            .into_iter()
            .map(|f| if f.is_nan() { f64::INFINITY } else { f })
            .collect(),
        _ => xs.par_iter().map(|x| evaluate(problem, x)).collect(),
    }
}

/// `objectives(x)` with a panic, NaN or wrong length turned into all `+∞`.
pub fn evaluate_multi(problem: &dyn MultiProblem, x: &[f64]) -> Vec<f64> {
    let m = problem.objective_count();
    match guarded(|| problem.objectives(x)) {
        Some(v) if v.len() == m => v
            .into_iter()
            .map(|f| if f.is_nan() { f64::INFINITY } else { f })
            .collect(),
        _ => vec![f64::INFINITY; m],
    }
}

/// A generation of [`evaluate_multi`], batched as the problem likes.
pub fn evaluate_multi_all(problem: &dyn MultiProblem, xs: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let m = problem.objective_count();
    match guarded(|| problem.objectives_all(xs)) {
        Some(v) if v.len() == xs.len() => v
            .into_iter()
            .map(|f| {
                if f.len() == m {
                    f.into_iter()
                        .map(|v| if v.is_nan() { f64::INFINITY } else { v })
                        .collect()
                } else {
                    vec![f64::INFINITY; m]
                }
            })
            .collect(),
        _ => xs.par_iter().map(|x| evaluate_multi(problem, x)).collect(),
    }
}

/// A least-squares problem anchored to a prior: only the `free` genes move (the others stay at
/// the prior's values), and each free gene `i` with `ridge[i] > 0` adds the residual
/// `√ρ_i (x_i − prior_i)/(hi − lo)`, which keeps genes the data barely see where the prior
/// put them.
pub struct Anchored<'a, L: ?Sized> {
    inner: &'a L,
    genes: Vec<Gene>,
    prior: Vec<f64>,
    ridge: Vec<f64>,
}

impl<'a, L: LeastSquares + ?Sized> Anchored<'a, L> {
    pub fn new(inner: &'a L, prior: Vec<f64>, free: &[bool], ridge: Vec<f64>) -> Self {
        let genes = inner
            .genes()
            .iter()
            .zip(&prior)
            .zip(free)
            .map(|((g, &p), &f)| match *g {
                Gene::Real { .. } if !f => Gene::real(p, p),
                Gene::Integer { .. } if !f => Gene::Integer {
                    lo: p.round() as i64,
                    hi: p.round() as i64,
                },
                g => g,
            })
            .collect();
        Self {
            inner,
            genes,
            prior,
            ridge,
        }
    }
}

impl<L: LeastSquares + ?Sized> LeastSquares for Anchored<'_, L> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        self.anchored(self.inner.residuals(xs), xs)
    }

    /// The inner problem's series, then each anchor residual a series of its own.
    fn series(&self, m: usize) -> Vec<usize> {
        let anchors = self.anchors();
        let mut series = self.inner.series(m.saturating_sub(anchors));
        series.extend(std::iter::repeat_n(1, anchors.min(m)));
        series
    }

    /// The inner problem's moves (on its part of `base_r`), anchored.
    fn moved(&self, (base, base_r): (&[f64], &[f64]), xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        let inner = &base_r[..base_r.len().saturating_sub(self.anchors())];
        self.anchored(self.inner.moved((base, inner), xs), xs)
    }
}

impl<L: ?Sized> Anchored<'_, L> {
    /// Anchor residuals: one per free gene with a ridge.
    fn anchors(&self) -> usize {
        (self.genes.iter().zip(&self.ridge))
            .filter(|(g, rho)| g.hi() > g.lo() && **rho > 0.0)
            .count()
    }

    /// The inner residuals of `xs`, each followed by its anchor residuals.
    fn anchored(&self, inner: Vec<Option<Vec<f64>>>, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        inner
            .into_iter()
            .zip(xs)
            .map(|(r, x)| {
                let mut r = r?;
                let genes = self.genes.iter().zip(x).zip(&self.prior).zip(&self.ridge);
                for (((g, &v), &p), &rho) in genes {
                    if g.hi() > g.lo() && rho > 0.0 {
                        r.push(rho.sqrt() * (v - p) / (g.hi() - g.lo()));
                    }
                }
                Some(r)
            })
            .collect()
    }
}
