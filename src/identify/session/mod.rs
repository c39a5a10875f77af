//! A session fit (SPEC §4.5, project extension): the complete model fitted on a session's
//! fitting trials **jointly**, with the muscle's fatigue carried from trial to trial, then
//! every trial predicted and scored.
//!
//! - Stage 1 on the session's first fitting pendulum test ([`super::stage1`]).
//! - Stage 2 on every fitting FES trial at once ([`super::muscle`]'s form, the passive model
//!   refined under the pendulum): the fitness `f` ([`crate::model::moments::fatigue`]) scales the
//!   active moment, starts each trial where the session's stimulation and rests left it
//!   ([`Schedule`]), and its parameters `f_min`, `T_fat`, `T_rec` are genes of the fit.
//!   Those the fit leaves unpinned are fitted again, drawn towards a physiological prior
//!   ([`super::muscle::fatigue_prior`]); a session that pins them is fitted once.
//! - **Each trial weighs as its own mean squared error**: trial `i`'s residuals are scaled by
//!   `√(N / (T nᵢ))` (`nᵢ` samples, `N` in all, `T` trials), so the stacked mean square is the
//!   mean of the trials' MSEs and a 200 Hz trial does not outweigh a 20 Hz one.
//! - With [`SessionSettings::restarts`], several whole fits from their own seeds, the one of
//!   the lowest mean fitting-trial MSE kept (the fit can stop in a worse optimum, which its
//!   fitting trials show; stage 1's pendulum MSE does not).

use super::active_problem::Start;
pub use super::estimates::INSEPARABLE;
use super::free_swing::free_swing;
pub use super::muscle::trial_weights;
use super::muscle::{FatiguePrior, FesTrial, MuscleProblem, PendulumTrial};
use super::noise_floor::noise_floor;
use super::schedule::Schedule;
use super::stage1::{self, PassiveProblem};
use super::stage2::{ActiveProblem, Stage2Error};
use super::validate::{Validation, predict_complete, predict_passive};
use super::{Evaluator, FitError, TrialSeries};
use crate::engine::{LegModel, UrdfError};
use crate::formats::session::{Kind, Role, Session, SessionTrial};
use crate::model::FATIGUE_ESTIMATES;
use crate::model::subject::Subject;
use crate::model::{
    ActivationMode, ActiveOptimizer, ModelFile, PassiveFit, Stage1Settings, Stage2Fit,
    Stage2Settings,
};
pub use crate::model::{Correlation, CorrelationMatrix, Estimate, SessionRecord, TrialScore};
use crate::optim::LeastSquares;
use crate::optim::Observer;
use crate::optim::checkpoint::{CheckpointError, part_path};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

mod calibration;
mod warnings;
pub use calibration::{TrialCalibration, calibrate};
pub use warnings::{NOISE_EXCESS, warnings};

/// What keeps a session from being fitted or scored.
#[derive(Debug, thiserror::Error)]
pub enum SessionFitError {
    #[error("{0}: no fitting FES trial: stage 2 needs at least one stimulated trial to fit")]
    NoFes(String),
    #[error("{0}: the model does not simulate trial `{1}`: it diverges or is invalid")]
    Failed(String, String),
    #[error(transparent)]
    Stage1(#[from] FitError),
    #[error(transparent)]
    Stage2(#[from] Stage2Error),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error("{0}")]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Setting(#[from] crate::model::SettingError),
    #[error("{0}: the model has no {1}: fit it first")]
    Incomplete(String, &'static str),
    #[error(
        "{0}: no validation FES trial to calibrate (a trial with role = \"validate\" and kind = \"fes\")"
    )]
    NothingToCalibrate(String),
    #[error("calibrating trial `{0}`: {1}")]
    Calibrate(String, super::calibrate::CalibrateError),
}

/// How a session is fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionSettings {
    pub stage1: Stage1Settings,
    /// `lm`, dynamic activation, refined passive model.
    pub stage2: Stage2Settings,
    /// Identify the muscle's fatigue and recovery (else the fitness stays 1).
    pub fatigue: bool,
    /// Zero each FES trial's sensor on its own rest (an IMU zeroed elsewhere): the offset is
    /// the median of its samples before the first pulse minus the model's rest angle. Without,
    /// the leg starts at that measured rest, read as it is ([`start_of`]).
    pub offsets: bool,
    /// Whole fits (both stages), the `k`-th with both seeds `+ k`; the model kept is the one
    /// whose fitting trials score best ([`SessionRecord::fitting_mse`]), 1 to
    /// [`MAX_RESTARTS`].
    pub restarts: u64,
}

