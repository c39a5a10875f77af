//! Validation (000 §3.1): a model's MSE and largest error on a trial it was not fitted on.

use serde::Serialize;

use super::stage1::{RELEASE_WINDOW_DEG, pendulum_leg};
use super::{Evaluator, mse};
use crate::optim::problem::mean_square;

/// How well a model predicts a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Validation {
    /// deg²
    pub mse: f64,
    /// Largest |measured − predicted| (deg).
    pub max_error_deg: f64,
    /// The initial angle (deg): the release angle of a pendulum trial, the model's rest angle
    /// of an FES trial.
    pub start_deg: f64,
}

/// Predicts the pendulum trial with the fitted body and passive model. The release angle is
/// the experiment's initial condition, not a model parameter: it is found by golden-section
/// search within ±3° of the first (noisy) sample, as stage 1 does.
pub fn validate_passive(
    evaluator: &Evaluator,
    body: &crate::subject::BodyParams,
    passive: &crate::moments::fuzzy::PassiveModel,
) -> Option<Validation> {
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
    Some(measure(&evaluator.trial.angle_deg, &predicted, release_deg))
}

/// MSE and largest error of `predicted` against `measured`.
pub fn measure(measured: &[f64], predicted: &[f64], start_deg: f64) -> Validation {
    Validation {
        mse: mse(measured, predicted),
        max_error_deg: measured
            .iter()
            .zip(predicted)
            .map(|(m, p)| (m - p).abs())
            .fold(0.0, f64::max),
        start_deg,
    }
}

/// Predicts an FES trial with a complete model: from the model's own rest angle, under the
/// programme of `problem` (SPEC §3.3, 002 §III).
pub fn validate_fes(
    problem: &super::stage2::ActiveProblem,
    active: &crate::moments::fuzzy::ActiveModel,
    activation: Option<&crate::moments::activation::Activation>,
) -> Option<Validation> {
    let predicted = problem.predict(active, activation)?;
    Some(measure(
        &problem.evaluator.trial.angle_deg,
        &predicted,
        problem.rest.to_degrees(),
    ))
}
