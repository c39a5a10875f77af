//! Stage 1 (000 §2.7, 001 §2.3–2.5): the five anthropometric inertia parameters and the fuzzy
//! passive viscoelasticity, fitted to a pendulum trial by simulating the leg for every
//! evaluation. Objective: MSE (deg²) between measured and simulated angles at the trial's
//! sample times (001 eq. 5).

use std::path::Path;

use rayon::prelude::*;
use serde::Serialize;

use super::{Evaluator, FitError, TrialSeries};
use crate::engine::{LegModel, LegSetup, Stepping, UrdfError};
use crate::model::ModelFile;
use crate::model::moments::MomentSet;
use crate::model::moments::friction::{COULOMB_RANGE_NM, Friction};
use crate::model::moments::fuzzy::{MfShape, PassiveModel};
use crate::model::moments::passive::Passive;
use crate::model::subject::{BodyParams, Subject};
pub use crate::model::{LM_ITERATIONS, Optimizer, SEARCH_DT_S, Stage1Fit, Stage1Settings};
use crate::optim::checkpoint::{CheckpointError, part_path, polish_path};
use crate::optim::{
    Anchored, CmaConfig, Continuing, GaConfig, Gene, LeastSquares, LmConfig, MeanSquare, Outcome,
    Problem, StopReason, polish,
};
use crate::sim::Backend;

/// Half-width of the release-angle gene's window around the first sample (deg): a measured
/// first sample carries the goniometer's noise.
pub const RELEASE_WINDOW_DEG: f64 = 3.0;

/// Output scales (Nm) tried for the start, spanning SPEC §5's range [1, 50].
pub const S3_CANDIDATES: [f64; 9] = [1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 35.0, 50.0];

/// The leg of a pendulum test: released at rest from `release_deg`, the passive moments its
/// only ones; `None` if the model is invalid.
pub fn pendulum_leg(body: &BodyParams, passive: &Passive, release_deg: f64) -> Option<LegSetup> {
    Some(LegSetup {
        body: *body,
        moments: MomentSet::new(passive.moment().ok()?.into_moments()),
        theta0: release_deg.to_radians(),
        omega0: 0.0,
    })
}

/// The identification problem: genes = [m1, m2, I1, r1, r2] ++ passive genes ++ [c (Nm), when
/// the knee's dry friction is fitted] ++ [θ0 (deg)].
#[derive(Clone)]
pub struct PassiveProblem {
    pub evaluator: Evaluator,
    pub shape: MfShape,
    genes: Vec<Gene>,
    q2: f64,
    friction: bool,
}

/// A decoded candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub body: BodyParams,
    pub passive: PassiveModel,
    /// The knee's dry friction, when fitted ([`Stage1Settings::friction`]).
    pub friction: Option<Friction>,
    pub release_deg: f64,
}

impl Candidate {
    /// The passive moment the leg feels: the fuzzy model and the friction.
    pub fn passive_model(&self) -> Passive {
        Passive {
            friction: self.friction,
            ..Passive::uncorrected(self.passive.clone())
        }
    }
}

impl PassiveProblem {
    pub fn new(
        trial: TrialSeries,
        subject: &Subject,
        leg: LegModel,
        shape: MfShape,
        dynamics: Backend,
        stepping: Stepping,
    ) -> Result<Self, UrdfError> {
        let mut genes: Vec<Gene> = subject
            .inertia_params()
            .iter()
            .map(|(_, p)| Gene::real(p.range[0], p.range[1]))
            .collect();
        genes.extend(super::genes::passive_genes(
            shape,
            trial.max_abs_angle(),
            trial.max_abs_velocity(),
        ));
        let a0 = trial.angle_deg[0];
        genes.push(Gene::real(a0 - RELEASE_WINDOW_DEG, a0 + RELEASE_WINDOW_DEG));
        Ok(Self {
            evaluator: Evaluator::new(trial, subject, leg, dynamics, stepping)?,
            shape,
            genes,
            q2: subject.segments.shank_length_m,
            friction: false,
        })
    }

    /// The same problem with the knee's dry friction `c` a gene too (before the release).
    pub fn with_friction(mut self) -> Self {
        if !self.friction {
            let [lo, hi] = COULOMB_RANGE_NM;
            let at = self.genes.len() - 1;
            self.genes.insert(at, Gene::real(lo, hi));
            self.friction = true;
        }
        self
    }

