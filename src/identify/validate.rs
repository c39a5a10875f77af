//! Validation (000 §3.1): a model's MSE and largest error on a trial it was not fitted on.

use serde::Serialize;

use super::stage1::{RELEASE_WINDOW_DEG, pendulum_leg};
use super::{Evaluator, mse};
use crate::optim::problem::mean_square;

/// Which test a validation simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Released at rest within ±3° of the first sample.
    Pendulum,
    /// From the model's own rest angle under the delivered programme.
    Fes,
}

/// How well a model predicts a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Validation {
    pub protocol: Protocol,
    /// deg²
    pub mse: f64,
    /// Largest |measured − predicted| (deg).
    pub max_error_deg: f64,
    /// The initial angle (deg): the release angle of a pendulum trial, the model's rest angle
    /// of an FES trial.
    pub start_deg: f64,
    /// deg²: the MSE the trial's sensor noise alone would give, over the samples scored
    /// ([`super::noise_floor`]), when a whole trial is validated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_floor: Option<f64>,
}

impl Validation {
    /// The same with the noise floor of the scored samples (`time_s`, `measured`).
    pub fn with_noise_floor(self, time_s: &[f64], measured: &[f64]) -> Self {
        Self {
            noise_floor: super::noise_floor::noise_floor(time_s, measured),
            ..self
        }
    }

    /// `MSE … deg²`, with the noise floor when there is one.
    pub fn mse_text(&self) -> String {
        match self.noise_floor {
            Some(f) => format!(
                "MSE {:.4} deg² (noise floor {})",
                self.mse,
                super::noise_floor::text(f)
            ),
            None => format!("MSE {:.4} deg²", self.mse),
        }
    }
}

/// Predicts the pendulum trial with the fitted body and passive model. The release angle is
/// the experiment's initial condition, not a model parameter: it is found by golden-section
/// search within ±3° of the first (noisy) sample, as stage 1 does.
pub fn validate_passive(
    evaluator: &Evaluator,
    body: &crate::model::subject::BodyParams,
    passive: &crate::model::moments::passive::Passive,
) -> Option<Validation> {
    predict_passive(evaluator, body, passive).map(|(v, _)| v)
}

/// [`validate_passive`] with the predicted angles (deg) at the trial's samples.
pub fn predict_passive(
    evaluator: &Evaluator,
    body: &crate::model::subject::BodyParams,
    passive: &crate::model::moments::passive::Passive,
) -> Option<(Validation, Vec<f64>)> {
    let a0 = evaluator.trial.angle_deg[0];
    let (mut lo, mut hi) = (a0 - RELEASE_WINDOW_DEG, a0 + RELEASE_WINDOW_DEG);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..30 {
        let (c, d) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let r = evaluator.residuals_all(vec![
            pendulum_leg(body, passive, c),
            pendulum_leg(body, passive, d),
        ]);
        if mean_square(r[0].as_deref()) < mean_square(r[1].as_deref()) {
            hi = d;
        } else {
            lo = c;
        }
    }
    let release_deg = 0.5 * (lo + hi);
    let predicted = evaluator.predict(pendulum_leg(body, passive, release_deg)?)?;
    let v = measure(
        Protocol::Pendulum,
        &evaluator.trial.angle_deg,
        &predicted,
        release_deg,
    );
    Some((v, predicted))
}

/// MSE and largest error of `predicted` against `measured`.
pub fn measure(
    protocol: Protocol,
    measured: &[f64],
    predicted: &[f64],
    start_deg: f64,
) -> Validation {
    Validation {
        protocol,
        mse: mse(measured, predicted),
        max_error_deg: measured
            .iter()
            .zip(predicted)
            .map(|(m, p)| (m - p).abs())
            .fold(0.0, f64::max),
        start_deg,
        noise_floor: None,
    }
}

/// Predicts an FES trial with a complete model: from the model's own rest angle, under the
/// programme of `problem` (SPEC §3.3, 002 §III).
pub fn validate_fes(
    problem: &super::stage2::ActiveProblem,
    active: &crate::model::moments::fuzzy::ActiveModel,
    activation: Option<&crate::model::moments::activation::Activation>,
) -> Option<Validation> {
    predict_fes(problem, active, activation).map(|(v, _)| v)
}

/// [`validate_fes`] with the predicted angles (deg) at the trial's samples.
pub fn predict_fes(
    problem: &super::stage2::ActiveProblem,
    active: &crate::model::moments::fuzzy::ActiveModel,
    activation: Option<&crate::model::moments::activation::Activation>,
) -> Option<(Validation, Vec<f64>)> {
    fes_validation(problem, problem.predict(active, activation)?)
}

