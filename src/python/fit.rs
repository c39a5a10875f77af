//! The fits: stage 1, stage 2 and a session's, without the GIL and stopped by Ctrl-C.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::model::Model;
use super::trial::Trial;
use super::{leg_of, parse_name, programme_of, subject_of, to_py, warn};
use crate::identify::TrialSeries;
use crate::identify::stage1::{self, PassiveProblem, Stage1Settings};
use crate::identify::stage2::{self, ActiveProblem, PendulumTrial, Stage2Settings};
use crate::optim::{GenerationStats, Observer, Progress};

/// Runs `fit` without the GIL, checking Ctrl-C between generations: an interrupted fit ends
/// after its generation (saving its checkpoint) and raises `KeyboardInterrupt`.
fn fit_detached<T: Send>(
    py: Python<'_>,
    label: &str,
    length: usize,
    progress: bool,
    fit: impl FnOnce(&mut dyn Observer) -> T + Send,
) -> PyResult<T> {
    let interrupt = Interrupt::default();
    let mut observer = Signals::new(label, length, progress, &interrupt);
    let result = py.detach(|| fit(&mut observer));
    observer.finish();
    interrupt.raise()?;
    Ok(result)
}

/// The Python error (`KeyboardInterrupt`) a signal handler raised during a fit, shared by
/// the observers of its stages.
#[derive(Clone, Default)]
struct Interrupt(std::sync::Arc<std::sync::Mutex<Option<PyErr>>>);

impl Interrupt {
    fn is_set(&self) -> bool {
        self.0.lock().map_or(true, |e| e.is_some())
    }

    fn set(&self, e: PyErr) {
        if let Ok(mut slot) = self.0.lock() {
            slot.get_or_insert(e);
        }
    }

    /// `Err` with the signal's exception if one was raised.
    fn raise(&self) -> PyResult<()> {
        match self.0.lock().ok().and_then(|mut e| e.take()) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// The observer of a fit from Python: an optional progress bar, and Python's signal handlers
/// run after every generation (a Ctrl-C there ends the fit).
struct Signals {
    bar: Option<Progress>,
    interrupt: Interrupt,
}

impl Signals {
    fn new(label: &str, length: usize, progress: bool, interrupt: &Interrupt) -> Self {
        Self {
            bar: progress.then(|| Progress::new(length, label)),
            interrupt: interrupt.clone(),
        }
    }

    fn finish(self) {
        if let Some(bar) = self.bar {
            bar.finish();
        }
    }
}

impl Observer for Signals {
    fn observe(&mut self, stats: &GenerationStats) {
        if let Some(bar) = &mut self.bar {
            bar.observe(stats);
        }
        if !self.interrupt.is_set()
            && let Err(e) = Python::attach(|py| py.check_signals())
        {
            self.interrupt.set(e);
        }
    }

    fn interrupted(&self) -> bool {
        self.interrupt.is_set()
    }
}

/// Stage 1 (SPEC §3.1–§3.5): the body and the fuzzy passive moment fitted to a pendulum test.
#[pyfunction]
#[pyo3(signature = (trial, *, subject=None, urdf=None, seed=1, optimizer="cmaes-lm",
    population=None, generations=None, lm_iterations=None, dynamics="rapier", dt=0.001,
    substeps=1, search_dt=None, ridge=None, friction=None, mf="tri", checkpoint=None,
    progress=true))]
#[allow(clippy::too_many_arguments)]
pub(super) fn fit_passive(
    py: Python<'_>,
    trial: &Trial,
    subject: Option<PathBuf>,
    urdf: Option<PathBuf>,
    seed: u64,
    optimizer: &str,
    population: Option<usize>,
    generations: Option<usize>,
    lm_iterations: Option<usize>,
    dynamics: &str,
    dt: f64,
    substeps: usize,
    search_dt: Option<f64>,
    ridge: Option<f64>,
    friction: Option<bool>,
    mf: &str,
    checkpoint: Option<PathBuf>,
    progress: bool,
) -> PyResult<Model> {
    let (subject, leg) = (subject_of(subject)?, leg_of(urdf)?);
    let asked = crate::model::Stage1Overrides {
        shape: Some(parse_name("mf", mf)?),
        dynamics: Some(parse_name("dynamics", dynamics)?),
        dt_s: Some(dt),
        substeps: Some(substeps),
        population,
        generations,
        search_dt_s: search_dt,
        lm_iterations,
        ridge,
        friction,
    };
    let optimizer = parse_name("optimizer", optimizer)?;
    let settings = Stage1Settings::asked(optimizer, seed, &asked).map_err(to_py)?;
    let problem =
        PassiveProblem::for_settings(TrialSeries::of(&trial.trial), &subject, leg, &settings)
            .map_err(to_py)?;
    let data = trial
        .source
        .as_ref()
        .map_or("<arrays>".into(), |p| p.display().to_string());
    let result = fit_detached(
        py,
        "stage 1 fit",
        settings.progress_length(),
        progress,
        |o| {
            stage1::fit_runs(
                &problem,
                &subject,
                &settings,
                1,
                &data,
                checkpoint.as_deref(),
                o,
            )
        },
    )?
    .map_err(to_py)?;
    Ok(Model::of(result.model(&subject)))
}

/// Stage 2 (SPEC §3.6): the active moment fitted to a stimulated trial, on `model`'s stage 1.
/// A refinement that costs stage 1's pendulum more than its allowance is raised as
/// `UserWarning`.
#[pyfunction]
#[pyo3(signature = (trial, model, *, stimulation=None, pendulum=None, passive=None,
    activation="dynamic", optimizer="lm", seed=1, subject=None, urdf=None, generations=None,
    population=None, render_iterations=None, ridge=None, rules=None, checkpoint=None,
    progress=true))]