    /// The same problem without the friction gene (the papers' genes).
    pub fn without_friction(&self) -> Self {
        let mut problem = self.clone();
        if problem.friction {
            let at = problem.genes.len() - 2;
            problem.genes.remove(at);
            problem.friction = false;
        }
        problem
    }

    /// A gene vector of [`Self::without_friction`] as this problem's, without friction.
    pub fn with_no_friction(&self, x: &[f64]) -> Vec<f64> {
        let mut x = x.to_vec();
        if self.friction {
            x.insert(x.len() - 1, 0.0);
        }
        x
    }

    /// The problem of a fit with `settings` (shape, dynamics, stepping, friction).
    pub fn for_settings(
        trial: TrialSeries,
        subject: &Subject,
        leg: LegModel,
        settings: &Stage1Settings,
    ) -> Result<Self, UrdfError> {
        let problem = Self::new(
            trial,
            subject,
            leg,
            settings.shape,
            settings.dynamics,
            settings.stepping(),
        )?;
        Ok(if settings.friction {
            problem.with_friction()
        } else {
            problem
        })
    }

    /// The genes of the fuzzy passive model's membership functions and rule weights (its
    /// three scales after them excluded).
    pub fn fuzzy_genes(&self) -> std::ops::Range<usize> {
        5..self.genes.len() - 4 - usize::from(self.friction)
    }

    /// The same problem simulated at another stepping.
    pub fn with_stepping(&self, stepping: Stepping) -> Self {
        Self {
            evaluator: self.evaluator.with_stepping(stepping),
            ..self.clone()
        }
    }

    /// MSE (deg²) of one gene vector.
    pub fn mse(&self, x: &[f64]) -> f64 {
        MeanSquare(self).objective(x)
    }

    pub fn decode(&self, x: &[f64]) -> Candidate {
        let n = x.len();
        let k = usize::from(self.friction);
        Candidate {
            body: BodyParams {
                m1: x[0],
                m2: x[1],
                i1: x[2],
                r1: x[3],
                r2: x[4],
                q2: self.q2,
            },
            passive: PassiveModel::from_genes(self.shape, &x[5..n - 1 - k]),
            friction: self.friction.then(|| Friction {
                coulomb_nm: x[n - 2],
            }),
            release_deg: x[n - 1],
        }
    }

    pub fn encode(&self, c: &Candidate) -> Vec<f64> {
        let b = &c.body;
        let mut x = vec![b.m1, b.m2, b.i1, b.r1, b.r2];
        x.extend(c.passive.to_genes());
        if self.friction {
            x.push(c.friction.map_or(0.0, |f| f.coulomb_nm));
        }
        x.push(c.release_deg);
        x
    }

    /// The natural start (SPEC §3.2): nominal inertia, regular partition, weights 0.9, input
    /// scales 1/max|x| of the data, release at the first sample, and the output scale S3 of
    /// [`S3_CANDIDATES`] that fits best (nine evaluations).
    pub fn start(&self, subject: &Subject) -> Vec<f64> {
        let xs: Vec<Vec<f64>> = S3_CANDIDATES
            .iter()
            .map(|&s3| self.start_at(subject, s3))
            .collect();
        let fs = MeanSquare(self).objectives(&xs);
        let best = (0..xs.len())
            .min_by(|&a, &b| fs[a].total_cmp(&fs[b]))
            .expect("candidates");
        xs[best].clone()
    }
}

impl PassiveProblem {
    /// The natural start with output scale `s3`.
    pub fn start_at(&self, subject: &Subject, s3: f64) -> Vec<f64> {
        let t = &self.evaluator.trial;
        self.encode(&Candidate {
            body: subject.body(),
            passive: PassiveModel::regular(
                self.shape,
                1.0 / t.max_abs_angle(),
                1.0 / t.max_abs_velocity(),
                s3,
                0.9,
            ),
            friction: None,
            release_deg: t.angle_deg[0],
        })
    }
}

impl LeastSquares for PassiveProblem {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        self.evaluator.residuals_all(
            xs.iter()
                .map(|x| {
                    let c = self.decode(x);
                    pendulum_leg(&c.body, &c.passive_model(), c.release_deg)
                })
                .collect(),
        )
    }

    /// A move of the fuzzy model alone whose moments answer the base's run the same
    /// ([`MomentSet::replays`]) swings the leg the same: its residuals are the base's.
    fn moved(&self, base: (&[f64], &[f64]), xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        let inert = self.inert(base, xs);
        let to_run: Vec<Vec<f64>> = (xs.iter().zip(&inert))
            .filter(|(_, inert)| !**inert)
            .map(|(x, _)| x.clone())
            .collect();
        let mut run = self.residuals(&to_run).into_iter();
        inert
            .iter()
            .map(|&inert| {
                if inert {
                    Some(base.1.to_vec())
                } else {
                    run.next().flatten()
                }
            })
            .collect()
    }
}

