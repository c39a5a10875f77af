//! Calibration (project extension, SPEC §4.5): what a lab does at the start of a trial with a
//! short probe. Only the muscle's current state — its fitness, a strength scale on the active
//! moment that then tires and recovers as the model's fatigue says — and the angle sensor's
//! offset are fitted, on the trial's first `S` seconds; the model then predicts the rest, and
//! only the samples after `S` are scored.
//!
//! The fatigue time `T_fat` too (project extension), when the model's session did not pin it
//! ([`SessionRecord::unpinned_fatigue`]: a session of short bursts, or a recruitment curve
//! alone) and the probe shows it. Without it, the fitness such a model predicts under long
//! stimulation is not identified. Fitted beside the state on the probe's first two thirds (on
//! the search step: this is a test), it must predict the last third better than the state
//! alone, beyond chance (the
//! Diebold–Mariano test at 5 %) and by a tenth of that MSE; then, fitted on the whole probe,
//! it is kept if the probe pins it (inside its range, a standard error ([`Uncertainty`]) at
//! most half its value: the session's rule for a pinned parameter). A probe of continuous
//! stimulation shows how fast the muscle tires; one of a few short bursts seldom does, and its
//! state is fitted alone (from the first part's).
//!
//! [`SessionRecord::unpinned_fatigue`]: crate::model::SessionRecord::unpinned_fatigue

use rayon::prelude::*;
use serde::Serialize;

use super::stage2::{ActiveProblem, Stage2Error};
use super::validate::{Protocol, ValidateError, Validation, measure, predict_complete};
use super::{TrialSeries, mse};
use crate::engine::LegModel;
use crate::formats::stimulation::PulseTrain;
use crate::formats::trial::Trial;
use crate::model::moments::fatigue;
use crate::model::subject::Subject;
use crate::model::{FATIGUE_ESTIMATES, ModelFile};
use crate::optim::{
    Gene, GenerationStats, LeastSquares, LmConfig, Uncertainty, long_run_variance, polish,
    polish_approximate,
};

/// The fitness (strength scale) a calibration searches.
pub const FITNESS_RANGE: [f64; 2] = [0.05, 1.5];
/// The sensor offset a calibration searches (deg).
pub const OFFSET_RANGE_DEG: [f64; 2] = [-15.0, 15.0];
/// Samples the probe needs at least.
const MIN_PROBE_SAMPLES: usize = 10;
/// The fraction of the probe a fitted fatigue time is first fitted on; the rest tests it.
const HELD_OUT: f64 = 2.0 / 3.0;
/// The one-sided 5 % point of the standard normal.
const DM_CRITICAL: f64 = 1.645;
/// How much better (a fraction of its MSE) a fitted fatigue time must predict the probe's
/// held-out third than the state alone: the rest of a trial lasts minutes, where the two
/// part far more than over those seconds, so a gain the user would not notice there is not
/// evidence enough.
const MARGIN: f64 = 0.1;

/// What a calibration found and how the model then predicts the rest of the trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Calibration {
    /// The probe's length (s): samples up to it were fitted, the later ones scored.
    pub probe_s: f64,
    /// The muscle's fitness at the trial's start.
    pub fitness: f64,
    /// The sensor's offset (deg): measured = true + offset.
    pub offset_deg: f64,
    /// The fatigue time `T_fat` (s) the probe pinned, when the session did not (the module's
    /// doc); the rest is predicted with it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fatigue_time_s: Option<f64>,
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

/// The probe's problem: genes fitness and offset, then `T_fat` when it is fitted.
struct Probe<'a> {
    problem: &'a ActiveProblem,
    model: &'a ModelFile,
    genes: &'a [Gene],
}

/// Whether a calibration of `model` may fit its fatigue time: the model tires, and its
/// session left `T_fat` unpinned.
fn may_fit_fatigue_time(model: &ModelFile) -> bool {
    model.fatigue.is_some()
        && model
            .session
            .as_ref()
            .is_some_and(|s| s.unpinned_fatigue().contains(&FATIGUE_ESTIMATES[1]))
}

