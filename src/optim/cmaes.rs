//! CMA-ES, the (μ/μ_w, λ) covariance matrix adaptation evolution strategy (Hansen 2016, "The
//! CMA Evolution Strategy: a tutorial"), as a modern baseline behind the same [`Problem`].
//! Written here rather than taken from the `cmaes` crate so that it shares our genes, bounds,
//! parallel bit-reproducible evaluation and observers.
//!
//! It searches the unit cube of normalised genes; samples outside are mirrored back in, and
//! integer genes are rounded when decoded.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::ga::{Outcome, StopReason};
use super::observer::{GenerationStats, Observer};
use super::problem::{Problem, evaluate, evaluate_all};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmaConfig {
    /// Offspring per generation λ; `None`: `4 + ⌊3 ln n⌋`.
    pub population: Option<usize>,
    /// Initial step size in normalised gene units.
    pub sigma0: f64,
    /// Evaluation budget.
    pub max_evaluations: usize,
    pub target: Option<f64>,
    pub seed: u64,
}

impl Default for CmaConfig {
    fn default() -> Self {
        Self {
            population: None,
            sigma0: 0.2,
            max_evaluations: 10_000,
            target: None,
            seed: 1,
        }
    }
}

/// Mirrors `u` into [0, 1].
fn mirror(u: f64) -> f64 {
    let r = u.rem_euclid(2.0);
    if r > 1.0 { 2.0 - r } else { r }
}

/// Minimises `problem` from `start` (genes; `None`: the centre of the bounds).
pub fn minimise_cma(
    problem: &dyn Problem,
    config: &CmaConfig,
    start: Option<&[f64]>,
    observer: &mut dyn Observer,
) -> Outcome {
    let genes = problem.genes();
    let n = genes.len();
    let nf = n as f64;
    let decode = |u: &DVector<f64>| -> Vec<f64> {
        genes
            .iter()
            .zip(u.iter())
            .map(|(g, &v)| g.clamp(g.lo() + v * (g.hi() - g.lo())))
            .collect()
    };
    let lambda = config
        .population
        .unwrap_or(4 + (3.0 * nf.ln()).floor() as usize)
        .max(4);
    let mu = lambda / 2;
    let raw: Vec<f64> = (1..=mu)
        .map(|i| (mu as f64 + 0.5).ln() - (i as f64).ln())
        .collect();
    let sum: f64 = raw.iter().sum();
    let w: Vec<f64> = raw.iter().map(|x| x / sum).collect();
    let mu_eff = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
    let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
    let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
    let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
    let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
    let c_mu = (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
    let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));

    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut mean = DVector::from_iterator(
        n,
        genes.iter().enumerate().map(|(i, g)| match start {
            Some(x) if g.hi() > g.lo() => ((x[i] - g.lo()) / (g.hi() - g.lo())).clamp(0.0, 1.0),
            _ => 0.5,
        }),
    );
    let mut sigma = config.sigma0;
    let mut cov = DMatrix::<f64>::identity(n, n);
    let (mut p_sigma, mut p_c) = (DVector::zeros(n), DVector::zeros(n));
    let mut best_x = decode(&mean);
    let mut best_f = evaluate(problem, &best_x);
    let mut evaluations = 1;
    let mut history = vec![GenerationStats::summarise(0, 1, &[best_f], best_f)];
    observer.observe(&history[0]);
    let mut generation = 0;
    let stop = loop {
        if config.target.is_some_and(|t| best_f <= t) {
            break StopReason::Target;
        }
        if evaluations + lambda > config.max_evaluations {
            break StopReason::Generations;
        }
        let eig = SymmetricEigen::new(cov.clone());
        let d = eig.eigenvalues.map(|v| v.max(1e-20).sqrt());
        let b = eig.eigenvectors;
        let bd = &b * DMatrix::from_diagonal(&d);
        // Sample λ points (sequential RNG), mirror into the cube, evaluate in parallel.
        let samples: Vec<DVector<f64>> = (0..lambda)
            .map(|_| {
                let z = DVector::from_iterator(n, (0..n).map(|_| StandardNormal.sample(&mut rng)));
                (&mean + sigma * (&bd * z)).map(mirror)
            })
            .collect();
        let xs: Vec<Vec<f64>> = samples.iter().map(&decode).collect();
        let fs = evaluate_all(problem, &xs);
        evaluations += lambda;
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&a, &b| fs[a].total_cmp(&fs[b]));
        if fs[order[0]] < best_f {
            best_f = fs[order[0]];
            best_x = decode(&samples[order[0]]);
        }
        let old = mean.clone();
        mean = order[..mu]
            .iter()
            .zip(&w)
            .fold(DVector::zeros(n), |acc, (&i, &wi)| acc + wi * &samples[i]);
        let y_w = (&mean - &old) / sigma;
        let inv_sqrt = &b * DMatrix::from_diagonal(&d.map(|v| 1.0 / v)) * b.transpose();
        p_sigma = (1.0 - c_sigma) * &p_sigma
            + (c_sigma * (2.0 - c_sigma) * mu_eff).sqrt() * (&inv_sqrt * &y_w);
        let norm_ps = p_sigma.norm();
        let gen_f = (generation + 1) as f64;
        let h_sigma = norm_ps / (1.0 - (1.0 - c_sigma).powf(2.0 * gen_f)).sqrt() / chi_n
            < 1.4 + 2.0 / (nf + 1.0);
        let h = if h_sigma { 1.0 } else { 0.0 };
        p_c = (1.0 - c_c) * &p_c + h * (c_c * (2.0 - c_c) * mu_eff).sqrt() * &y_w;
        let mut rank_mu = DMatrix::zeros(n, n);
        for (&i, &wi) in order[..mu].iter().zip(&w) {
            let y = (&samples[i] - &old) / sigma;
            rank_mu += wi * &y * y.transpose();
        }
        let delta_h = (1.0 - h) * c_c * (2.0 - c_c);
        cov = (1.0 - c_1 - c_mu) * &cov
            + c_1 * (&p_c * p_c.transpose() + delta_h * &cov)
            + c_mu * rank_mu;
        cov = (&cov + cov.transpose()) * 0.5;
        sigma *= ((c_sigma / d_sigma) * (norm_ps / chi_n - 1.0)).exp();
        sigma = sigma.min(1.0);
        generation += 1;
        let stats = GenerationStats::summarise(generation, evaluations, &fs, best_f);
        observer.observe(&stats);
        history.push(stats);
    };
    Outcome {
        best_x,
        best_f,
        generations: generation,
        evaluations,
        history,
        stop,
    }
}