impl PassiveProblem {
    /// Which of `xs`, moves of `base` (whose residuals are `base_r`), swing the leg exactly as
    /// `base` does: the same body, friction and release, and a fuzzy model that answers every
    /// call of `base`'s run with the same moment. All `false` if `base`'s run, taped, does not
    /// give `base_r` back bit for bit.
    pub fn inert(&self, (base, base_r): (&[f64], &[f64]), xs: &[Vec<f64>]) -> Vec<bool> {
        let at = self.decode(base);
        let none = vec![false; xs.len()];
        let taped = pendulum_leg(&at.body, &at.passive_model(), at.release_deg)
            .and_then(|leg| self.evaluator.predict_taped(leg));
        let Some((run, calls)) = taped else {
            return none;
        };
        let same_run = run.len() == base_r.len()
            && (run.iter().zip(&self.evaluator.trial.angle_deg))
                .zip(base_r)
                .all(|((p, m), r)| (p - m).to_bits() == r.to_bits());
        if !same_run {
            return none;
        }
        xs.par_iter()
            .map(|x| {
                let c = self.decode(x);
                c.body == at.body
                    && c.friction == at.friction
                    && c.release_deg.to_bits() == at.release_deg.to_bits()
                    && c.passive_model()
                        .moment()
                        .is_ok_and(|m| MomentSet::new(m.into_moments()).replays(&calls))
            })
            .collect()
    }
}

/// Runs the chosen optimiser; returns the best candidate and the optimiser's outcome.
pub fn fit(
    problem: &PassiveProblem,
    subject: &Subject,
    settings: &Stage1Settings,
    checkpoint: Option<&Path>,
    observer: &mut dyn crate::optim::Observer,
) -> Result<(Candidate, Outcome), FitError> {
    let cma = CmaConfig {
        population: Some(settings.population),
        max_evaluations: settings.population * settings.generations + 1,
        seed: settings.seed,
        ..Default::default()
    };
    let outcome = match settings.optimizer {
        Optimizer::Ga => {
            let config = GaConfig {
                population: settings.population,
                generations: settings.generations,
                seed: settings.seed,
                ..Default::default()
            };
            crate::optim::minimise(&MeanSquare(problem), &config, &[], checkpoint, observer)?
        }
        Optimizer::Cmaes => crate::optim::minimise_cma(
            &MeanSquare(problem),
            &cma,
            Some(&problem.start(subject)),
            checkpoint,
            observer,
        )?,
        Optimizer::CmaesLm => cmaes_lm(problem, subject, settings, checkpoint, observer)?,
    };
    if outcome.stop == StopReason::Interrupted {
        return Err(interrupted(checkpoint, settings.optimizer));
    }
    FitError::check(outcome.best_f, outcome.evaluations)?;
    Ok((problem.decode(&outcome.best_x), outcome))
}

/// `cmaes-lm`: [`search_and_polish`] on the papers' genes; with the friction, then `c` polished
/// in from 0 at that fit (Levenberg–Marquardt takes only steps that lower the MSE, so this
/// fits at least as well as the papers' genes), and a second search and polish that has `c` a
/// gene from the start; the better of the last two kept. Each alone fails somewhere: searched
/// globally, a real pendulum test fitted at 2.14 deg² against 0.520 polished in; polished in,
/// the synthetic session's friction stays near 0 (truth 0.1 Nm), its fuzzy model holding a
/// viscous stand-in, where the search with it fits 0.930 deg².
fn cmaes_lm(
    problem: &PassiveProblem,
    subject: &Subject,
    settings: &Stage1Settings,
    checkpoint: Option<&Path>,
    observer: &mut dyn crate::optim::Observer,
) -> Result<Outcome, FitError> {
    let papers = problem.without_friction();
    let alone = search_and_polish(&papers, subject, settings, checkpoint, observer)?;
    if !problem.friction || alone.stop == StopReason::Interrupted {
        return Ok(alone);
    }
    let n = problem.genes.len();
    let from = problem.with_no_friction(&alone.best_x);
    let polished_in = polish(
        &Anchored::new(
            problem,
            from.clone(),
            &vec![true; n],
            ridge_of(problem, settings),
        ),
        &LmConfig {
            max_iterations: settings.lm_iterations,
            ..Default::default()
        },
        &from,
        (alone.generations, alone.evaluations),
        checkpoint
            .map(|p| part_path(p, "friction-polish"))
            .as_deref(),
        observer,
    )?;
    if polished_in.stop == StopReason::Interrupted {
        return Ok(polished_in);
    }
    // The second search's generation 0, its start, is the one after the first's last.
    let mut after = Continuing {
        inner: observer,
        generations: polished_in.generations + 1,
        evaluations: polished_in.evaluations,
        best: polished_in.best_f,
    };
    let path = checkpoint.map(|p| part_path(p, "friction"));
    let searched = search_and_polish(problem, subject, settings, path.as_deref(), &mut after)?;
    let mut history = alone.history;
    history.extend(polished_in.history.iter().cloned());
    history.extend(searched.history.iter().map(|s| after.shift(s)));
    let (generations, evaluations) = (
        after.generations + searched.generations,
        polished_in.evaluations + searched.evaluations,
    );
    let better = if searched.stop == StopReason::Interrupted || searched.best_f < polished_in.best_f
    {
        searched
    } else {
        polished_in
    };
    Ok(Outcome {
        history,
        generations,
        evaluations,
        ..better
    })
}

