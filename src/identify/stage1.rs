//! Stage 1 (000 §2.7, 001 §2.3–2.5): the five anthropometric inertia parameters and the fuzzy
//! passive viscoelasticity, fitted to a pendulum trial by simulating the leg for every
//! evaluation. Objective: MSE (deg²) between measured and simulated angles at the trial's
//! sample times (001 eq. 5).

use serde::{Deserialize, Serialize};

use super::{PassiveEvaluator, TrialSeries};
use crate::engine::{LegModel, Stepping};
use crate::moments::fuzzy::{MfShape, PassiveModel};
use crate::optim::{CmaConfig, GaConfig, Gene, Outcome, Problem};
use crate::sim::Backend;
use crate::subject::{BodyParams, Subject};

/// Half-width of the release-angle gene's window around the first sample (deg): a measured
/// first sample carries the goniometer's noise.
pub const RELEASE_WINDOW_DEG: f64 = 3.0;

/// Output scales (Nm) tried for the start, spanning SPEC §5's range [1, 50].
pub const S3_CANDIDATES: [f64; 9] = [1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 35.0, 50.0];

/// Which optimiser fits stage 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Optimizer {
    /// The papers' binary GA (SPEC §3.4), random initial population.
    Ga,
    /// CMA-ES from the regular partition of SPEC §3.2 and the nominal inertia (the default).
    #[default]
    Cmaes,
}

/// Settings of a stage-1 fit, stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage1Settings {
    pub shape: MfShape,
    pub dynamics: Backend,
    pub dt_s: f64,
    pub substeps: usize,
    pub optimizer: Optimizer,
    pub seed: u64,
    /// GA: population; CMA-ES: λ.
    pub population: usize,
    /// GA: generations; CMA-ES: evaluation budget ÷ λ.
    pub generations: usize,
}

impl Stage1Settings {
    pub fn stepping(&self) -> Stepping {
        Stepping {
            dt: self.dt_s,
            substeps: self.substeps,
        }
    }
}

/// The identification problem: genes = [m1, m2, I1, r1, r2] ++ passive genes ++ [θ0 (deg)].
pub struct PassiveProblem {
    pub evaluator: PassiveEvaluator,
    pub shape: MfShape,
    genes: Vec<Gene>,
    q2: f64,
}

/// A decoded candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub body: BodyParams,
    pub passive: PassiveModel,
    pub release_deg: f64,
}

impl PassiveProblem {
    pub fn new(
        trial: TrialSeries,
        subject: &Subject,
        leg: LegModel,
        shape: MfShape,
        dynamics: Backend,
        stepping: Stepping,
    ) -> Self {
        let mut genes: Vec<Gene> = subject
            .inertia_params()
            .iter()
            .map(|(_, p)| Gene::real(p.range[0], p.range[1]))
            .collect();
        genes.extend(PassiveModel::genes(
            shape,
            trial.max_abs_angle(),
            trial.max_abs_velocity(),
        ));
        let a0 = trial.angle_deg[0];
        genes.push(Gene::real(a0 - RELEASE_WINDOW_DEG, a0 + RELEASE_WINDOW_DEG));
        Self {
            evaluator: PassiveEvaluator::new(trial, subject, leg, dynamics, stepping),
            shape,
            genes,
            q2: subject.segments.shank_length_m,
        }
    }

    pub fn decode(&self, x: &[f64]) -> Candidate {
        let n = x.len();
        Candidate {
            body: BodyParams {
                m1: x[0],
                m2: x[1],
                i1: x[2],
                r1: x[3],
                r2: x[4],
                q2: self.q2,
            },
            passive: PassiveModel::from_genes(self.shape, &x[5..n - 1]),
            release_deg: x[n - 1],
        }
    }

    pub fn encode(&self, c: &Candidate) -> Vec<f64> {
        let b = &c.body;
        let mut x = vec![b.m1, b.m2, b.i1, b.r1, b.r2];
        x.extend(c.passive.to_genes());
        x.push(c.release_deg);
        x
    }

