//! Levenberg–Marquardt on a residual vector (Marquardt 1963; Nocedal & Wright 2006 §10.3): the
//! local polish after a global search. Each iteration takes the forward-difference Jacobian
//! (one batch of `n` evaluations, which batched physics makes cheap; a problem may answer a
//! move it knows changes nothing without evaluating it, [`LeastSquares::moved`]) and solves
//!
//! `(JᵀJ + λ diag(JᵀJ)) δ = −Jᵀr`
//!
//! for three damping values at once (one more batch), keeping the best step.
//!
//! It works on the unit cube of normalised genes, as CMA-ES does: steps are clipped to the
//! bounds and integer genes stay where they are.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use std::path::Path;

use super::checkpoint::{CheckpointError, load_json, save_json};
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

/// The state between two iterations: what a checkpoint holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    config: LmConfig,
    genes: Vec<super::Gene>,
    start: Vec<f64>,
    /// The counts the polish continued, and the mean square at its start: the fingerprint of
    /// the problem (trial, settings) it was polishing.
    generation0: usize,
    evaluations0: usize,
    f0: f64,
    u: Vec<f64>,
    x: Vec<f64>,
    r: Vec<f64>,
    f: f64,
    lambda: f64,
    generation: usize,
    evaluations: usize,
    slow: usize,
    history: Vec<GenerationStats>,
}

/// Polishes `start` (genes). `generation0` and `evaluations0` continue the counts of a search
/// that ran before, so that the history reads as one run. With `checkpoint`, the state is
/// saved (atomically) after every iteration, and a polish whose checkpoint exists resumes from
/// it, bit-identical to an uninterrupted one; [`Observer::interrupted`] ends it there.
pub fn polish(
    problem: &dyn LeastSquares,
    config: &LmConfig,
    start: &[f64],
    counts: (usize, usize),
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<Outcome, CheckpointError> {
    run(problem, None, config, start, counts, checkpoint, observer)
}

/// [`polish`] with each Jacobian taken on `approximation`: the same residuals, cheaper (on a
/// coarser time step), whose forward differences stand in for `problem`'s. The steps are
/// solved with, and judged on, `problem`'s residuals, so the polish still ends where
/// `problem`'s mean square stops falling; each iteration costs one more evaluation of
/// `approximation` (at the current point). Where `approximation` fails at the current point,
/// that iteration's Jacobian is `problem`'s own. Its checkpoint is [`polish`]'s.
pub fn polish_approximate(
    (problem, approximation): (&dyn LeastSquares, &dyn LeastSquares),
    config: &LmConfig,
    start: &[f64],
    counts: (usize, usize),
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<Outcome, CheckpointError> {
    run(
        problem,
        Some(approximation),
        config,
        start,
        counts,
        checkpoint,
        observer,
    )
}

fn run(
    problem: &dyn LeastSquares,
    approximation: Option<&dyn LeastSquares>,
    config: &LmConfig,
    start: &[f64],
    (generation0, evaluations0): (usize, usize),
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<Outcome, CheckpointError> {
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
    let x0 = to_x(&u);
    let r0 = problem.residuals(std::slice::from_ref(&x0)).pop().flatten();
    let f0 = mean_square(r0.as_deref());
    let saved: Option<State> = match checkpoint.filter(|p| p.exists()) {
        Some(path) => {
            let st: State = load_json(path)?;
            let same = st.genes == genes
                && st.start == start
                && (st.generation0, st.evaluations0) == (generation0, evaluations0)
                && st.f0.to_bits() == f0.to_bits()
                && LmConfig {
                    max_iterations: 0,
                    ..st.config.clone()
                } == LmConfig {
                    max_iterations: 0,
                    ..config.clone()
                }
                && st.u.len() == genes.len();
            if !same {
                return Err(CheckpointError::Mismatch {
                    path: path.to_path_buf(),
                    message: "the trial, settings, start or the search before it differ (only \
                              the iterations may change): delete it, or rerun with the same data \
                              and options"
                        .into(),
                });
            }
            for s in &st.history {
                observer.observe(s);
            }
            Some(st)
        }
        None => None,
    };
    let (mut x, mut r, mut f, mut lambda, mut history, mut generation, mut evaluations, mut slow);
    match saved {
        Some(st) => {
            (u, x, r, f, lambda) = (st.u, st.x, st.r, st.f, st.lambda);
            (history, generation, evaluations, slow) =
                (st.history, st.generation, st.evaluations, st.slow);
        }
        None => {
            x = x0;
            evaluations = evaluations0 + 1;
            let Some(r0) = r0 else {
                return Ok(Outcome {
                    best_f: f64::INFINITY,
                    best_x: x,
                    generations: generation0,
                    evaluations: evaluations0 + 1,
                    history: vec![],
                    stop: StopReason::Stalled,
                });
            };
            r = r0;
            f = f0;
            lambda = config.lambda0;
            history = Vec::new();
            generation = generation0;
            slow = 0;
        }
    }
    let mut stop = if slow >= config.patience.max(1) {
        StopReason::Stalled
    } else {
        StopReason::Generations
    };
    while stop != StopReason::Stalled && generation - generation0 < config.max_iterations {
        if observer.interrupted() {
            stop = StopReason::Interrupted;
            break;
        }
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
        let m = r.len();
        let approximate = approximation.and_then(|a| {
            let base = a.residuals(std::slice::from_ref(&x)).pop().flatten();
            evaluations += 1;
            Some((a, base.filter(|b| b.len() == m)?))
        });
        evaluations += xs.len();
        let (columns, base) = match &approximate {
            Some((a, base)) => (a.moved((&x, base), &xs), base),
            None => (problem.moved((&x, &r), &xs), &r),
        };
        let mut jac = DMatrix::<f64>::zeros(m, free.len());
        for (c, (col, &(_, h))) in columns.iter().zip(&probes).enumerate() {
            if let Some(rj) = col.as_ref().filter(|rj| rj.len() == m) {
                for (i, (a, b)) in rj.iter().zip(base).enumerate() {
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
        history.push(GenerationStats::summarise(generation, evaluations, &[f], f));
        if !improved {
            stop = StopReason::Stalled;
            // A failed iteration ends the polish: the checkpoint says so.
            slow = config.patience.max(1);
        }
        if let Some(path) = checkpoint {
            let state = State {
                config: config.clone(),
                genes: genes.to_vec(),
                start: start.to_vec(),
                generation0,
                evaluations0,
                f0,
                u: u.clone(),
                x: x.clone(),
                r: r.clone(),
                f,
                lambda,
                generation,
                evaluations,
                slow,
                history: history.clone(),
            };
            save_json(path, &state)?;
        }
        observer.observe(history.last().expect("just pushed"));
    }
    Ok(Outcome {
        best_x: x,
        best_f: f,
        generations: generation,
        evaluations,
        history,
        stop,
    })
}