#[allow(clippy::too_many_arguments)]
pub(super) fn fit_active(
    py: Python<'_>,
    trial: &Trial,
    model: &Model,
    stimulation: Option<&Bound<'_, PyAny>>,
    pendulum: Option<&Trial>,
    passive: Option<&str>,
    activation: &str,
    optimizer: &str,
    seed: u64,
    subject: Option<PathBuf>,
    urdf: Option<PathBuf>,
    generations: Option<usize>,
    population: Option<usize>,
    render_iterations: Option<usize>,
    ridge: Option<f64>,
    rules: Option<&str>,
    checkpoint: Option<PathBuf>,
    progress: bool,
) -> PyResult<Model> {
    let (subject, leg) = (subject_of(subject)?, leg_of(urdf)?);
    let data = trial
        .source
        .as_ref()
        .map_or("<arrays>".into(), |p| p.display().to_string());
    let (programme, source) = match stimulation {
        Some(s) => (
            programme_of("stimulation", s, trial.trial.start_s())?,
            (s.extract::<PathBuf>()).map_or("<arrays>".into(), |p| p.display().to_string()),
        ),
        None => (
            stage2::programme_of(&trial.trial).ok_or_else(|| {
                PyValueError::new_err(
                    "trial has no pulsewidth: give the programme with stimulation=",
                )
            })?,
            format!("{data} (pulsewidth, held)"),
        ),
    };
    let asked = crate::model::Stage2Overrides {
        rule_base: rules.map(|r| parse_name("rules", r)).transpose()?,
        population,
        generations,
        render_iterations,
        ridge,
        passive: passive.map(|p| parse_name("passive", p)).transpose()?,
    };
    let kind = (
        parse_name("optimizer", optimizer)?,
        parse_name("activation", activation)?,
    );
    let settings = Stage2Settings::asked(kind, seed, &asked).map_err(to_py)?;
    let stage1 = &model.file;
    let pendulum = match (settings.passive, pendulum) {
        (crate::model::PassiveFit::Held, _) => None,
        (_, Some(p)) => Some((p.trial.clone(), p.source.clone())),
        (_, None) => match PendulumTrial::stage1_trial(stage1, &Default::default()) {
            Ok((trial, path)) => Some((trial, Some(path))),
            Err(e) => {
                return Err(PyValueError::new_err(format!(
                    "pendulum: {e}: give pendulum=, or passive=\"held\""
                )));
            }
        },
    };
    let pendulum = pendulum
        .map(|(t, source)| {
            let name = source
                .as_ref()
                .map_or("<arrays>".into(), |p| p.display().to_string());
            PendulumTrial::for_model(
                TrialSeries::of(&t),
                source.as_deref(),
                stage1,
                &subject,
                &leg,
                &settings,
            )
            .map(|p| (p, name))
        })
        .transpose()
        .map_err(to_py)?;
    let problem = ActiveProblem::new(
        TrialSeries::of(&trial.trial),
        programme,
        &subject,
        leg,
        stage1,
        &settings,
    )
    .map_err(to_py)?;
    let result = fit_detached(
        py,
        "stage 2 fit",
        settings.progress_length(),
        progress,
        |o| {
            stage2::fit(
                &problem,
                pendulum.as_ref().map(|(p, name)| (p, name.as_str())),
                &subject,
                &settings,
                (&data, &source),
                checkpoint.as_deref(),
                o,
            )
        },
    )?
    .map_err(to_py)?;
    let model = result.model(stage1);
    warn(py, crate::identify::muscle::refinement_warning(&model))?;
    Ok(Model::of(model))
}

/// A session's fitting trials fitted jointly (`fesknee fit session`): stage 1, then the
/// muscle with its fatigue on every fitting FES trial and the pendulum together. What the
/// session leaves unidentified (no stage 1, fatigue not pinned) and a refinement over its
/// allowance are raised as `UserWarning`. `restarts` N fits it N times from seeds
/// `seed`…`seed + N − 1` and keeps the fit whose fitting trials score best. `passive`:
/// "refined" or "held" (stage 1's as it is), as `fit session --passive`.
#[pyfunction]
#[pyo3(signature = (path, *, fatigue=true, offsets=true, friction=true, passive="refined",
    seed=1, restarts=1, subject=None, urdf=None, checkpoint=None, progress=true))]
#[allow(clippy::too_many_arguments)]
pub(super) fn fit_session(
    py: Python<'_>,
    path: PathBuf,
    fatigue: bool,
    offsets: bool,
    friction: bool,
    passive: &str,
    seed: u64,
    restarts: u64,
    subject: Option<PathBuf>,
    urdf: Option<PathBuf>,
    checkpoint: Option<PathBuf>,
    progress: bool,
) -> PyResult<Model> {
    use crate::identify::session::{self, SessionSettings};
    let (subject, leg) = (subject_of(subject)?, leg_of(urdf)?);
    let session = crate::formats::session::Session::load(&path).map_err(to_py)?;
    let mut settings = SessionSettings {
        fatigue,
        offsets,
        restarts,
        ..SessionSettings::defaults(seed)
    };
    settings.stage1.friction = friction;
    settings.stage2.passive = parse_name("passive", passive)?;
    let interrupt = Interrupt::default();
    let model = py.detach(|| {
        session::fit(
            &session,
            &subject,
            &leg,
            &settings,
            checkpoint.as_deref(),
            &mut |label, length| {
                Box::new(Signals::new(label, length, progress, &interrupt)) as Box<dyn Observer>
            },
        )
    });
    interrupt.raise()?;
    let model = model.map_err(to_py)?;
    warn(py, crate::identify::session::warnings(&model))?;
    Ok(Model::of(model))
}
