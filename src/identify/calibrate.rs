//! Calibration (project extension, SPEC §4.5): what a lab does at the start of a trial with a
//! short probe. Only the muscle's current state — its fitness, a strength scale on the active
//! moment that then tires and recovers as the model's fatigue says — and the angle sensor's
//! offset are fitted, on the trial's first `S` seconds; the model then predicts the rest, and
//! only the samples after `S` are scored.

use rayon::prelude::*;
use serde::Serialize;

use super::stage2::{ActiveProblem, Stage2Error};
use super::validate::{Protocol, ValidateError, Validation, measure, predict_complete};
use super::{TrialSeries, mse};
use crate::engine::LegModel;
use crate::formats::stimulation::PulseTrain;
use crate::formats::trial::Trial;
use crate::model::ModelFile;
use crate::model::subject::Subject;
use crate::optim::{Gene, GenerationStats, LeastSquares, LmConfig, polish_approximate};

/// The fitness (strength scale) a calibration searches.
pub const FITNESS_RANGE: [f64; 2] = [0.05, 1.5];
/// The sensor offset a calibration searches (deg).
pub const OFFSET_RANGE_DEG: [f64; 2] = [-15.0, 15.0];
/// Samples the probe needs at least.
const MIN_PROBE_SAMPLES: usize = 10;

/// What a calibration found and how the model then predicts the rest of the trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Calibration {
    /// The probe's length (s): samples up to it were fitted, the later ones scored.
    pub probe_s: f64,
    /// The muscle's fitness at the trial's start.
    pub fitness: f64,
    /// The sensor's offset (deg): measured = true + offset.
    pub offset_deg: f64,
    /// MSE (deg²) on the probe.
    pub probe_mse: f64,
    /// The rest of the trial (t > probe_s) only.
    pub rest: Validation,
    pub rest_samples: usize,
}

/// Why a calibration cannot run.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error(
        "calibration probe must be between {min} s (its first {MIN_PROBE_SAMPLES} samples) and the trial's length {max:.2} s, got {got} s"
    )]
    Probe { got: f64, min: f64, max: f64 },
    #[error(
        "the trial has {samples} samples: a calibration needs {MIN_PROBE_SAMPLES} in the probe and more after it"
    )]
    TooShort { samples: usize },
    #[error(
        "calibration needs a stimulated trial (a programme): a pendulum test has no muscle state"
    )]
    Unstimulated,
    #[error(
        "the calibration probe (the first {probe_s:.2} s) holds no pulse, the first is at {first_pulse_s:.2} s: the probe must reach into the stimulation"
    )]
    ProbeUnstimulated { probe_s: f64, first_pulse_s: f64 },
    #[error(transparent)]
    Validate(#[from] ValidateError),
}

/// The probe's problem: genes fitness and offset.
struct Probe<'a> {
    problem: &'a ActiveProblem,
    model: &'a ModelFile,
    genes: [Gene; 2],
}

/// The angles a sensor offset by `offset_deg` measures of `model`'s leg on `problem`'s trial,
/// its muscle starting at `fitness`.
fn predict(
    problem: &ActiveProblem,
    model: &ModelFile,
    fitness: f64,
    offset_deg: f64,
) -> Option<Vec<f64>> {
    let (_, predicted) = predict_complete(problem, model, fitness)?;
    Some(predicted.into_iter().map(|p| p + offset_deg).collect())
}

impl LeastSquares for Probe<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        let measured = &self.problem.evaluator.trial.angle_deg;
        xs.par_iter()
            .map(|x| {
                let p = predict(self.problem, self.model, x[0], x[1])?;
                Some(p.iter().zip(measured).map(|(p, m)| p - m).collect())
            })
            .collect()
    }
}

/// The muscle's state and the sensor's offset a probe shows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MuscleState {
    /// The muscle's fitness at the probe's start.
    pub fitness: f64,
    /// The sensor's offset (deg): measured = true + offset.
    pub offset_deg: f64,
    /// MSE (deg²) on the probe.
    pub probe_mse: f64,
}

