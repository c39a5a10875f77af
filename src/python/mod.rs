//! The Python extension module `fesknee._fesknee` (feature `python`; built by maturin from the
//! repository's `pyproject.toml`). It wraps the library's own entry points, so a fit from
//! Python is the command line's fit: trials from arrays or lab files, the two stages and the
//! session fit (the GIL released, Ctrl-C honoured between generations, a checkpoint kept to
//! resume from), and a model that simulates, validates, saves and steps. The Python package
//! around it (`src/python/fesknee/`) holds its docstrings' type stubs.

use std::path::{Path, PathBuf};

use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::engine::LegModel;
use crate::identify::TrialSeries;
use crate::identify::stage1::{self, PassiveProblem, Stage1Settings};
use crate::identify::stage2::{self, ActiveProblem, PendulumTrial, Stage2Settings};
use crate::model::{ModelFile, SettingError};
use crate::moments::{KneeState, MomentSet};
use crate::optim::{GenerationStats, Observer, Progress};
use crate::stimulation::PulseTrain;
use crate::subject::Subject;

/// The subject file the command line reads by default (`scenes/subjects/s1.toml`).
const DEFAULT_SUBJECT: &str = include_str!("../../scenes/subjects/s1.toml");
/// The leg the command line reads by default (`urdf/leg.urdf`).
const DEFAULT_URDF: &str = include_str!("../../urdf/leg.urdf");

/// A library error as a Python exception with the library's message and its causes: `OSError`
/// when a file could not be read or written, else `ValueError`.
fn to_py(e: impl std::error::Error + 'static) -> PyErr {
    let (io, message) = to_py_send(e);
    from_send(io, message)
}

/// The message of `e` and its causes (those it does not quote already), fit settings named
/// by their keywords here.
fn to_py_message(e: &(dyn std::error::Error + 'static)) -> String {
    let mut message = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !message.contains(&text) {
            message = format!("{message}: {text}");
        }
        cause = c.source();
    }
    match find::<SettingError>(e) {
        Some(s) => message.replace(&s.to_string(), &in_python_words(s)),
        None => message,
    }
}

/// The first error of type `T` in `e`'s chain.
fn find<'a, T: std::error::Error + 'static>(
    e: &'a (dyn std::error::Error + 'static),
) -> Option<&'a T> {
    let mut cause = Some(e);
    while let Some(c) = cause {
        if let Some(t) = c.downcast_ref::<T>() {
            return Some(t);
        }
        cause = c.source();
    }
    None
}

/// A fit setting's error named by the keyword that sets it here.
fn in_python_words(e: &SettingError) -> String {
    let keyword = match e.setting {
        "dt_s" => "dt",
        "search_dt_s" => "search_dt",
        "rule_base" => "rules",
        other => other,
    };
    SettingError {
        setting: keyword,
        ..e.clone()
    }
    .to_string()
}

/// One of a library enum's names (`"cmaes-lm"`, `"refined"`…), as its files spell it.
fn parse_name<T: serde::de::DeserializeOwned>(argument: &str, value: &str) -> PyResult<T> {
    serde_json::from_value(serde_json::Value::String(value.into()))
        .map_err(|e| PyValueError::new_err(format!("{argument}: {e}")))
}

/// A 1-D array of numbers (a NumPy array of any numeric type, a list…) for `argument`.
fn array(argument: &str, value: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let array: PyArrayLike1<'_, f64, AllowTypeChange> = value.extract().map_err(|e| {
        PyValueError::new_err(format!("{argument}: not a 1-D array of numbers ({e})"))
    })?;
    Ok(array.as_array().to_vec())
}

fn subject_of(path: Option<PathBuf>) -> PyResult<Subject> {
    match path {
        Some(p) => Subject::load(&p).map_err(to_py),
        None => {
            Subject::from_toml(DEFAULT_SUBJECT, Path::new("scenes/subjects/s1.toml")).map_err(to_py)
        }
    }
}

fn leg_of(path: Option<PathBuf>) -> PyResult<LegModel> {
    match path {
        Some(p) => LegModel::load(&p).map_err(to_py),
        None => LegModel::from_str(DEFAULT_URDF, Path::new("urdf/leg.urdf")).map_err(to_py),
    }
}

