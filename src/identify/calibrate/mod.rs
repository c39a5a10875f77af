//! Calibration (project extension, SPEC §4.5): what a lab does at the start of a trial with a
//! short probe. Only the muscle's current state — its fitness, a strength scale on the active
//! moment that then tires and recovers as the model's fatigue says — and the angle sensor's
//! offset are fitted, on the trial's first `S` seconds; the model then predicts the rest, and
//! only the samples after `S` are scored.
//!
//! The fatigue's `f_min` and `T_fat` too (project extension), those the model's session did
//! not pin ([`SessionRecord::unpinned_fatigue`]: a session of short bursts, or a recruitment
//! curve alone), when the probe shows them. Without them, the fitness such a model predicts
//! under long stimulation is not identified. Fitted beside the state on the probe's first two
//! thirds (on the search step: this is a test), they must predict the last third better than
//! the state alone, beyond chance (the Diebold–Mariano test at 5 %) and by a tenth of that
//! MSE; then they are fitted on the whole probe and kept. A probe of continuous stimulation
//! shows how fast the muscle tires; one of a few short bursts seldom does, and its state is
//! fitted alone (from the first part's). The two are not asked to be pinned one by one: a
//! probe of seconds sees the start of the decline, whose rate `(f_min − f) a/T_fat` they
//! trade, and it is that decline, tested on the held-out third, that the rest is predicted
//! with.
//!
//! The fit is local, so where it starts matters: at the sensor offset the trial's rest shows
//! and, of the fitness the model expects ([`Expected`]) and a grid ([`FITNESS_GRID`]), the one
//! whose prediction fits the probe best.
//!
//! [`SessionRecord::unpinned_fatigue`]: crate::model::SessionRecord::unpinned_fatigue

use rayon::prelude::*;
use serde::Serialize;

mod start;
use start::best_start;
pub use start::{Expected, FITNESS_GRID, fresh_at_rest};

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
    Gene, GenerationStats, LeastSquares, LmConfig, long_run_variance, polish, polish_approximate,
};

/// The fitness (strength scale) a calibration searches.
pub const FITNESS_RANGE: [f64; 2] = [0.05, 1.5];
/// The sensor offset a calibration searches (deg).
pub const OFFSET_RANGE_DEG: [f64; 2] = [-15.0, 15.0];
/// Samples the probe needs at least.
const MIN_PROBE_SAMPLES: usize = 10;
/// The fraction of the probe fatigue parameters are first fitted on; the rest tests them.
const HELD_OUT: f64 = 2.0 / 3.0;
/// The one-sided 5 % point of the standard normal.
const DM_CRITICAL: f64 = 1.645;
/// How much better (a fraction of its MSE) fitted fatigue parameters must predict the probe's
/// held-out third than the state alone: the rest of a trial lasts minutes, where the two
/// part far more than over those seconds, so a gain the user would not notice there is not
/// evidence enough.
const MARGIN: f64 = 0.1;

/// What a calibration found and how the model then predicts the rest of the trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Calibration {
    /// The probe's length (s): samples up to it were fitted, the later ones scored.
    pub probe_s: f64,
    /// The muscle's state and the sensor's offset found on the probe.
    #[serde(flatten)]
    pub state: MuscleState,
    /// The rest of the trial (t > probe_s) only.
    pub rest: Validation,
    pub rest_samples: usize,
}

impl Calibration {
    /// What the calibration found and scored, as a line of text.
    pub fn summary(&self) -> String {
        format!(
            "calibrated on the first {} s ({}; probe MSE {:.4} deg²): the rest (t > {} s, {} samples) {}, max error {:.3}°",
            self.probe_s,
            self.state.summary(),
            self.state.probe_mse,
            self.probe_s,
            self.rest_samples,
            self.rest.mse_text(),
            self.rest.max_error_deg
        )
    }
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
    #[error(
        "the state a calibration starts from must be finite: fitness {fitness}, sensor offset {offset_deg}°"
    )]
    NotFinite { fitness: f64, offset_deg: f64 },
    #[error(transparent)]
    Validate(#[from] ValidateError),
}

/// The probe's problem: genes fitness and offset, then the fatigue parameters it fits
/// (`fatigue`, indices into [`fatigue::RANGES`]).
struct Probe<'a> {
    problem: &'a ActiveProblem,
    model: &'a ModelFile,
    genes: &'a [Gene],
    fatigue: &'a [usize],
}

/// The fatigue parameters a calibration of `model` may fit (indices into
/// [`fatigue::RANGES`]): of `f_min` and `T_fat`, those its session left unpinned, when the
/// model tires. `T_rec` is not among them: a probe under stimulation shows the muscle tiring,
/// hardly recovering.
fn refittable(model: &ModelFile) -> Vec<usize> {
    match (&model.fatigue, &model.session) {
        (Some(_), Some(s)) => {
            let unpinned = s.unpinned_fatigue();
            (0..2)
                .filter(|&i| unpinned.contains(&FATIGUE_ESTIMATES[i]))
                .collect()
        }
        _ => Vec::new(),
    }
}

