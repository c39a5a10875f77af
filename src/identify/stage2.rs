//! Stage 2 (000 §2.8, 002 §II.C; SPEC §3.3, §3.6): the fuzzy active FES moment fitted to a
//! stimulated swinging-leg trial ([`ActiveProblem`]), by the default muscle-form fit with the
//! passive model refined ([`super::muscle`]), or by the papers' MOGA (then pruned) or GA on
//! the held stage-1 passive model; the complete model it makes.

pub use super::active_problem::{
    ActiveProblem, PRIOR_SMOOTHNESS, PriorFrame, Stage2Error, programme_of,
};
pub use super::muscle::PendulumTrial;
use crate::model::moments::activation::Activation;
use crate::model::moments::fuzzy::ActiveModel;
use crate::model::moments::passive::Passive;
use crate::model::subject::Subject;
pub use crate::model::{ActivationMode, ActiveOptimizer, Pruning, Stage2Fit, Stage2Settings};
use crate::model::{ModelFile, PassiveFit};
use crate::optim::checkpoint::CheckpointError;
use crate::optim::problem::mean_square;
use crate::optim::{GaConfig, MeanSquare, MogaConfig, Observer};
use std::path::{Path, PathBuf};

/// A finished stage-2 fit.
pub struct Stage2Result {
    pub active: ActiveModel,
    pub activation: Option<Activation>,
    /// The refined passive model (stage 1's with a correction and friction), if it was refined.
    pub passive: Option<Passive>,
    pub fit: Stage2Fit,
}

impl Stage2Result {
    /// The complete model: `stage1`'s body and passive part (with its correction and friction,
    /// if held) with this active part; a refined fit's passive model, correction and friction
    /// replace stage 1's.
    pub fn model(&self, stage1: &ModelFile) -> ModelFile {
        let passive = self.passive.clone().or_else(|| stage1.passive_model());
        ModelFile {
            passive: passive.as_ref().map(|p| p.fuzzy.clone()),
            passive_correction: passive.as_ref().and_then(|p| p.correction.clone()),
            passive_friction: passive.and_then(|p| p.friction),
            active: Some(self.active.clone()),
            activation: self.activation,
            stage2: Some(self.fit.clone()),
            ..stage1.clone()
        }
    }
}

/// Every file a fit given `checkpoint` may save, the latest part's first: the default `lm`
/// fit's polishes ([`super::muscle::checkpoint_files`]); `moga` and `ga` save only
/// `checkpoint`, the last of them.
pub fn checkpoint_files(checkpoint: &Path) -> [PathBuf; super::muscle::EMPHASES + 3] {
    super::muscle::checkpoint_files(checkpoint)
}