/// A pulsewidth programme given as `argument`: a CSV file's path, or `(time_s,
/// pulsewidth_us)` arrays held between samples (checked as a trial's columns are).
fn programme_of(argument: &str, value: &Bound<'_, PyAny>) -> PyResult<PulseTrain> {
    if let Ok(path) = value.extract::<PathBuf>() {
        return PulseTrain::load_csv(&path).map_err(to_py);
    }
    let (time, pw): (Bound<'_, PyAny>, Bound<'_, PyAny>) = value.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "{argument}: a programme CSV's path or a (time_s, pulsewidth_us) pair of arrays"
        ))
    })?;
    let (time, pw) = (
        array(&format!("{argument} time"), &time)?,
        array(&format!("{argument} pulsewidth"), &pw)?,
    );
    let zeros = vec![0.0; time.len()];
    let checked = crate::trial::Trial::from_arrays(time, zeros, Some(pw))
        .map_err(|e| array_error(&format!("{argument} "), e))?;
    let pw = checked.pulsewidth_us.unwrap_or_default();
    Ok(PulseTrain::hold(&checked.time_s, &pw))
}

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

/// A measured trial: sample times (s), knee angles (deg, SPEC §1: 0 hanging, extension
/// positive) and, for an FES trial, the pulsewidth delivered (µs).
#[pyclass(module = "fesknee", frozen)]
pub struct Trial {
    trial: crate::trial::Trial,
    /// The file it was read from.
    source: Option<PathBuf>,
}

#[pymethods]
impl Trial {
    #[new]
    #[pyo3(signature = (time, angle, pulsewidth=None))]
    fn new(
        time: &Bound<'_, PyAny>,
        angle: &Bound<'_, PyAny>,
        pulsewidth: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let trial = crate::trial::Trial::from_arrays(
            array("time", time)?,
            array("angle", angle)?,
            pulsewidth.map(|p| array("pulsewidth", p)).transpose()?,
        )
        .map_err(|e| array_error("", e))?;
        Ok(Self {
            trial,
            source: None,
        })
    }

    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.trial.time_s)
    }

    #[getter]
    fn angle<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.trial.knee_angle_deg)
    }

    #[getter]
    fn pulsewidth<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.trial
            .pulsewidth_us
            .as_ref()
            .map(|p| PyArray1::from_slice(py, p))
    }

    #[getter]
    fn source(&self) -> Option<PathBuf> {
        self.source.clone()
    }

    fn __len__(&self) -> usize {
        self.trial.len()
    }

    fn __repr__(&self) -> String {
        let t = &self.trial.time_s;
        format!(
            "Trial({} samples, {:.3}–{:.3} s{}{})",
            t.len(),
            t[0],
            t[t.len() - 1],
            if self.trial.pulsewidth_us.is_some() {
                ", stimulated"
            } else {
                ""
            },
            self.source
                .as_ref()
                .map_or(String::new(), |p| format!(", from {}", p.display()))
        )
    }

    /// The trial as the CSV a trial file holds.
    fn to_csv(&self) -> String {
        self.trial.to_csv()
    }
}

/// An array error naming the Python argument: `prefix` (e.g. `"programme "`) and the column's
/// argument, `time`, `angle` or `pulsewidth`.
fn array_error(prefix: &str, e: crate::trial::ArrayError) -> PyErr {
    let argument = match e.column {
        crate::trial::TIME => "time",
        crate::trial::ANGLE => "angle",
        _ => "pulsewidth",
    };
    let at = e.index.map_or(String::new(), |i| format!("[{i}]"));
    let reason = e.reason.replace(crate::trial::TIME, "time");
    PyValueError::new_err(format!("{prefix}{argument}{at}: {reason}"))
}

/// Reads a trial file: CSV, OpenSim `.mot`/`.sto`, MATLAB `.mat` or C3D, with the import
/// options of `fesknee import`.
#[pyfunction]
#[pyo3(signature = (path, *, angle=None, analog=None, time=None, pulsewidth=None,
    angle_from="vertical", flexion_positive=false, radians=false))]