/// `model` with its fatigue parameters `fatigue` (indices into [`fatigue::RANGES`]) set to
/// `values`.
fn with_fatigue(model: &ModelFile, fatigue: &[usize], values: &[f64]) -> ModelFile {
    let mut model = model.clone();
    if let Some(f) = model.fatigue.as_mut() {
        let mut p = f.to_array();
        for (&i, &v) in fatigue.iter().zip(values) {
            p[i] = v;
        }
        *f = fatigue::Fatigue::from_array(p);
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
                let p = if self.fatigue.is_empty() {
                    predict(self.problem, self.model, x[0], x[1])
                } else {
                    let model = with_fatigue(self.model, self.fatigue, &x[2..]);
                    predict(self.problem, &model, x[0], x[1])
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
    /// The fatigue's least fitness `f_min` fitted on the probe, where the model's session did
    /// not pin it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_fitness: Option<f64>,
    /// The fatigue time `T_fat` (s) fitted on the probe, where the model's session did not pin
    /// it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fatigue_time_s: Option<f64>,
    /// MSE (deg²) on the probe.
    pub probe_mse: f64,
}

impl MuscleState {
    /// The state as text: `fitness 0.964, sensor offset -0.62°`, and the fatigue parameters
    /// fitted on the probe, if any.
    pub fn summary(&self) -> String {
        format!(
            "fitness {:.3}, sensor offset {:+.2}°{}",
            self.fitness,
            self.offset_deg,
            fatigue_note(self)
        )
    }

    /// What ended on a bound of its range, as a warning: the probe did not show it (a probe
    /// whose pulses barely pass the recruitment threshold does not show the fitness, say), and
    /// the rest is predicted with the bound. `None` when nothing did.
    pub fn bound_warning(&self) -> Option<String> {
        let [f, t] = [0, 1].map(|i| fatigue::RANGES[i].1);
        let fitted = [
            ("fitness", Some(self.fitness), FITNESS_RANGE),
            (
                "sensor offset (deg)",
                Some(self.offset_deg),
                OFFSET_RANGE_DEG,
            ),
            ("fatigue f_min", self.min_fitness, f),
            ("fatigue T_fat (s)", self.fatigue_time_s, t),
        ];
        let at: Vec<String> = fitted
            .into_iter()
            .filter_map(|(name, v, [lo, hi])| {
                let v = v?;
                let slack = 1e-6 * (hi - lo);
                let bound = [lo, hi].into_iter().find(|b| (v - b).abs() <= slack)?;
                Some(format!("{name} at {bound} (range {lo}–{hi})"))
            })
            .collect();
        (!at.is_empty()).then(|| {
            format!(
                "the calibration ended on a bound: {}; the probe does not show it, and the rest is predicted with the bound",
                at.join(", ")
            )
        })
    }

    /// `model` as the probe found it: with the fatigue parameters fitted on it, if any (the
    /// fitness is a state: it is where a prediction starts).
    pub fn model(&self, model: &ModelFile) -> ModelFile {
        let (fitted, values): (Vec<usize>, Vec<f64>) = [self.min_fitness, self.fatigue_time_s]
            .into_iter()
            .enumerate()
            .filter_map(|(i, v)| Some((i, v?)))
            .unzip();
        with_fatigue(model, &fitted, &values)
    }
}

/// Fits the muscle's fitness and the sensor's offset of `model` to the whole of `probe`, a
/// stimulated trial under `programme` (a probe of its own, or a trial's first seconds), and
/// the fatigue parameters the module's doc says; from a fresh muscle, the sensor zeroed on
/// the probe's rest ([`fresh_at_rest`]).
pub fn fit_state(
    model: &ModelFile,
    probe: TrialSeries,
    programme: PulseTrain,
    subject: &Subject,
    leg: LegModel,
) -> Result<MuscleState, CalibrateError> {
    let expected = fresh_at_rest(model, &probe, &programme, (subject, &leg));
    fit_state_from(model, probe, programme, (subject, leg), expected)
}

/// [`fit_state`] from the state `expected`: its sensor offset, and of [`FITNESS_GRID`] and
/// its fitness the one whose prediction fits the probe best.
pub fn fit_state_from(
    model: &ModelFile,
    probe: TrialSeries,
    programme: PulseTrain,
    (subject, leg): (&Subject, LegModel),
    expected: Expected,
) -> Result<MuscleState, CalibrateError> {
    if !(expected.fitness.is_finite() && expected.offset_deg.is_finite()) {
        return Err(CalibrateError::NotFinite {
            fitness: expected.fitness,
            offset_deg: expected.offset_deg,
        });
    }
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
    let from = best_start(&problem, model, expected)?.genes();
    let state = [
        Gene::real(FITNESS_RANGE[0], FITNESS_RANGE[1]),
        Gene::real(OFFSET_RANGE_DEG[0], OFFSET_RANGE_DEG[1]),
    ];
    // The probe's first part, when fatigue parameters may be tested on the rest (a part
    // without a pulse cannot say how the muscle tires).
    let tested = n >= MIN_PROBE_SAMPLES && all - n >= MIN_PROBE_SAMPLES;
    let fitted = refittable(model);
    let head = match &model.fatigue {
        Some(f) if tested && !fitted.is_empty() => on(head).ok().map(|h| (f.to_array(), h)),
        _ => None,
    };
    let (x, fitted) = match head {
        None => (fit(&problem, model, &state, &[], &from)?, Vec::new()),
        Some((current, head)) => {
            let ranges: Vec<[f64; 2]> = fitted.iter().map(|&i| fatigue::RANGES[i].1).collect();
            let genes: Vec<Gene> = (state.iter().copied())
                .chain(ranges.iter().map(|&[lo, hi]| Gene::real(lo, hi)))
                .collect();
            // Each fitted on the probe's first part, then asked to predict the rest of it; a
            // test, so on the search step (4 × cheaper).
            let search = search_stepping(model)?;
            let (head, coarse) = (head.with_stepping(search), problem.with_stepping(search));
            let without = fit_on(&head, None, model, &state, &[], &from)?;
            let start: Vec<f64> = (without.iter().copied())
                .chain((fitted.iter().zip(&ranges)).map(|(&i, &[lo, hi])| current[i].clamp(lo, hi)))
                .collect();
            let with = fit_on(&head, None, model, &genes, &fitted, &start)?;
            let errors = |x: &[f64], fatigue: &[usize]| -> Option<Vec<f64>> {
                let p = predict(&coarse, &with_fatigue(model, fatigue, &x[2..]), x[0], x[1])?;
                let measured = &coarse.evaluator.trial.angle_deg[n..];
                Some(p[n..].iter().zip(measured).map(|(p, m)| p - m).collect())
            };
            let better = match (errors(&without, &[]), errors(&with, &fitted)) {
                (Some(a), Some(b)) => predicts_better(&a, &b),
                _ => false,
            };
            if better {
                (fit(&problem, model, &genes, &fitted, &with)?, fitted)
            } else {
                (fit(&problem, model, &state, &[], &without)?, Vec::new())
            }
        }
    };
    let calibrated = with_fatigue(model, &fitted, &x[2..]);
    let predicted = predict(&problem, &calibrated, x[0], x[1]).ok_or(ValidateError::Failed)?;
    let refitted = |i| fitted.iter().position(|&f| f == i).map(|g| x[2 + g]);
    Ok(MuscleState {
        fitness: x[0],
        offset_deg: x[1],
        min_fitness: refitted(0),
        fatigue_time_s: refitted(1),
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
    fatigue: &[usize],
    start: &[f64],
) -> Result<Vec<f64>, CalibrateError> {
    let probe = |problem| Probe {
        problem,
        model,
        genes,
        fatigue,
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
    fatigue: &[usize],
    start: &[f64],
) -> Result<Vec<f64>, CalibrateError> {
    let searching = problem.with_stepping(search_stepping(model)?);
    fit_on(problem, Some(&searching), model, genes, fatigue, start)
}

/// What a calibration says of the fatigue, for a line of text: nothing, unless parameters
/// the model's session had not pinned were fitted on the probe.
fn fatigue_note(state: &MuscleState) -> String {
    let parts: Vec<String> = [
        (state.min_fitness).map(|f| format!("least fitness f_min {f:.3}")),
        (state.fatigue_time_s).map(|t| format!("fatigue time T_fat {t:.1} s")),
    ]
    .into_iter()
    .flatten()
    .collect();
    if parts.is_empty() {
        String::new()
    } else {
        format!(
            ", {} (the session had not pinned them; fitted on the probe)",
            parts.join(", ")
        )
    }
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

/// Calibrates `model` on the first `probe_s` seconds of the FES `trial` under `programme`
/// (default: the trial's pulsewidth column), then scores its prediction of the rest; from
/// [`fresh_at_rest`] and [`FITNESS_GRID`] ([`fit_state_from`]).
pub fn calibrate(
    model: &ModelFile,
    trial: &Trial,
    programme: Option<PulseTrain>,
    probe_s: f64,
    subject: &Subject,
    leg: LegModel,
) -> Result<Calibration, CalibrateError> {
    let programme = programme
        .or_else(|| PulseTrain::of_trial(trial))
        .ok_or(CalibrateError::Unstimulated)?;
    let expected = fresh_at_rest(model, &TrialSeries::of(trial), &programme, (subject, &leg));
    calibrate_from(
        model,
        (trial, Some(programme)),
        probe_s,
        (subject, leg),
        expected,
    )
}

/// [`calibrate`] from the state `expected` ([`fit_state_from`]).
pub fn calibrate_from(
    model: &ModelFile,
    (trial, programme): (&Trial, Option<PulseTrain>),
    probe_s: f64,
    (subject, leg): (&Subject, LegModel),
    expected: Expected,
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
    let state = fit_state_from(
        model,
        probe_series,
        programme.clone(),
        (subject, leg.clone()),
        expected,
    )?;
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
    )
    .with_noise_floor(&full.evaluator.trial.time_s[n..], &measured[n..]);
    Ok(Calibration {
        probe_s,
        state,
        rest,
        rest_samples: measured.len() - n,
    })
}
