//! The Python extension module `fesknee._fesknee` (feature `python`; built by maturin from the
//! repository's `pyproject.toml`). It wraps the library's own entry points, so a fit from
//! Python is the command line's fit: trials from arrays or lab files, the two stages and the
//! session fit (the GIL released, Ctrl-C honoured between generations, a checkpoint kept to
//! resume from), and a model that simulates, validates, saves and steps: `trial.rs`,
//! `fit.rs`, `model.rs`; here, what they share (errors as Python exceptions, arguments, the
//! built-in subject and leg) and the module. The Python package around it
//! (`src/python/fesknee/`) holds its docstrings' type stubs.

use std::path::{Path, PathBuf};

use numpy::{AllowTypeChange, PyArrayLike1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::engine::LegModel;
use crate::formats::stimulation::PulseTrain;
use crate::model::SettingError;
use crate::model::subject::Subject;
use trial::array_error;

mod fit;
mod model;
mod trial;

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
        None => Subject::load(Path::new(crate::formats::shipped::SUBJECT)).map_err(to_py),
    }
}

fn leg_of(path: Option<PathBuf>) -> PyResult<LegModel> {
    match path {
        Some(p) => LegModel::load(&p).map_err(to_py),
        None => LegModel::load(Path::new(crate::formats::shipped::URDF)).map_err(to_py),
    }
}

/// A pulsewidth programme given as `argument`: a CSV file's path, or `(time_s,
/// pulsewidth_us)` arrays held between samples (checked as a trial's columns are); its times
/// on the clock of a trial whose first sample is at `t0` (s).
fn programme_of(argument: &str, value: &Bound<'_, PyAny>, t0: f64) -> PyResult<PulseTrain> {
    if let Ok(path) = value.extract::<PathBuf>() {
        return PulseTrain::load_csv_from(&path, t0).map_err(to_py);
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
    let checked = crate::formats::trial::Trial::from_arrays(time, zeros, Some(pw))
        .map_err(|e| array_error(&format!("{argument} "), e))?;
    PulseTrain::check_span(checked.time_s[checked.time_s.len() - 1], t0)
        .map_err(|reason| PyValueError::new_err(format!("{argument} time: {reason}")))?;
    let pw = checked.pulsewidth_us.unwrap_or_default();
    Ok(PulseTrain::hold_from(&checked.time_s, &pw, t0))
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

/// Each of `warnings` as a Python `UserWarning` (what the command line prints as `warning:`).
fn warn(py: Python<'_>, warnings: impl IntoIterator<Item = String>) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in warnings {
        let message = std::ffi::CString::new(w.replace('\0', " ")).expect("no NUL left");
        PyErr::warn(py, &category, &message, 1)?;
    }
    Ok(())
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// The module: `fesknee` re-exports it.
#[pymodule]
fn _fesknee(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<trial::Trial>()?;
    m.add_class::<model::Model>()?;
    m.add_function(wrap_pyfunction!(trial::read_trial, m)?)?;
    m.add_function(wrap_pyfunction!(trial::read_programme, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_passive, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_active, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_session, m)?)?;
    Ok(())
}