/// [`SessionSettings::restarts`] at most.
pub const MAX_RESTARTS: u64 = 20;

/// Stage 2's Levenberg–Marquardt iterations at most in a session (`fit active`'s 15 stop a
/// session's fatigue short: on the default session its search-step phase stalls after 28,
/// and T_fat moves from 70 s to 65 s (truth 60 s), f_min from 0.287 to 0.302 (0.3), T_rec from
/// 1155 s to 1232 s (1200); the fit takes 1.5× as long).
pub const LM_ITERATIONS: usize = 40;

impl SessionSettings {
    /// `fit passive`'s stage 1 (with the knee's dry friction, fitted on a pendulum test only),
    /// `fit active`'s stage 2 (lm, dynamic activation, refined passive model) run until it
    /// stalls ([`LM_ITERATIONS`] at most), fatigue and offsets on.
    pub fn defaults(seed: u64) -> Self {
        Self {
            stage1: Stage1Settings::defaults(crate::model::Optimizer::CmaesLm, seed),
            stage2: Stage2Settings {
                generations: LM_ITERATIONS,
                ..Stage2Settings::defaults(ActiveOptimizer::Lm, ActivationMode::Dynamic, seed)
            },
            fatigue: true,
            offsets: true,
            restarts: 1,
        }
    }

    /// Stage 1's, stage 2's and the restarts' ranges.
    pub fn check(&self) -> Result<(), crate::model::SettingError> {
        self.stage1.check()?;
        self.stage2.check()?;
        if (1..=MAX_RESTARTS).contains(&self.restarts) {
            Ok(())
        } else {
            Err(crate::model::SettingError {
                setting: "restarts",
                allowed: "1 to 20",
                got: self.restarts.to_string(),
            })
        }
    }

    /// The `k`-th restart's: both stages' seeds `+ k`, one fit.
    fn restart(&self, k: u64) -> Self {
        let mut s = self.clone();
        s.stage1.seed += k;
        s.stage2.seed += k;
        s.restarts = 1;
        s
    }
}

/// The simulated angles (deg) of a session trial under a complete model whose fitness starts
/// at `fitness` (FES: under the delivered programme, started as [`start_of`] says with
/// `offsets`; pendulum: the stage-1 part from the release found near the first sample), and
/// the sensor offset (deg) it used.
pub fn predict_trial(
    model: &ModelFile,
    trial: &SessionTrial,
    (fitness, offsets): (f64, bool),
    subject: &Subject,
    leg: &LegModel,
) -> Result<(Validation, Vec<f64>, Option<f64>), SessionFitError> {
    let failed = || SessionFitError::Failed(model.subject.clone(), trial.name.clone());
    let measured = trial
        .trial
        .as_ref()
        .ok_or_else(|| SessionFitError::Incomplete(trial.name.clone(), "measured trial"))?;
    let series = TrialSeries::of(measured);
    match (trial.kind, &trial.programme) {
        (Kind::Fes, Some(programme)) => {
            let problem =
                ActiveProblem::for_model(series, programme.clone(), subject, leg.clone(), model)?;
            let problem = problem.starting(start_of(&problem, offsets));
            let (v, predicted) = predict_complete(&problem, model, fitness).ok_or_else(failed)?;
            let offset = matches!(problem.start, Start::Zeroed { .. })
                .then(|| problem.offset_deg(problem.rest));
            Ok((v, predicted, offset))
        }
        _ => {
            let (Some(body), Some(passive)) = (&model.body, model.passive_model()) else {
                return Err(SessionFitError::Incomplete(
                    model.subject.clone(),
                    "body and passive part",
                ));
            };
            let stepping = model.stage1.as_ref().map_or(
                crate::engine::Stepping {
                    dt: 0.001,
                    substeps: 1,
                },
                |f| f.settings.stepping(),
            );
            let evaluator = Evaluator::new(
                series,
                subject,
                leg.clone(),
                crate::sim::Backend::Rapier,
                stepping,
            )?;
            let (v, predicted) = predict_passive(&evaluator, body, &passive).ok_or_else(failed)?;
            Ok((v, predicted, None))
        }
    }
}

