//! A session's validation trials calibrated (project extension, issue 20): each FES trial's
//! probe fitted from the state the session expects of it — the fitness its stimulation and
//! rests left the muscle at, the sensor zeroed on the trial's rest
//! ([`crate::identify::calibrate::Expected`]) — and its rest scored calibrated and
//! uncalibrated over the same samples (t > S), so the two compare.

use super::{SessionFitError, predict_trial, walked_fitness};
use crate::engine::LegModel;
use crate::formats::session::{Kind, Role, Session};
use crate::identify::calibrate::{Calibration, Expected, calibrate_from};
use crate::identify::validate::{Protocol, Validation, measure};
use crate::model::ModelFile;
use crate::model::subject::Subject;
use rayon::prelude::*;
use serde::Serialize;

/// A session's validation FES trial calibrated on its first seconds.
#[derive(Debug, Clone, Serialize)]
pub struct TrialCalibration {
    pub name: String,
    /// Seconds from the session's start.
    pub start_s: f64,
    /// What the session expects of the trial: where the calibration starts, and what the
    /// uncalibrated prediction runs with.
    pub expected: Expected,
    /// The uncalibrated prediction (the session's score) over the calibrated one's samples.
    pub uncalibrated_rest: Validation,
    pub calibration: Calibration,
}

/// Every validation FES trial of `session` under `model`, calibrated on its first `probe_s`
/// seconds from the state the session expects of it ([`TrialCalibration`]); uncalibrated,
/// each trial starts as [`super::score`]'s do with `offsets`.
pub fn calibrate(
    model: &ModelFile,
    session: &Session,
    probe_s: f64,
    offsets: bool,
    (subject, leg): (&Subject, &LegModel),
) -> Result<Vec<TrialCalibration>, SessionFitError> {
    let trials: Vec<_> = session
        .trials
        .iter()
        .zip(walked_fitness(model, session))
        .filter(|(t, _)| t.role == Role::Validate && t.kind == Kind::Fes)
        .collect();
    if trials.is_empty() {
        return Err(SessionFitError::NothingToCalibrate(
            session.path.display().to_string(),
        ));
    }
    let calibrated: Vec<Result<TrialCalibration, SessionFitError>> = trials
        .into_par_iter()
        .map(|(t, fitness)| {
            let measured = t.trial.as_ref().expect("a scored trial is read on load");
            let (_, predicted, offset) = predict_trial(model, t, (fitness, offsets), subject, leg)?;
            let expected = Expected {
                fitness,
                offset_deg: offset.unwrap_or(0.0),
            };
            let calibration = calibrate_from(
                model,
                (measured, t.programme.clone()),
                probe_s,
                (subject, leg.clone()),
                expected,
            )
            .map_err(|e| SessionFitError::Calibrate(t.name.clone(), e))?;
            let n = measured.time_s.partition_point(|&s| s <= probe_s);
            let angle = &measured.knee_angle_deg;
            let uncalibrated_rest = measure(
                Protocol::Fes,
                &angle[n..],
                &predicted[n..],
                calibration.rest.start_deg,
            )
            .with_noise_floor(&measured.time_s[n..], &angle[n..]);
            Ok(TrialCalibration {
                name: t.name.clone(),
                start_s: t.start_s,
                expected,
                uncalibrated_rest,
                calibration,
            })
        })
        .collect();
    calibrated.into_iter().collect()
}