/// The validation of `predicted` on `problem`'s FES trial, from its start.
fn fes_validation(
    problem: &super::stage2::ActiveProblem,
    predicted: Vec<f64>,
) -> Option<(Validation, Vec<f64>)> {
    let v = measure(
        Protocol::Fes,
        &problem.evaluator.trial.angle_deg,
        &predicted,
        problem.start_deg(),
    );
    Some((v, predicted))
}

/// An FES trial under a complete model file whose muscle starts the trial at `fitness` (1:
/// fresh; it tires and recovers with the model's fatigue, if it has one), read by the sensor
/// [`ActiveProblem::start`](super::stage2::ActiveProblem::start) describes.
pub fn predict_complete(
    problem: &super::stage2::ActiveProblem,
    file: &crate::model::ModelFile,
    fitness: f64,
) -> Option<(Validation, Vec<f64>)> {
    let moment = file
        .active
        .as_ref()?
        .knee_moment(file.activation.as_ref())
        .ok()?;
    let moment =
        crate::model::moments::fatigue::Fatigued::new(Box::new(moment), file.fatigue, fitness);
    let leg = problem.leg_with(&problem.passive, Box::new(moment))?;
    let offset = problem.offset_deg(leg.theta0);
    let mut predicted = problem.evaluator.predict(leg)?;
    if offset != 0.0 {
        predicted.iter_mut().for_each(|p| *p += offset);
    }
    fes_validation(problem, predicted)
}

/// What keeps a model from being validated on a trial.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    #[error("{0}: the model has no stage-1 fit (body, passive model and settings)")]
    NoStage1(String),
    #[error(transparent)]
    Stage2(#[from] super::stage2::Stage2Error),
    #[error(transparent)]
    Urdf(#[from] crate::engine::UrdfError),
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error("the model does not simulate this trial: it diverges or is invalid")]
    Failed,
}

/// A model file on a trial: an FES trial when there is a programme (given, or the trial's
/// pulsewidth column held between samples), which the complete model simulates from its own
/// rest angle; otherwise a pendulum trial, which the stage-1 part simulates from the release.
pub fn validate_model(
    file: &crate::model::ModelFile,
    trial: &crate::formats::trial::Trial,
    programme: Option<crate::formats::stimulation::PulseTrain>,
    subject: &crate::model::subject::Subject,
    leg: crate::engine::LegModel,
) -> Result<Validation, ValidateError> {
    Ok(predict_model(file, trial, programme, subject, leg)?.0)
}

/// [`validate_model`] with the predicted angles (deg) at the trial's samples.
pub fn predict_model(
    file: &crate::model::ModelFile,
    trial: &crate::formats::trial::Trial,
    programme: Option<crate::formats::stimulation::PulseTrain>,
    subject: &crate::model::subject::Subject,
    leg: crate::engine::LegModel,
) -> Result<(Validation, Vec<f64>), ValidateError> {
    let (v, predicted) = predict_trial(file, trial, programme, subject, leg)?;
    Ok((
        v.with_noise_floor(&trial.time_s, &trial.knee_angle_deg),
        predicted,
    ))
}

/// [`predict_model`] without the noise floor.
fn predict_trial(
    file: &crate::model::ModelFile,
    trial: &crate::formats::trial::Trial,
    programme: Option<crate::formats::stimulation::PulseTrain>,
    subject: &crate::model::subject::Subject,
    leg: crate::engine::LegModel,
) -> Result<(Validation, Vec<f64>), ValidateError> {
    let series = super::TrialSeries::of(trial);
    if let Some(programme) = programme.or_else(|| super::stage2::programme_of(trial)) {
        let problem =
            super::stage2::ActiveProblem::for_model(series, programme, subject, leg, file)?;
        // A muscle that tires starts the trial fresh.
        return predict_complete(&problem, file, 1.0).ok_or(ValidateError::Failed);
    }
    let (Some(body), Some(passive), Some(fit)) = (&file.body, file.passive_model(), &file.stage1)
    else {
        return Err(ValidateError::NoStage1(file.subject.clone()));
    };
    file.check_subject(subject)?;
    let evaluator = Evaluator::new(
        series,
        subject,
        leg,
        fit.settings.dynamics,
        fit.settings.stepping(),
    )?;
    predict_passive(&evaluator, body, &passive).ok_or(ValidateError::Failed)
}