    /// The natural start (SPEC §3.2): nominal inertia, regular partition, weights 0.9, input
    /// scales 1/max|x| of the data, release at the first sample, and the output scale S3 of
    /// [`S3_CANDIDATES`] that fits best (nine evaluations).
    pub fn start(&self, subject: &Subject) -> Vec<f64> {
        let t = &self.evaluator.trial;
        let with = |s3: f64| {
            self.encode(&Candidate {
                body: subject.body(),
                passive: PassiveModel::regular(
                    self.shape,
                    1.0 / t.max_abs_angle(),
                    1.0 / t.max_abs_velocity(),
                    s3,
                    0.9,
                ),
                release_deg: t.angle_deg[0],
            })
        };
        let best = S3_CANDIDATES
            .iter()
            .map(|&s3| (s3, self.objective(&with(s3))))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("candidates");
        with(best.0)
    }
}

impl Problem for PassiveProblem {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objective(&self, x: &[f64]) -> f64 {
        let c = self.decode(x);
        self.evaluator.mse(&c.body, &c.passive, c.release_deg)
    }
}

/// The record of a fit, stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage1Fit {
    pub settings: Stage1Settings,
    /// The training trial.
    pub data: String,
    /// Training MSE (deg²).
    pub mse: f64,
    /// Identified release angle of the training trial (deg).
    pub release_deg: f64,
    pub evaluations: usize,
    pub history: Vec<crate::optim::GenerationStats>,
}

impl Stage1Fit {
    /// The model file of a fit.
    pub fn model(self, subject: &Subject, c: &Candidate) -> crate::model::ModelFile {
        crate::model::ModelFile {
            subject: subject.name.clone(),
            body: Some(c.body),
            passive: Some(c.passive.clone()),
            active: None,
            stage1: Some(self),
        }
    }
}

/// Runs the chosen optimiser; returns the best candidate and the optimiser's outcome.
pub fn fit(
    problem: &PassiveProblem,
    subject: &Subject,
    settings: &Stage1Settings,
    checkpoint: Option<&std::path::Path>,
    observer: &mut dyn crate::optim::Observer,
) -> Result<(Candidate, Outcome), crate::optim::checkpoint::CheckpointError> {
    let outcome = match settings.optimizer {
        Optimizer::Ga => {
            let config = GaConfig {
                population: settings.population,
                generations: settings.generations,
                seed: settings.seed,
                ..Default::default()
            };
            crate::optim::minimise(problem, &config, &[], checkpoint, observer)?
        }
        Optimizer::Cmaes => {
            let config = CmaConfig {
                population: Some(settings.population),
                max_evaluations: settings.population * settings.generations + 1,
                seed: settings.seed,
                ..Default::default()
            };
            crate::optim::minimise_cma(problem, &config, Some(&problem.start(subject)), observer)
        }
    };
    Ok((problem.decode(&outcome.best_x), outcome))
}

/// One run of a repeatability study (000 §3.1: the papers repeat the fit five times).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    pub seed: u64,
    pub body: BodyParams,
    pub mse: f64,
    pub evaluations: usize,
}

/// Mean and sample standard deviation.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// The papers' Table 5 as text: each inertia parameter per run, mean and SD, each run's MSE.
pub fn table5(runs: &[RunSummary]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| run (seed) | foot mass m2 (kg) | shank mass m1 (kg) | I1 (kg m²) | foot COM r2 (m) | shank COM r1 (m) | MSE (deg²) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (i, r) in runs.iter().enumerate() {
        let b = &r.body;
        let _ = writeln!(
            s,
            "| {} ({}) | {:.4} | {:.4} | {:.5} | {:.5} | {:.5} | {:.3} |",
            i + 1,
            r.seed,
            b.m2,
            b.m1,
            b.i1,
            b.r2,
            b.r1,
            r.mse
        );
    }
    let col =
        |f: fn(&BodyParams) -> f64| mean_sd(&runs.iter().map(|r| f(&r.body)).collect::<Vec<_>>());
    let cols = [
        col(|b| b.m2),
        col(|b| b.m1),
        col(|b| b.i1),
        col(|b| b.r2),
        col(|b| b.r1),
    ];
    let mses = mean_sd(&runs.iter().map(|r| r.mse).collect::<Vec<_>>());
    let _ = writeln!(
        s,
        "| **mean** | {:.4} | {:.4} | {:.5} | {:.5} | {:.5} | {:.3} |",
        cols[0].0, cols[1].0, cols[2].0, cols[3].0, cols[4].0, mses.0
    );
    let _ = writeln!(
        s,
        "| **SD** | {:.4} | {:.4} | {:.5} | {:.5} | {:.5} | {:.3} |",
        cols[0].1, cols[1].1, cols[2].1, cols[3].1, cols[4].1, mses.1
    );
    s
}