/// Every scored trial of `session` (fit and validate) under `model`, the fitness at each
/// start walked through the session's stimulation with the model's fatigue; each FES trial
/// started as [`start_of`] says with `offsets`.
pub fn score(
    model: &ModelFile,
    session: &Session,
    offsets: bool,
    subject: &Subject,
    leg: &LegModel,
) -> Result<Vec<TrialScore>, SessionFitError> {
    Ok(predict(model, session, offsets, subject, leg)?
        .into_iter()
        .map(|(s, _)| s)
        .collect())
}

/// [`score`] with each trial's predicted angles (deg) at its samples, as its sensor reads
/// them.
pub fn predict(
    model: &ModelFile,
    session: &Session,
    offsets: bool,
    subject: &Subject,
    leg: &LegModel,
) -> Result<Vec<(TrialScore, Vec<f64>)>, SessionFitError> {
    let fitness = walked_fitness(model, session);
    // The trials in parallel; the first failing one in session order is the error.
    let scored: Vec<(&SessionTrial, f64)> = session
        .trials
        .iter()
        .zip(fitness)
        .filter(|(t, _)| t.role != Role::History)
        .collect();
    let scored: Vec<Result<_, SessionFitError>> = scored
        .into_par_iter()
        .map(|(t, f)| {
            let (v, predicted, offset) = predict_trial(model, t, (f, offsets), subject, leg)?;
            let score = TrialScore {
                offset_deg: offset,
                name: t.name.clone(),
                kind: t.kind,
                role: t.role,
                start_s: t.start_s,
                fitness_start: f,
                mse: v.mse,
                max_error_deg: v.max_error_deg,
                samples: predicted.len(),
                noise_floor: t
                    .trial
                    .as_ref()
                    .and_then(|m| noise_floor(&m.time_s, &m.knee_angle_deg)),
            };
            Ok((score, predicted))
        })
        .collect();
    scored.into_iter().collect()
}

/// The fitness of `model`'s muscle at each trial's start, walked through `session`'s
/// stimulation and rests with its fatigue (1 without).
fn walked_fitness(model: &ModelFile, session: &Session) -> Vec<f64> {
    let dt = model.stage2.as_ref().map_or(0.001, |f| f.settings.dt_s);
    match (&model.fatigue, &model.activation) {
        (Some(f), Some(stage)) => Schedule::of(session).fitness_at_starts(stage, f, dt),
        _ => vec![1.0; session.trials.len()],
    }
}

/// Every file a session fit given `checkpoint` may save, the latest part's first: the
/// fatigue prior's stage 2 (`<stem>.stage2-prior.json`), stage 2's
/// ([`super::muscle::checkpoint_files`] of `<stem>.stage2.json`), then stage 1's
/// ([`stage1::checkpoint_files`] of `checkpoint`). A finished fit's are removed together.
pub fn checkpoint_files(checkpoint: &Path) -> Vec<PathBuf> {
    let mut files =
        super::muscle::checkpoint_files(&part_path(checkpoint, "stage2-prior")).to_vec();
    files.extend(super::muscle::checkpoint_files(&part_path(
        checkpoint, "stage2",
    )));
    files.extend(stage1::checkpoint_files(checkpoint));
    files
}

/// Every file a fit of `settings` given `checkpoint` may save: with several restarts each
/// keeps its [`checkpoint_files`] at `<stem>.seed-<seed>.json` ([`stage1::run_path`]), the
/// last restart's first, so a resumed fit takes the finished ones from their last state.
pub fn restart_checkpoint_files(checkpoint: &Path, settings: &SessionSettings) -> Vec<PathBuf> {
    let (n, seed) = (settings.restarts, settings.stage1.seed);
    (seed..seed + n.max(1))
        .rev()
        .flat_map(|s| checkpoint_files(&stage1::run_path(checkpoint, n, s)))
        .collect()
}