/// Runs the chosen optimiser. `data` and `stimulation` name the sources in the record;
/// `pendulum` is the pendulum trial a refined passive model keeps fitting. With `checkpoint`,
/// the fit saves its state as it goes ([`checkpoint_files`]) and a fit whose checkpoint exists
/// resumes from it, bit-identical to one not interrupted.
pub fn fit(
    problem: &ActiveProblem,
    pendulum: Option<(&PendulumTrial, &str)>,
    subject: &Subject,
    settings: &Stage2Settings,
    (data, stimulation): (&str, &str),
    checkpoint: Option<&Path>,
    observer: &mut dyn Observer,
) -> Result<Stage2Result, Stage2Error> {
    settings.check()?;
    let mut front = Vec::new();
    let mut pruning = None;
    let mut refined = None;
    let (mut active, activation, evaluations, history, stop) = match settings.optimizer {
        ActiveOptimizer::Lm => {
            // A refined fit corrects stage 1's fuzzy moment afresh (a correction the model
            // already has is replaced; its friction is where the fit starts).
            let uncorrected;
            let problem = if settings.passive == PassiveFit::Refined
                && problem.passive.correction.is_some()
            {
                uncorrected = problem.refined(&Passive {
                    correction: None,
                    ..problem.passive.clone()
                })?;
                &uncorrected
            } else {
                problem
            };
            let (c, out) = super::muscle::fit(
                problem,
                pendulum.map(|p| p.0),
                subject,
                settings,
                checkpoint,
                observer,
            )?;
            refined = c.release_deg.map(|release| (c.passive, release));
            (
                c.active,
                c.activation,
                out.evaluations,
                out.history,
                out.stop,
            )
        }
        ActiveOptimizer::Ga => {
            let config = GaConfig {
                population: settings.population,
                generations: settings.generations,
                seed: settings.seed,
                ..Default::default()
            };
            let out =
                crate::optim::minimise(&MeanSquare(problem), &config, &[], checkpoint, observer)?;
            let (a, s) = problem.decode(&out.best_x);
            (a, s, out.evaluations, out.history, out.stop)
        }
        ActiveOptimizer::Moga => {
            let config = MogaConfig {
                population: settings.population,
                generations: settings.generations,
                seed: settings.seed,
                ..Default::default()
            };
            let out = crate::optim::minimise_multi(problem, &config, &[], checkpoint, observer)?;
            front = out.front.iter().map(|e| [e.f[0], e.f[1]]).collect();
            let chosen = choose_from_front(
                &out.front
                    .iter()
                    .map(|e| (e.f[0], e.f[1]))
                    .collect::<Vec<_>>(),
            );
            let (a, s) = problem.decode(&out.front[chosen].x);
            (
                a,
                s,
                out.evaluations,
                out.history,
                crate::optim::StopReason::Generations,
            )
        }
    };
    if stop == crate::optim::StopReason::Interrupted || observer.interrupted() {
        let path = checkpoint.and_then(|p| checkpoint_files(p).into_iter().find(|f| f.exists()));
        return Err(CheckpointError::Interrupted { path }.into());
    }
    let passive = refined.as_ref().map_or(&problem.passive, |r| &r.0);
    let final_problem = problem.refined(passive)?;
    let mut mse = final_problem.mse(&active, activation.as_ref());
    if settings.optimizer == ActiveOptimizer::Moga {
        let rules_before = active.rules.len();
        let mean_weight = active.prune();
        let mse_after = final_problem.mse(&active, activation.as_ref());
        pruning = Some(Pruning {
            rules_before,
            rules_after: active.rules.len(),
            mean_weight,
            mse_before: mse,
            mse_after,
        });
        mse = mse_after;
    }
    super::FitError::check(mse, evaluations)?;
    let pendulum_mse = match (&refined, pendulum) {
        (Some((passive, release)), Some((p, _))) => {
            let r = p.evaluator.residuals_all(vec![super::stage1::pendulum_leg(
                &problem.body,
                passive,
                *release,
            )]);
            Some(mean_square(r[0].as_deref()))
        }
        _ => None,
    };
    Ok(Stage2Result {
        active,
        activation,
        passive: refined.map(|r| r.0),
        fit: Stage2Fit {
            settings: settings.clone(),
            data: data.to_string(),
            stimulation: stimulation.to_string(),
            mse,
            pendulum: pendulum_mse.and(pendulum.map(|p| p.1.to_string())),
            pendulum_mse,
            rest_deg: final_problem.rest.to_degrees(),
            evaluations,
            history: super::record::history(&history),
            front,
            pruning,
        },
    })
}

/// Within this fraction of the front's best MSE, the sparsest solution is chosen.
pub const FRONT_TOLERANCE: f64 = 0.10;

/// The solution taken from a Pareto front of (MSE, Σw): the smallest Σw among those whose MSE
/// is within [`FRONT_TOLERANCE`] of the best (a sparse rule base that fits nearly as well).
pub fn choose_from_front(front: &[(f64, f64)]) -> usize {
    let best = front.iter().map(|f| f.0).fold(f64::INFINITY, f64::min);
    (0..front.len())
        .filter(|&i| front[i].0 <= best * (1.0 + FRONT_TOLERANCE))
        .min_by(|&a, &b| front[a].1.total_cmp(&front[b].1))
        .unwrap_or(0)
}