/// `cmaes-lm`'s two phases: a CMA-ES search of `problem`'s genes at the search step, then the
/// LM polish of every gene from its best.
fn search_and_polish(
    problem: &PassiveProblem,
    subject: &Subject,
    settings: &Stage1Settings,
    checkpoint: Option<&Path>,
    observer: &mut dyn crate::optim::Observer,
) -> Result<Outcome, FitError> {
    let cma = CmaConfig {
        population: Some(settings.population),
        max_evaluations: settings.population * settings.generations + 1,
        seed: settings.seed,
        ..Default::default()
    };
    let search = problem.with_stepping(Stepping {
        dt: settings.search_dt_s,
        substeps: settings.substeps,
    });
    let global = crate::optim::minimise_cma(
        &MeanSquare(&search),
        &cma,
        Some(&search.start(subject)),
        checkpoint,
        observer,
    )?;
    if global.stop == StopReason::Interrupted {
        return Ok(global);
    }
    let config = LmConfig {
        max_iterations: settings.lm_iterations,
        ..Default::default()
    };
    // The polish may move every gene, the fuzzy ones at a price: a ridge towards the
    // regular partition keeps the surface where the swing does not reach it smooth.
    let regular = problem.start_at(subject, search.decode(&global.best_x).passive.s_moment);
    let n = regular.len();
    let anchored = Anchored::new(
        problem,
        regular,
        &vec![true; n],
        ridge_of(problem, settings),
    );
    let local = polish(
        &anchored,
        &config,
        &global.best_x,
        (global.generations, global.evaluations),
        checkpoint.map(polish_path).as_deref(),
        observer,
    )?;
    let mut history = global.history;
    history.extend(local.history);
    Ok(Outcome { history, ..local })
}

/// The polish's ridge on each gene: `settings.ridge` on the fuzzy model's membership functions
/// and rule weights, none elsewhere.
fn ridge_of(problem: &PassiveProblem, settings: &Stage1Settings) -> Vec<f64> {
    let fuzzy = problem.fuzzy_genes();
    (0..problem.genes.len())
        .map(|i| {
            if fuzzy.contains(&i) {
                settings.ridge
            } else {
                0.0
            }
        })
        .collect()
}

/// Where the run of `seed` keeps its checkpoint in a fit of `runs` runs given `checkpoint`:
/// `checkpoint` itself for one run, else `<stem>.seed-<seed>.json` beside it, so that a
/// resumed fit takes the runs that finished from their own (their last state) and goes on
/// with the one that was interrupted.
pub fn run_path(checkpoint: &Path, runs: u64, seed: u64) -> std::path::PathBuf {
    if runs > 1 {
        part_path(checkpoint, &format!("seed-{seed}"))
    } else {
        checkpoint.to_path_buf()
    }
}

/// Every file [`fit_runs`] given `checkpoint` may save for `runs` runs from `seed` on: each
/// run's [`checkpoint_files`] at its [`run_path`], the last run's first.
pub fn run_checkpoint_files(checkpoint: &Path, runs: u64, seed: u64) -> Vec<std::path::PathBuf> {
    (seed..seed + runs.max(1))
        .rev()
        .flat_map(|s| checkpoint_files(&run_path(checkpoint, runs, s)))
        .collect()
}