/// Fits `session`'s complete model [`SessionSettings::restarts`] times (each a whole fit,
/// with its own seeds and, given `checkpoint`, its own checkpoint
/// ([`restart_checkpoint_files`])) and keeps the one whose fitting trials score best; with
/// several, its record lists each restart's score. `progress` labels each part with its
/// restart when there are several.
pub fn fit(
    session: &Session,
    subject: &Subject,
    leg: &LegModel,
    settings: &SessionSettings,
    checkpoint: Option<&Path>,
    progress: &mut dyn FnMut(&str, usize) -> Box<dyn Observer>,
) -> Result<ModelFile, SessionFitError> {
    settings.check()?;
    let n = settings.restarts;
    let mut restarts = Vec::new();
    let mut best: Option<(ModelFile, f64)> = None;
    for k in 0..n {
        let one = settings.restart(k);
        let seed = one.stage1.seed;
        let path = checkpoint.map(|p| stage1::run_path(p, n, seed));
        let mut labelled = |label: &str, length: usize| match n {
            1 => progress(label, length),
            _ => progress(&format!("{label}, restart {} of {n}", k + 1), length),
        };
        let model = fit_one(session, subject, leg, &one, path.as_deref(), &mut labelled)?;
        let fitting_mse = (model.session.as_ref())
            .expect("a session fit records its scores")
            .fitting_mse();
        restarts.push(crate::model::Restart { seed, fitting_mse });
        if best.as_ref().is_none_or(|(_, b)| fitting_mse < *b) {
            best = Some((model, fitting_mse));
        }
    }
    let (mut model, _) = best.expect("at least one restart");
    if n > 1 {
        model.session.as_mut().expect("recorded").restarts = restarts;
    }
    Ok(model)
}