#[allow(clippy::too_many_arguments)]
fn read_trial(
    path: PathBuf,
    angle: Option<String>,
    analog: Option<String>,
    time: Option<String>,
    pulsewidth: Option<String>,
    angle_from: &str,
    flexion_positive: bool,
    radians: bool,
) -> PyResult<Trial> {
    use crate::import::{AngleFrom, ImportOptions};
    let angle_from = match angle_from {
        "vertical" => AngleFrom::Vertical,
        "horizontal" => AngleFrom::Horizontal,
        other => {
            return Err(PyValueError::new_err(format!(
                "angle_from must be \"vertical\" or \"horizontal\", got {other:?}"
            )));
        }
    };
    let options = ImportOptions {
        angle,
        analog,
        time,
        pulsewidth,
        angle_from,
        flexion_positive,
        radians,
    };
    let trial = crate::import::load_trial(&path, &options).map_err(to_py)?;
    Ok(Trial {
        trial,
        source: Some(path),
    })
}

/// Stage 1 (SPEC §3.1–§3.5): the body and the fuzzy passive moment fitted to a pendulum test.
#[pyfunction]
#[pyo3(signature = (trial, *, subject=None, urdf=None, seed=1, optimizer="cmaes-lm",
    population=None, generations=None, lm_iterations=None, dynamics="rapier", dt=0.001,
    substeps=1, search_dt=None, ridge=None, mf="tri", checkpoint=None, progress=true))]
#[allow(clippy::too_many_arguments)]
fn fit_passive(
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
#[pyfunction]
#[pyo3(signature = (trial, model, *, stimulation=None, pendulum=None, passive=None,
    activation="dynamic", optimizer="lm", seed=1, subject=None, urdf=None, generations=None,
    population=None, render_iterations=None, ridge=None, rules=None, progress=true))]
#[allow(clippy::too_many_arguments)]
fn fit_active(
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
    progress: bool,
) -> PyResult<Model> {
    let (subject, leg) = (subject_of(subject)?, leg_of(urdf)?);
    let data = trial
        .source
        .as_ref()
        .map_or("<arrays>".into(), |p| p.display().to_string());
    let (programme, source) = match stimulation {
        Some(s) => (
            programme_of("stimulation", s)?,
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
        (_, None) => {
            let path = stage1.stage1.as_ref().map(|f| PathBuf::from(&f.data));
            match path.filter(|p| p.is_file()) {
                Some(p) => Some((
                    crate::import::load_trial(&p, &Default::default()).map_err(to_py)?,
                    Some(p),
                )),
                None => {
                    return Err(PyValueError::new_err(
                        "pendulum: refining the passive model needs the pendulum trial of stage 1, \
                         and the model's stage-1 data file is not there: give pendulum=, or passive=\"held\"",
                    ));
                }
            }
        }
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
                o,
            )
        },
    )?
    .map_err(to_py)?;
    Ok(Model::of(result.model(stage1)))
}

/// A session's fitting trials fitted jointly (`fesknee fit session`): stage 1, then the
/// muscle with its fatigue on every fitting FES trial and the pendulum together.
#[pyfunction]
#[pyo3(signature = (path, *, fatigue=true, offsets=true, seed=1, subject=None, urdf=None,
    progress=true))]
#[allow(clippy::too_many_arguments)]
fn fit_session(
    py: Python<'_>,
    path: PathBuf,
    fatigue: bool,
    offsets: bool,
    seed: u64,
    subject: Option<PathBuf>,
    urdf: Option<PathBuf>,
    progress: bool,
) -> PyResult<Model> {
    use crate::identify::session::{self, SessionSettings};
    let (subject, leg) = (subject_of(subject)?, leg_of(urdf)?);
    let session = crate::session::Session::load(&path).map_err(to_py)?;
    let settings = SessionSettings {
        fatigue,
        offsets,
        ..SessionSettings::defaults(seed)
    };
    let interrupt = Interrupt::default();
    let model = py.detach(|| {
        session::fit(&session, &subject, &leg, &settings, &mut |label, length| {
            Box::new(Signals::new(label, length, progress, &interrupt)) as Box<dyn Observer>
        })
    });
    interrupt.raise()?;
    model.map_err(to_py).map(Model::of)
}

