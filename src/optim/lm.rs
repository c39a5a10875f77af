//! Levenberg–Marquardt on a residual vector (Marquardt 1963; Nocedal & Wright 2006 §10.3): the
//! local polish after a global search. Each iteration takes the forward-difference Jacobian
//! (one batch of `n` evaluations, which batched physics makes cheap) and solves
//!
//! `(JᵀJ + λ diag(JᵀJ)) δ = −Jᵀr`
//!
//! for three damping values at once (one more batch), keeping the best step.
//!
//! It works on the unit cube of normalised genes, as CMA-ES does: steps are clipped to the
//! bounds and integer genes stay where they are.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::ga::{Outcome, StopReason};
use super::observer::{GenerationStats, Observer};
use super::problem::{LeastSquares, mean_square};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LmConfig {
    /// Jacobians to take at most.
    pub max_iterations: usize,
    /// Forward-difference step in normalised gene units.
    pub step: f64,
    /// Initial damping λ.
    pub lambda0: f64,
    /// Stop when `patience` iterations in a row lower the mean square by less than this
    /// fraction each.
    pub tolerance: f64,
    pub patience: usize,
}

impl Default for LmConfig {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            step: 1e-3,
            lambda0: 1e-2,
            tolerance: 1e-3,
            patience: 3,
        }
    }
}

/// Damping factors tried together around the current λ.
const TRIES: [f64; 3] = [0.1, 1.0, 10.0];
/// Give up when λ exceeds this: no step lowers the objective any more.
const MAX_LAMBDA: f64 = 1e8;

/// Polishes `start` (genes). `generation0` and `evaluations0` continue the counts of a search
/// that ran before, so that the history reads as one run.
pub fn polish(
    problem: &dyn LeastSquares,
    config: &LmConfig,
    start: &[f64],
    (generation0, evaluations0): (usize, usize),
    observer: &mut dyn Observer,
) -> Outcome {
    let genes = problem.genes();
    let span: Vec<f64> = genes.iter().map(|g| g.hi() - g.lo()).collect();
    let free: Vec<usize> = (0..genes.len())
        .filter(|&i| span[i] > 0.0 && matches!(genes[i], super::Gene::Real { .. }))
        .collect();
    let to_x = |u: &[f64]| -> Vec<f64> {
        genes
            .iter()
            .zip(u)
            .map(|(g, &v)| g.clamp(g.lo() + v * (g.hi() - g.lo())))
            .collect()
    };
    let mut u: Vec<f64> = genes
        .iter()
        .zip(start)
        .map(|(g, &x)| {
            if g.hi() > g.lo() {
                ((x - g.lo()) / (g.hi() - g.lo())).clamp(0.0, 1.0)
            } else {
                0.0
            }
        })
        .collect();
    let mut x = to_x(&u);
    let mut evaluations = evaluations0 + 1;
    let Some(mut r) = problem.residuals(std::slice::from_ref(&x)).pop().flatten() else {
        return Outcome {
            best_f: f64::INFINITY,
            best_x: x,
            generations: generation0,
            evaluations: evaluations0 + 1,
            history: vec![],
            stop: StopReason::Stalled,
        };
    };
    let mut f = mean_square(Some(&r));
    let mut lambda = config.lambda0;
    let mut history = Vec::new();
    let mut generation = generation0;
    let mut stop = StopReason::Generations;
    let mut slow = 0;
    for _ in 0..config.max_iterations {
        // Forward differences, backward at the upper bound.
        let probes: Vec<(usize, f64)> = free
            .iter()
            .map(|&j| {
                (
                    j,
                    if u[j] + config.step <= 1.0 {
                        config.step
                    } else {
                        -config.step
                    },
                )
            })
            .collect();
        let xs: Vec<Vec<f64>> = probes
            .iter()
            .map(|&(j, h)| {
                let mut v = u.clone();
                v[j] += h;
                to_x(&v)
            })
            .collect();
        evaluations += xs.len();
        let columns = problem.residuals(&xs);
        let m = r.len();
        let mut jac = DMatrix::<f64>::zeros(m, free.len());
        for (c, (col, &(_, h))) in columns.iter().zip(&probes).enumerate() {
            if let Some(rj) = col.as_ref().filter(|rj| rj.len() == m) {
                for (i, (a, b)) in rj.iter().zip(&r).enumerate() {
                    let d = (a - b) / h;
                    if d.is_finite() {
                        jac[(i, c)] = d;
                    }
                }
            }
        }
        let rv = DVector::from_column_slice(&r);
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * rv;
        let diag: Vec<f64> = (0..free.len()).map(|i| jtj[(i, i)].max(1e-12)).collect();
        let mut improved = false;
        while !improved && lambda <= MAX_LAMBDA {
            let steps: Vec<(f64, Vec<f64>)> = TRIES
                .iter()
                .filter_map(|&k| {
                    let l = lambda * k;
                    let mut a = jtj.clone();
                    for (i, d) in diag.iter().enumerate() {
                        a[(i, i)] += l * d;
                    }
                    let delta = a.cholesky()?.solve(&(-&jtr));
                    let mut v = u.clone();
                    for (&j, d) in free.iter().zip(delta.iter()) {
                        v[j] = (v[j] + d).clamp(0.0, 1.0);
                    }
                    Some((l, v))
                })
                .collect();
            let xs: Vec<Vec<f64>> = steps.iter().map(|(_, v)| to_x(v)).collect();
            evaluations += xs.len();
            let tried = problem.residuals(&xs);
            let best = tried
                .iter()
                .enumerate()
                .map(|(i, r)| (i, mean_square(r.as_deref())))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((i, fi)) if fi < f => {
                    let gain = (f - fi) / f;
                    lambda = steps[i].0 * 0.5;
                    u = steps[i].1.clone();
                    x = xs[i].clone();
                    r = tried[i].clone().expect("finite mean square");
                    f = fi;
                    improved = true;
                    slow = if gain < config.tolerance { slow + 1 } else { 0 };
                    if slow >= config.patience.max(1) {
                        stop = StopReason::Stalled;
                    }
                }
                _ => lambda *= 100.0,
            }
        }
        generation += 1;
        let stats = GenerationStats::summarise(generation, evaluations, &[f], f);
        observer.observe(&stats);
        history.push(stats);
        if !improved {
            stop = StopReason::Stalled;
        }
        if stop == StopReason::Stalled {
            break;
        }
    }
    Outcome {
        best_x: x,
        best_f: f,
        generations: generation,
        evaluations,
        history,
        stop,
    }
}
