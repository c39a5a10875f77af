//! Validation (000 §3.1): a model's MSE and largest error on a trial it was not fitted on.

use serde::Serialize;

use super::stage1::RELEASE_WINDOW_DEG;
use super::{PassiveEvaluator, mse};

/// How well a model predicts a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Validation {
    /// deg²
    pub mse: f64,
    /// Largest |measured − predicted| (deg).
    pub max_error_deg: f64,
    /// The release angle used (deg).
    pub release_deg: f64,
}

/// Predicts the pendulum trial with the fitted body and passive model. The release angle is
/// the experiment's initial condition, not a model parameter: it is found by golden-section
/// search within ±3° of the first (noisy) sample, as stage 1 does.
pub fn validate_passive(
    evaluator: &PassiveEvaluator,
    body: &crate::subject::BodyParams,
    passive: &crate::moments::fuzzy::PassiveModel,
) -> Option<Validation> {
    let a0 = evaluator.trial.angle_deg[0];
    let f = |r: f64| evaluator.mse(body, passive, r);
    let (mut lo, mut hi) = (a0 - RELEASE_WINDOW_DEG, a0 + RELEASE_WINDOW_DEG);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..30 {
        let (c, d) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if f(c) < f(d) {
            hi = d;
        } else {
            lo = c;
        }
    }
    let release_deg = 0.5 * (lo + hi);
    let predicted = evaluator.predict(body, passive, release_deg)?;
    let measured = &evaluator.trial.angle_deg;
    Some(Validation {
        mse: mse(measured, &predicted),
        max_error_deg: measured
            .iter()
            .zip(&predicted)
            .map(|(m, p)| (m - p).abs())
            .fold(0.0, f64::max),
        release_deg,
    })
}