/// Every file a fit given `checkpoint` may save, its last part's first: the polish of the
/// search with friction, that search, the friction polished in, the first polish, the first
/// search (`ga` and `cmaes` save only the last). A finished fit's are removed together.
pub fn checkpoint_files(checkpoint: &Path) -> [std::path::PathBuf; 5] {
    let friction = part_path(checkpoint, "friction");
    [
        polish_path(&friction),
        friction,
        part_path(checkpoint, "friction-polish"),
        polish_path(checkpoint),
        checkpoint.to_path_buf(),
    ]
}

/// The interruption of a fit, naming the checkpoint a rerun resumes from: the latest part's
/// that began saving, if any was saved yet.
fn interrupted(checkpoint: Option<&Path>, optimizer: Optimizer) -> FitError {
    let path = checkpoint.and_then(|p| match optimizer {
        Optimizer::CmaesLm => checkpoint_files(p).into_iter().find(|f| f.exists()),
        _ => p.exists().then(|| p.to_path_buf()),
    });
    CheckpointError::Interrupted { path }.into()
}

/// The model file of a stage-1 fit.
pub fn model_file(subject: &Subject, c: &Candidate, fit: Stage1Fit) -> ModelFile {
    ModelFile {
        subject: subject.name.clone(),
        segments: Some(subject.segments.clone()),
        body: Some(c.body),
        passive: Some(c.passive.clone()),
        passive_friction: c.friction,
        stage1: Some(fit),
        ..Default::default()
    }
}

/// One run of a repeatability study (000 §3.1: the papers repeat the fit five times).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    pub seed: u64,
    pub body: BodyParams,
    pub mse: f64,
    pub evaluations: usize,
    /// Evaluations whose candidate failed to simulate (diverged, or an invalid model).
    pub failed: usize,
    /// Legs simulated ([`super::Evaluator::simulations`]): fewer than the evaluations where a
    /// Jacobian's moves were answered from the base's run.
    pub simulated: usize,
    /// Wall time of the run (s).
    pub seconds: f64,
}

/// The best of several runs and a summary of each.
pub struct Stage1Result {
    pub candidate: Candidate,
    pub fit: Stage1Fit,
    pub runs: Vec<RunSummary>,
}

impl Stage1Result {
    pub fn model(&self, subject: &Subject) -> ModelFile {
        model_file(subject, &self.candidate, self.fit.clone())
    }
}

/// Fits `runs` times with seeds `settings.seed`, `seed + 1`, … and keeps the best run (the
/// papers repeat the fit five times, 000 §3.1). `data` names the training trial in the record.
pub fn fit_runs(
    problem: &PassiveProblem,
    subject: &Subject,
    settings: &Stage1Settings,
    runs: u64,
    data: &str,
    checkpoint: Option<&Path>,
    observer: &mut dyn crate::optim::Observer,
) -> Result<Stage1Result, FitError> {
    let mut summaries = Vec::new();
    let mut best: Option<(Candidate, Stage1Fit)> = None;
    for seed in settings.seed..settings.seed + runs.max(1) {
        let settings = Stage1Settings {
            seed,
            ..settings.clone()
        };
        let run_checkpoint = checkpoint.map(|p| run_path(p, runs, seed));
        let checkpoint = run_checkpoint.as_deref();
        let started = std::time::Instant::now();
        let (failed_before, simulated_before) = (
            problem.evaluator.failures(),
            problem.evaluator.simulations(),
        );
        let (candidate, outcome) = fit(problem, subject, &settings, checkpoint, observer)?;
        summaries.push(RunSummary {
            seed,
            body: candidate.body,
            mse: outcome.best_f,
            evaluations: outcome.evaluations,
            failed: problem.evaluator.failures() - failed_before,
            simulated: problem.evaluator.simulations() - simulated_before,
            seconds: started.elapsed().as_secs_f64(),
        });
        if best.as_ref().is_none_or(|(_, f)| outcome.best_f < f.mse) {
            let fit = Stage1Fit {
                settings,
                data: data.to_string(),
                mse: outcome.best_f,
                release_deg: candidate.release_deg,
                evaluations: outcome.evaluations,
                history: super::record::history(&outcome.history),
            };
            best = Some((candidate, fit));
        }
    }
    let (candidate, fit) = best.expect("at least one run");
    Ok(Stage1Result {
        candidate,
        fit,
        runs: summaries,
    })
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