/// One fit of `session`'s complete model. `progress(label, length)` gives each stage its
/// observer. With `checkpoint`, both stages save their state as they go
/// ([`checkpoint_files`]) and a fit whose checkpoint exists resumes from it, bit-identical to
/// one not interrupted.
fn fit_one(
    session: &Session,
    subject: &Subject,
    leg: &LegModel,
    settings: &SessionSettings,
    checkpoint: Option<&Path>,
    progress: &mut dyn FnMut(&str, usize) -> Box<dyn Observer>,
) -> Result<ModelFile, SessionFitError> {
    let file = session.path.display().to_string();
    let pendulum = session
        .with_role(Role::Fit)
        .map(|(_, t)| t)
        .find(|t| t.kind == Kind::Pendulum);
    let fes: Vec<(usize, &SessionTrial)> = session
        .with_role(Role::Fit)
        .filter(|(_, t)| t.kind == Kind::Fes)
        .collect();
    if fes.is_empty() {
        return Err(SessionFitError::NoFes(file));
    }
    let measured = |t: &SessionTrial| TrialSeries::of(t.trial.as_ref().expect("checked on load"));

    // Stage 1 on the pendulum test, else on the longest free swing at the end of a fitting
    // FES trial ([`free_swing`]); without either, the subject's nominal body and a regular
    // fuzzy passive model that stage 2's correction reshapes on the FES trials.
    let swing = pendulum
        .map(|p| (measured(p), p.source.clone(), settings.stage1.clone()))
        .or_else(|| {
            fes.iter()
                .filter_map(|(_, t)| {
                    let swing = free_swing(&measured(t), t.programme.as_ref()?, subject)?;
                    let label = format!(
                        "{}: the free swing of trial `{}` from {:.2} s on",
                        session.path.display(),
                        t.name,
                        swing.start_s
                    );
                    // Its friction is not fitted: it trades with the active moment's tail
                    // (the recruitment-curve-only session's trial 1.56 → 3.30 deg²).
                    let stage1 = Stage1Settings {
                        friction: false,
                        ..settings.stage1.clone()
                    };
                    Some((swing.series, label, stage1))
                })
                .max_by(|a, b| a.0.duration_s().total_cmp(&b.0.duration_s()))
        });
    let stage1 = match swing {
        Some((series, source, stage1_settings)) => {
            let problem =
                PassiveProblem::for_settings(series, subject, leg.clone(), &stage1_settings)?;
            let mut observer = progress("stage 1 fit", stage1_settings.progress_length());
            let result = stage1::fit_runs(
                &problem,
                subject,
                &stage1_settings,
                1,
                &source,
                checkpoint,
                observer.as_mut(),
            )?;
            drop(observer);
            Some((problem, result))
        }
        None => None,
    };
    let stage1_model = match &stage1 {
        Some((_, result)) => result.model(subject),
        None => nominal_model(subject),
    };

    // Stage 2 on every fitting FES trial and the pendulum together.
    let s2 = &settings.stage2;
    let problems: Vec<ActiveProblem> = fes
        .iter()
        .map(|(_, t)| {
            let problem = ActiveProblem::new(
                measured(t),
                t.programme.clone().expect("checked on load"),
                subject,
                leg.clone(),
                &stage1_model,
                s2,
            )?;
            Ok(problem.starting(start_of(&problem, settings.offsets)))
        })
        .collect::<Result<_, Stage2Error>>()?;
    let refined = s2.passive == PassiveFit::Refined;
    let pendulum_trial = stage1
        .as_ref()
        .filter(|_| refined)
        .map(|(problem, result)| PendulumTrial {
            evaluator: problem.evaluator.with_stepping(s2.stepping()),
            release_deg: result.candidate.release_deg,
        });
    let counts: Vec<usize> = problems
        .iter()
        .map(|p| p.evaluator.trial.time_s.len())
        .chain(
            pendulum_trial
                .as_ref()
                .map(|p| p.evaluator.trial.time_s.len()),
        )
        .collect();
    let weights = trial_weights(&counts);
    let trials: Vec<FesTrial> = problems
        .iter()
        .zip(&fes)
        .zip(&weights)
        .map(|((problem, (entry, _)), &weight)| FesTrial {
            problem,
            weight,
            entry: *entry,
        })
        .collect();
    let schedule = Schedule::of(session);
    let (table, start) = MuscleProblem::with_trials(
        trials,
        (
            pendulum_trial
                .as_ref()
                .map(|p| (p, weights[weights.len() - 1])),
            refined,
        ),
        settings.fatigue.then_some(&schedule),
        subject,
        s2,
    );
    let mut observer = progress("stage 2 fit (session)", s2.progress_length());
    let stage2_checkpoint = checkpoint.map(|p| part_path(p, "stage2"));
    let (candidate, out) = super::muscle::run(
        &table,
        start.clone(),
        s2,
        stage2_checkpoint.as_deref(),
        observer.as_mut(),
    )?;
    if out.stop == crate::optim::StopReason::Interrupted || observer.interrupted() {
        return Err(interrupted(checkpoint).into());
    }
    drop(observer);
    let stage1_x = stage1.as_ref().map(|(p, r)| (p, p.encode(&r.candidate)));
    let stage1_x = || stage1_x.as_ref().map(|(p, x)| (*p, x.as_slice()));
    let mut identified =
        super::estimates::identified(stage1_x(), (&table, &start, &out.best_x, s2));
    // The fatigue parameters the data left unpinned, drawn towards the physiological prior.
    let drawn = FATIGUE_ESTIMATES
        .map(|name| settings.fatigue && identified.0.iter().any(|e| e.name == name && !e.pinned()));
    let (candidate, out) = if drawn.contains(&true) {
        let (candidate, out) =
            refit_with_fatigue_prior((&table, &start), out, drawn, s2, checkpoint, progress)?;
        identified = super::estimates::identified(stage1_x(), (&table, &start, &out.best_x, s2));
        (candidate, out)
    } else {
        (candidate, out)
    };
    let mut model = ModelFile {
        passive: Some(candidate.passive.fuzzy.clone()),
        passive_correction: candidate.passive.correction.clone(),
        passive_friction: candidate.passive.friction,
        active: Some(candidate.active.clone()),
        activation: candidate.activation,
        fatigue: candidate.fatigue,
        ..stage1_model
    };
    let scores = score(&model, session, settings.offsets, subject, leg)?;
    let fes_fit: Vec<&TrialScore> = scores
        .iter()
        .filter(|s| s.role == Role::Fit && s.kind == Kind::Fes)
        .collect();
    let mse = fes_fit.iter().map(|s| s.mse).sum::<f64>() / fes_fit.len() as f64;
    FitError::check(mse, out.evaluations)?;
    let rest = problems[0].refined(&candidate.passive)?.rest.to_degrees();
    model.stage2 = Some(Stage2Fit {
        settings: s2.clone(),
        data: file.clone(),
        stimulation: "the session's programmes".into(),
        mse,
        pendulum: pendulum_trial
            .as_ref()
            .and(model.stage1.as_ref())
            .map(|f| f.data.clone()),
        pendulum_mse: match (&pendulum_trial, pendulum) {
            (Some(_), Some(p)) => scores.iter().find(|s| s.name == p.name).map(|s| s.mse),
            (Some(p), None) => model
                .body
                .and_then(|body| predict_passive(&p.evaluator, &body, &candidate.passive))
                .map(|(v, _)| v.mse),
            (None, _) => None,
        },
        rest_deg: rest,
        evaluations: out.evaluations,
        history: super::record::history(&out.history),
        front: Vec::new(),
        pruning: None,
    });
    let (estimates, correlated, correlations) = identified;
    model.session = Some(SessionRecord {
        file,
        trials: scores,
        estimates,
        correlated,
        correlations,
        restarts: Vec::new(),
        fatigue_prior: (FATIGUE_ESTIMATES.iter().zip(drawn))
            .filter(|&(_, d)| d)
            .map(|(n, _)| n.to_string())
            .collect(),
    });
    Ok(model)
}