/// Fits the muscle's fitness and the sensor's offset of `model` to the whole of `probe`, a
/// stimulated trial under `programme` (a probe of its own, or a trial's first seconds).
pub fn fit_state(
    model: &ModelFile,
    probe: TrialSeries,
    programme: PulseTrain,
    subject: &Subject,
    leg: LegModel,
) -> Result<MuscleState, CalibrateError> {
    if probe.time_s.len() < MIN_PROBE_SAMPLES {
        return Err(CalibrateError::TooShort {
            samples: probe.time_s.len(),
        });
    }
    let problem =
        ActiveProblem::for_model(probe, programme, subject, leg, model).map_err(|e| match e {
            Stage2Error::NoPulseInTrial {
                first_pulse_s,
                trial_s,
            } => CalibrateError::ProbeUnstimulated {
                probe_s: trial_s,
                first_pulse_s,
            },
            e => CalibrateError::Validate(e.into()),
        })?;
    let genes = [
        Gene::real(FITNESS_RANGE[0], FITNESS_RANGE[1]),
        Gene::real(OFFSET_RANGE_DEG[0], OFFSET_RANGE_DEG[1]),
    ];
    let probe = Probe {
        problem: &problem,
        model,
        genes,
    };
    // The Jacobians on the search step (as the fit's).
    let search = ActiveProblem::settings_of(model)
        .map_err(|e| CalibrateError::Validate(e.into()))?
        .search_stepping();
    let searching = problem.with_stepping(search);
    let config = LmConfig {
        max_iterations: 30,
        ..Default::default()
    };
    let out = polish_approximate(
        (
            &probe,
            &Probe {
                problem: &searching,
                model,
                genes,
            },
        ),
        &config,
        &[1.0, 0.0],
        (0, 0),
        None,
        &mut |_: &GenerationStats| {},
    )
    .map_err(|_| ValidateError::Failed)?;
    let x = out.best_x;
    let predicted = predict(&problem, model, x[0], x[1]).ok_or(ValidateError::Failed)?;
    Ok(MuscleState {
        fitness: x[0],
        offset_deg: x[1],
        probe_mse: mse(&problem.evaluator.trial.angle_deg, &predicted),
    })
}

/// Calibrates `model` on the first `probe_s` seconds of the FES `trial` under `programme`
/// (default: the trial's pulsewidth column), then scores its prediction of the rest.
pub fn calibrate(
    model: &ModelFile,
    trial: &Trial,
    programme: Option<PulseTrain>,
    probe_s: f64,
    subject: &Subject,
    leg: LegModel,
) -> Result<Calibration, CalibrateError> {
    let series = TrialSeries::of(trial);
    let programme = programme
        .or_else(|| PulseTrain::of_trial(trial))
        .ok_or(CalibrateError::Unstimulated)?;
    let end = series.time_s.last().copied().unwrap_or(0.0);
    if series.time_s.len() <= MIN_PROBE_SAMPLES {
        return Err(CalibrateError::TooShort {
            samples: series.time_s.len(),
        });
    }
    let min = series.time_s[MIN_PROBE_SAMPLES - 1];
    if !(probe_s.is_finite() && probe_s >= min && probe_s < end) {
        return Err(CalibrateError::Probe {
            got: probe_s,
            min,
            max: end,
        });
    }
    let n = series.time_s.partition_point(|&t| t <= probe_s);
    let probe_series = TrialSeries {
        time_s: series.time_s[..n].to_vec(),
        angle_deg: series.angle_deg[..n].to_vec(),
    };
    let state = fit_state(model, probe_series, programme.clone(), subject, leg.clone())?;
    let full = ActiveProblem::for_model(series, programme, subject, leg, model)
        .map_err(|e| CalibrateError::Validate(e.into()))?;
    let predicted =
        predict(&full, model, state.fitness, state.offset_deg).ok_or(ValidateError::Failed)?;
    let measured = &full.evaluator.trial.angle_deg;
    let rest = measure(
        Protocol::Fes,
        &measured[n..],
        &predicted[n..],
        full.rest.to_degrees(),
    );
    Ok(Calibration {
        probe_s,
        fitness: state.fitness,
        offset_deg: state.offset_deg,
        probe_mse: state.probe_mse,
        rest,
        rest_samples: measured.len() - n,
    })
}
