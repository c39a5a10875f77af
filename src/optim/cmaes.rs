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

use std::path::Path;

use super::Gene;
use super::checkpoint::{CheckpointError, RngState, inf_as_null, load_json, save_json};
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

/// The evolving state of a run: what a checkpoint holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    config: CmaConfig,
    genes: Vec<Gene>,
    generation: usize,
    evaluations: usize,
    mean: Vec<f64>,
    sigma: f64,
    /// Covariance, column-major.
    cov: Vec<f64>,
    p_sigma: Vec<f64>,
    p_c: Vec<f64>,
    rng: RngState,
    best_x: Vec<f64>,
    #[serde(with = "inf_as_null")]
    best_f: f64,
    /// The objective at the start: the fingerprint of the problem (trial, settings) the run
    /// was searching.
    #[serde(with = "inf_as_null")]
    start_f: f64,
    history: Vec<GenerationStats>,
}

/// The settings that must not change between a checkpoint and its resumption (the budget and
/// target may).
fn same_run(a: &CmaConfig, b: &CmaConfig) -> bool {
    let key = |c: &CmaConfig| (c.population, c.sigma0.to_bits(), c.seed);
    key(a) == key(b)
}

/// Minimises `problem` from `start` (genes; `None`: the centre of the bounds). With
/// `checkpoint`, the state is saved (atomically) after every generation, and a run whose
/// checkpoint file exists resumes from it, ending bit-identical to an uninterrupted run.
/// The observer's [`Observer::interrupted`] ends the run after the generation in progress
/// (saved), with [`StopReason::Interrupted`].
pub fn minimise_cma(
    problem: &dyn Problem,
    config: &CmaConfig,
    start: Option<&[f64]>,
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<Outcome, CheckpointError> {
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

    let mean0 = DVector::from_iterator(
        n,
        genes.iter().enumerate().map(|(i, g)| match start {
            Some(x) if g.hi() > g.lo() => ((x[i] - g.lo()) / (g.hi() - g.lo())).clamp(0.0, 1.0),
            _ => 0.5,
        }),
    );
    let start_x = decode(&mean0);
    let start_f = evaluate(problem, &start_x);
    let saved: Option<State> = match checkpoint.filter(|p| p.exists()) {
        Some(path) => {
            let st: State = load_json(path)?;
            let mismatch = |message: &str| CheckpointError::Mismatch {
                path: path.to_path_buf(),
                message: message.into(),
            };
            if !same_run(&st.config, config) {
                return Err(mismatch(
                    "CMA-ES settings differ (only the budget and target may change)",
                ));
            }
            if st.genes != genes
                || st.mean.len() != n
                || st.cov.len() != n * n
                || st.p_sigma.len() != n
                || st.p_c.len() != n
            {
                return Err(mismatch("the problem's genes differ"));
            }
            if st.start_f.to_bits() != start_f.to_bits() {
                return Err(mismatch(&format!(
                    "its start scored {} and now scores {start_f}: the trial or the settings \
                     differ (delete it, or rerun with the same data and options)",
                    st.start_f
                )));
            }
            Some(st)
        }
        None => None,
    };
    let (mut rng, mut mean, mut sigma, mut cov, mut p_sigma, mut p_c);
    let (mut best_x, mut best_f, mut evaluations, mut history, mut generation);
    match saved {
        Some(st) => {
            rng = st.rng.restore().ok_or_else(|| CheckpointError::Mismatch {
                path: checkpoint.expect("read from it").to_path_buf(),
                message: "malformed generator state".into(),
            })?;
            mean = DVector::from_vec(st.mean);
            sigma = st.sigma;
            cov = DMatrix::from_vec(n, n, st.cov);
            p_sigma = DVector::from_vec(st.p_sigma);
            p_c = DVector::from_vec(st.p_c);
            (best_x, best_f) = (st.best_x, st.best_f);
            (evaluations, generation, history) = (st.evaluations, st.generation, st.history);
            for s in &history {
                observer.observe(s);
            }
        }
        None => {
            rng = ChaCha8Rng::seed_from_u64(config.seed);
            mean = mean0;
            sigma = config.sigma0;
            cov = DMatrix::<f64>::identity(n, n);
            (p_sigma, p_c) = (DVector::zeros(n), DVector::zeros(n));
            (best_x, best_f) = (start_x, start_f);
            evaluations = 1;
            history = vec![GenerationStats::summarise(0, 1, &[best_f], best_f)];
            observer.observe(&history[0]);
            generation = 0;
        }
    }
    let stop = loop {
        if config.target.is_some_and(|t| best_f <= t) {
            break StopReason::Target;
        }
        if evaluations + lambda > config.max_evaluations {
            break StopReason::Generations;
        }
        if observer.interrupted() {
            break StopReason::Interrupted;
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
        history.push(stats);
        if let Some(path) = checkpoint {
            let state = State {
                config: config.clone(),
                genes: genes.to_vec(),
                generation,
                evaluations,
                mean: mean.as_slice().to_vec(),
                sigma,
                cov: cov.as_slice().to_vec(),
                p_sigma: p_sigma.as_slice().to_vec(),
                p_c: p_c.as_slice().to_vec(),
                rng: RngState::of(&rng),
                best_x: best_x.clone(),
                best_f,
                start_f,
                history: history.clone(),
            };
            save_json(path, &state)?;
        }
        observer.observe(history.last().expect("just pushed"));
    };
    Ok(Outcome {
        best_x,
        best_f,
        generations: generation,
        evaluations,
        history,
        stop,
    })
}