/// An identified knee model (the JSON model file of `fesknee fit`).
#[pyclass(module = "fesknee")]
pub struct Model {
    file: ModelFile,
    /// The moments `Model::step` advances, and their clock (s).
    stepping: std::sync::Mutex<Option<(MomentSet, f64)>>,
}

impl Model {
    fn of(file: ModelFile) -> Self {
        Self {
            file,
            stepping: std::sync::Mutex::new(None),
        }
    }
}

#[pymethods]
impl Model {
    /// Reads and checks a model file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        ModelFile::load(&path).map(Self::of).map_err(to_py)
    }

    /// Writes the model file (the same JSON as the command line's).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.file.save(&path).map_err(to_py)
    }

    /// The model file's JSON.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.file).map_err(to_py)
    }

    /// The model file as a dictionary (its records: `stage1`, `stage2`, `session`…).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &self.to_json()?)
    }

    /// Stage 1's MSE on its pendulum trial (deg²), if the model has a stage 1.
    #[getter]
    fn stage1_mse(&self) -> Option<f64> {
        self.file.stage1.as_ref().map(|f| f.mse)
    }

    /// Stage 2's MSE on its FES trial (deg²), if the model has a stage 2.
    #[getter]
    fn stage2_mse(&self) -> Option<f64> {
        self.file.stage2.as_ref().map(|f| f.mse)
    }

    /// The leg on the URDF at the experiments' physics: `release_deg` swings the passive model
    /// from rest at that angle (12 s by default), else the complete model from its own rest
    /// under `programme` (a CSV path or `(time_s, pulsewidth_us)` arrays; the default training
    /// programme if `None`). Returns `{"time", "angle", "pulsewidth"}` arrays sampled at `rate`.
    #[pyo3(signature = (programme=None, *, release_deg=None, duration=None, rate=100.0, urdf=None))]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        programme: Option<&Bound<'py, PyAny>>,
        release_deg: Option<f64>,
        duration: Option<f64>,
        rate: f64,
        urdf: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyDict>> {
        use crate::export::{Motion, simulate_model};
        let leg = leg_of(urdf)?;
        let motion = match (release_deg, programme) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "release_deg swings the passive model unstimulated: give it or a programme, not both",
                ));
            }
            (Some(release_deg), None) => Motion::Release { release_deg },
            (None, Some(p)) => Motion::Programme(programme_of("programme", p)?),
            (None, None) => Motion::Programme(PulseTrain::default_training(1.0)),
        };
        let trial = py
            .detach(|| simulate_model(&self.file, &leg, &motion, duration, rate))
            .map_err(to_py)?;
        let out = PyDict::new(py);
        let pw = (trial.pulsewidth_us).unwrap_or_else(|| vec![0.0; trial.time_s.len()]);
        out.set_item("time", PyArray1::from_vec(py, trial.time_s))?;
        out.set_item("angle", PyArray1::from_vec(py, trial.knee_angle_deg))?;
        out.set_item("pulsewidth", PyArray1::from_vec(py, pw))?;
        Ok(out)
    }

    /// Predicts `trial` and scores it (`fesknee validate`): `{"protocol", "mse",
    /// "max_error_deg", "start_deg"}`; with `calibrate` seconds, the muscle's fitness and the
    /// sensor offset are fitted on the trial's start and the rest is scored
    /// (`validate --calibrate`).
    #[pyo3(signature = (trial, *, stimulation=None, calibrate=None, subject=None, urdf=None))]
    fn validate<'py>(
        &self,
        py: Python<'py>,
        trial: &Trial,
        stimulation: Option<&Bound<'py, PyAny>>,
        calibrate: Option<f64>,
        subject: Option<PathBuf>,
        urdf: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (subject, leg) = (subject_of(subject)?, leg_of(urdf)?);
        let programme = (stimulation.map(|s| programme_of("stimulation", s))).transpose()?;
        let json = py.detach(|| match calibrate {
            None => json_of(crate::identify::validate::validate_model(
                &self.file,
                &trial.trial,
                programme,
                &subject,
                leg,
            )),
            Some(s) => json_of(crate::identify::calibrate::calibrate(
                &self.file,
                &trial.trial,
                programme,
                s,
                &subject,
                leg,
            )),
        });
        json_loads(py, &json.map_err(|(io, m)| from_send(io, m))?)
    }

    /// One step of the model's knee moments in your own simulation loop: the moment (Nm,
    /// extension positive) at knee angle `angle` (deg), velocity `velocity` (deg/s) and
    /// pulsewidth `pulsewidth` (µs, 0–500), then the muscle's activation and fitness advanced
    /// by `dt` s. The first call starts from a rested muscle; `reset()` starts again.
    fn step(&self, angle: f64, velocity: f64, pulsewidth: f64, dt: f64) -> PyResult<f64> {
        for (name, v, ok) in [
            ("angle", angle, angle.abs() <= 360.0),
            ("velocity", velocity, velocity.is_finite()),
            (
                "pulsewidth",
                pulsewidth,
                (0.0..=500.0).contains(&pulsewidth),
            ),
            ("dt", dt, dt > 0.0 && dt <= 1.0),
        ] {
            if !ok {
                let allowed = match name {
                    "angle" => "a finite angle within ±360°",
                    "velocity" => "finite",
                    "pulsewidth" => "within 0–500 µs",
                    _ => "in (0, 1] s",
                };
                return Err(PyValueError::new_err(format!(
                    "{name} must be {allowed}, got {v}"
                )));
            }
        }
        let mut guard = self
            .stepping
            .lock()
            .map_err(|_| PyValueError::new_err("the model's state was poisoned by a panic"))?;
        if guard.is_none() {
            let knee = crate::knee::KneeModel::from_file(self.file.clone()).map_err(to_py)?;
            *guard = Some((knee.moments(), 0.0));
        }
        let (moments, t) = guard.as_mut().expect("set above");
        let state = KneeState {
            t: *t,
            theta: angle.to_radians(),
            omega: velocity.to_radians(),
            pulsewidth_us: pulsewidth,
        };
        let m = moments.total(&state);
        if !m.is_finite() {
            return Err(PyValueError::new_err(format!(
                "the knee moment is not finite at t = {t} s (angle {angle}°, velocity {velocity} deg/s)"
            )));
        }
        moments.advance(&state, dt);
        *t += dt;
        Ok(m)
    }

    /// Forgets the state `step` advanced: the next step starts from a rested muscle.
    fn reset(&self) {
        if let Ok(mut guard) = self.stepping.lock() {
            *guard = None;
        }
    }

    fn __repr__(&self) -> String {
        let parts: Vec<&str> = [
            ("body", self.file.body.is_some()),
            ("passive", self.file.passive.is_some()),
            ("active", self.file.active.is_some()),
            ("fatigue", self.file.fatigue.is_some()),
        ]
        .into_iter()
        .filter_map(|(n, has)| has.then_some(n))
        .collect();
        format!("Model({}; subject {})", parts.join(", "), self.file.subject)
    }
}

/// An error carried out of a GIL-free closure: whether it is an I/O error, and its message.
type SendError = (bool, String);

fn to_py_send(e: impl std::error::Error + 'static) -> SendError {
    let io = find::<std::io::Error>(&e).is_some();
    (io, to_py_message(&e))
}

fn from_send(io: bool, message: String) -> PyErr {
    if io {
        PyOSError::new_err(message)
    } else {
        PyValueError::new_err(message)
    }
}

/// A result as JSON, or its error carried out of a GIL-free closure.
fn json_of<T: serde::Serialize, E: std::error::Error + 'static>(
    result: Result<T, E>,
) -> Result<String, SendError> {
    serde_json::to_string(&result.map_err(to_py_send)?).map_err(to_py_send)
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// The module: `fesknee` re-exports it.
#[pymodule]
fn _fesknee(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Trial>()?;
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(read_trial, m)?)?;
    m.add_function(wrap_pyfunction!(fit_passive, m)?)?;
    m.add_function(wrap_pyfunction!(fit_active, m)?)?;
    m.add_function(wrap_pyfunction!(fit_session, m)?)?;
    Ok(())
}