/// A fit interrupted (Ctrl-C), naming the latest checkpoint file it saved.
fn interrupted(checkpoint: Option<&Path>) -> CheckpointError {
    let path = checkpoint.and_then(|p| checkpoint_files(p).into_iter().find(|f| f.exists()));
    CheckpointError::Interrupted { path }
}

/// Stage 2 again from the first fit `first` of `table` (its ridges towards `start`), the
/// fatigue parameters `drawn` set to the prior's centre and drawn towards it
/// ([`FatiguePrior`]): the candidate, and one outcome of both runs.
fn refit_with_fatigue_prior(
    (table, start): (&MuscleProblem<'_>, &[f64]),
    first: crate::optim::Outcome,
    drawn: [bool; 3],
    s2: &Stage2Settings,
    checkpoint: Option<&Path>,
    progress: &mut dyn FnMut(&str, usize) -> Box<dyn Observer>,
) -> Result<(super::muscle::MuscleCandidate, crate::optim::Outcome), SessionFitError> {
    let sum_of_squares: f64 = table.residuals(std::slice::from_ref(&first.best_x))[0]
        .as_ref()
        .map_or(0.0, |r| r.iter().map(|v| v * v).sum());
    let prior = FatiguePrior::new(drawn, sum_of_squares);
    let from = table.at_centre(&first.best_x, &prior);
    let mut observer = progress("stage 2 fit (session, fatigue prior)", s2.progress_length());
    let (candidate, again) = super::muscle::run_from(
        &table.with_fatigue_prior(prior),
        (start.to_vec(), &from),
        s2,
        checkpoint.map(|p| part_path(p, "stage2-prior")).as_deref(),
        observer.as_mut(),
    )?;
    if again.stop == crate::optim::StopReason::Interrupted || observer.interrupted() {
        return Err(interrupted(checkpoint).into());
    }
    let mut history = first.history;
    history.extend(again.history.iter().cloned());
    let evaluations = first.evaluations + again.evaluations;
    let out = crate::optim::Outcome {
        history,
        evaluations,
        ..again
    };
    Ok((candidate, out))
}

/// Where a session's FES trial starts: from the model's rest with its sensor zeroed on the
/// trial's measured rest with `offsets`, else from that measured rest, read as it is (SPEC
/// §4.5); from the model's rest when the trial has no [`MIN_REST_SAMPLES`] before its first
/// pulse.
///
/// [`MIN_REST_SAMPLES`]: super::active_problem::MIN_REST_SAMPLES
pub fn start_of(problem: &ActiveProblem, offsets: bool) -> Start {
    match problem.measured_rest_deg() {
        Some(measured_deg) if offsets => Start::Zeroed { measured_deg },
        Some(measured_deg) => Start::MeasuredRest { measured_deg },
        None => Start::ModelRest,
    }
}

/// The stage-1 model of a session without a pendulum test: the subject's nominal body (not
/// identified) and the regular fuzzy passive partition of SPEC §3.2 at 1 Nm over ±90° and
/// ±300 deg/s, which stage 2's correction reshapes where the FES trials swing.
fn nominal_model(subject: &Subject) -> ModelFile {
    use crate::model::moments::fuzzy::{MfShape, PassiveModel};
    ModelFile {
        subject: subject.name.clone(),
        segments: Some(subject.segments.clone()),
        body: Some(subject.body()),
        passive: Some(PassiveModel::regular(
            MfShape::Tri,
            1.0 / 90.0,
            1.0 / 300.0,
            1.0,
            1.0,
        )),
        ..Default::default()
    }
}