/// `model` with the fatigue time `fatigue_time_s` (unchanged without one).
fn with_fatigue_time(model: &ModelFile, fatigue_time_s: Option<f64>) -> ModelFile {
    let mut model = model.clone();
    if let (Some(f), Some(t)) = (model.fatigue.as_mut(), fatigue_time_s) {
        f.fatigue_time_s = t;
    }
    model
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
        self.genes
    }

    fn residuals(&self, xs: &[Vec<f64>]) -> Vec<Option<Vec<f64>>> {
        let measured = &self.problem.evaluator.trial.angle_deg;
        xs.par_iter()
            .map(|x| {
                let p = match x.get(2) {
                    Some(&t) => predict(
                        self.problem,
                        &with_fatigue_time(self.model, Some(t)),
                        x[0],
                        x[1],
                    ),
                    None => predict(self.problem, self.model, x[0], x[1]),
                }?;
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
    /// The fatigue time `T_fat` (s) the probe pinned, when the model's session did not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fatigue_time_s: Option<f64>,
    /// MSE (deg²) on the probe.
    pub probe_mse: f64,
}

impl MuscleState {
    /// `model` as the probe found it: with the fatigue time it pinned, if any (the fitness is
    /// a state: it is where a prediction starts).
    pub fn model(&self, model: &ModelFile) -> ModelFile {
        with_fatigue_time(model, self.fatigue_time_s)
    }
}

/// Fits the muscle's fitness and the sensor's offset of `model` to the whole of `probe`, a
/// stimulated trial under `programme` (a probe of its own, or a trial's first seconds), and
/// its fatigue time where the module's doc says.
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
    // Where the probe's first part ends: enough samples on either side to test.
    let all = probe.time_s.len();
    let n = probe
        .time_s
        .partition_point(|&t| t <= probe.time_s[all - 1] * HELD_OUT);
    let head = TrialSeries {
        time_s: probe.time_s[..n].to_vec(),
        angle_deg: probe.angle_deg[..n].to_vec(),
    };
    let on = |series| {
        ActiveProblem::for_model(series, programme.clone(), subject, leg.clone(), model).map_err(
            |e| match e {
                Stage2Error::NoPulseInTrial {
                    first_pulse_s,
                    trial_s,
                } => CalibrateError::ProbeUnstimulated {
                    probe_s: trial_s,
                    first_pulse_s,
                },
                e => CalibrateError::Validate(e.into()),
            },
        )
    };
    let problem = on(probe)?;
    let state = [
        Gene::real(FITNESS_RANGE[0], FITNESS_RANGE[1]),
        Gene::real(OFFSET_RANGE_DEG[0], OFFSET_RANGE_DEG[1]),
    ];
    // The probe's first part, when a fatigue time may be tested on the rest (a part without a
    // pulse cannot say how the muscle tires).
    let tested = n >= MIN_PROBE_SAMPLES && all - n >= MIN_PROBE_SAMPLES;
    let head = match model.fatigue {
        Some(f) if tested && may_fit_fatigue_time(model) => on(head).ok().map(|h| (f, h)),
        _ => None,
    };
    let x = match head {
        None => fit(&problem, model, &state, &[1.0, 0.0])?,
        Some((f, head)) => {
            let [lo, hi] = fatigue::RANGES[1].1;
            let genes = [state[0], state[1], Gene::real(lo, hi)];
            // Each fitted on the probe's first part, then asked to predict the rest of it; a
            // test, so on the search step (4 × cheaper).
            let search = search_stepping(model)?;
            let (head, coarse) = (head.with_stepping(search), problem.with_stepping(search));
            let without = fit_on(&head, None, model, &state, &[1.0, 0.0])?;
            let t0 = f.fatigue_time_s.clamp(lo, hi);
            let with = fit_on(&head, None, model, &genes, &[without[0], without[1], t0])?;
            let errors = |x: &[f64]| -> Option<Vec<f64>> {
                let p = predict(
                    &coarse,
                    &with_fatigue_time(model, x.get(2).copied()),
                    x[0],
                    x[1],
                )?;
                let measured = &coarse.evaluator.trial.angle_deg[n..];
                Some(p[n..].iter().zip(measured).map(|(p, m)| p - m).collect())
            };
            let better = match (errors(&without), errors(&with)) {
                (Some(a), Some(b)) => predicts_better(&a, &b),
                _ => false,
            };
            let kept = if better {
                Some(fit(&problem, model, &genes, &with)?)
            } else {
                None
            };
            let whole = Probe {
                problem: &problem,
                model,
                genes: &genes,
            };
            match kept.filter(|x| pins_fatigue_time(&whole, x)) {
                Some(x) => x,
                None => fit(&problem, model, &state, &without)?,
            }
        }
    };
    let predicted = predict(
        &problem,
        &with_fatigue_time(model, x.get(2).copied()),
        x[0],
        x[1],
    )
    .ok_or(ValidateError::Failed)?;
    Ok(MuscleState {
        fitness: x[0],
        offset_deg: x[1],
        fatigue_time_s: x.get(2).copied(),
        probe_mse: mse(&problem.evaluator.trial.angle_deg, &predicted),
    })
}

/// The search step of `model`'s fit.
fn search_stepping(model: &ModelFile) -> Result<crate::engine::Stepping, CalibrateError> {
    Ok(ActiveProblem::settings_of(model)
        .map_err(|e| CalibrateError::Validate(e.into()))?
        .search_stepping())
}

/// A probe's Levenberg–Marquardt.
fn config() -> LmConfig {
    LmConfig {
        max_iterations: 30,
        ..Default::default()
    }
}

/// Levenberg–Marquardt on `genes` of `model` on `problem`'s trial from `start`, its
/// Jacobians on `jacobians` (the same trial on a coarser step) if given, else on `problem`.
fn fit_on(
    problem: &ActiveProblem,
    jacobians: Option<&ActiveProblem>,
    model: &ModelFile,
    genes: &[Gene],
    start: &[f64],
) -> Result<Vec<f64>, CalibrateError> {
    let probe = |problem| Probe {
        problem,
        model,
        genes,
    };
    let observer = &mut |_: &GenerationStats| {};
    let out = match jacobians {
        Some(coarse) => polish_approximate(
            (&probe(problem), &probe(coarse)),
            &config(),
            start,
            (0, 0),
            None,
            observer,
        ),
        None => polish(&probe(problem), &config(), start, (0, 0), None, observer),
    }
    .map_err(|_| ValidateError::Failed)?;
    Ok(out.best_x)
}

/// [`fit_on`] with the Jacobians on the search step (as the fit's).
fn fit(
    problem: &ActiveProblem,
    model: &ModelFile,
    genes: &[Gene],
    start: &[f64],
) -> Result<Vec<f64>, CalibrateError> {
    let searching = problem.with_stepping(search_stepping(model)?);
    fit_on(problem, Some(&searching), model, genes, start)
}

/// What a calibration says of the fatigue time, for a line of text: nothing, unless the probe
/// pinned one the model's session had not.
pub fn fatigue_time_note(fatigue_time_s: Option<f64>) -> String {
    fatigue_time_s.map_or(String::new(), |t| {
        format!(", fatigue time T_fat {t:.1} s (the session did not pin it, the probe did)")
    })
}

/// Whether the errors `b` of one prediction are smaller than the errors `a` of another beyond
/// chance: the Diebold–Mariano test (Diebold & Mariano 1995), one-sided at 5 %, on the loss
/// differences `d_t = a_t² − b_t²`: `d̄ / √(σ²_LR / m) > 1.645`, with `σ²_LR` robust to their
/// correlation from sample to sample ([`long_run_variance`]).
fn predicts_better(a: &[f64], b: &[f64]) -> bool {
    let d: Vec<f64> = a.iter().zip(b).map(|(a, b)| a * a - b * b).collect();
    let m = d.len() as f64;
    let mean = d.iter().sum::<f64>() / m;
    let se = (long_run_variance(&d) / m).sqrt();
    let loss = a.iter().map(|a| a * a).sum::<f64>() / m;
    mean > DM_CRITICAL * se && mean >= MARGIN * loss
}

/// Whether the probe pins `T_fat` (gene 2) at `x`: inside its range, its standard error at
/// most half its value ([`crate::model::Estimate::pinned`], the session's rule).
fn pins_fatigue_time(probe: &Probe<'_>, x: &[f64]) -> bool {
    const STEP: f64 = 1e-3;
    Uncertainty::at(probe, x, STEP).is_some_and(|u| {
        crate::model::Estimate {
            name: FATIGUE_ESTIMATES[1].into(),
            value: x[2],
            std_error: u.std_error(2),
            white_std_error: 0.0,
            at_bound: super::session::at_bound(probe, x, 2),
        }
        .pinned()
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
    let predicted = predict(&full, &state.model(model), state.fitness, state.offset_deg)
        .ok_or(ValidateError::Failed)?;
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
        fatigue_time_s: state.fatigue_time_s,
        probe_mse: state.probe_mse,
        rest,
        rest_samples: measured.len() - n,
    })
}
