//! Trials from arrays or lab files.

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::{array, to_py};

/// A measured trial: sample times (s), knee angles (deg, SPEC §1: 0 hanging, extension
/// positive) and, for an FES trial, the pulsewidth delivered (µs).
#[pyclass(module = "fesknee", frozen)]
pub struct Trial {
    pub(super) trial: crate::formats::trial::Trial,
    /// The file it was read from.
    pub(super) source: Option<PathBuf>,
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
        let trial = crate::formats::trial::Trial::from_arrays(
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
pub(super) fn array_error(prefix: &str, e: crate::formats::trial::ArrayError) -> PyErr {
    let argument = match e.column {
        crate::formats::trial::TIME => "time",
        crate::formats::trial::ANGLE => "angle",
        _ => "pulsewidth",
    };
    let at = e.index.map_or(String::new(), |i| format!("[{i}]"));
    let reason = e.reason.replace(crate::formats::trial::TIME, "time");
    PyValueError::new_err(format!("{prefix}{argument}{at}: {reason}"))
}

/// Reads a trial file: CSV, OpenSim `.mot`/`.sto`, MATLAB `.mat` or C3D, with the import
/// options of `fesknee import`.
#[pyfunction]
#[pyo3(signature = (path, *, angle=None, analog=None, time=None, pulsewidth=None,
    angle_from="vertical", flexion_positive=false, radians=false))]
#[allow(clippy::too_many_arguments)]
pub(super) fn read_trial(
    path: PathBuf,
    angle: Option<String>,
    analog: Option<String>,
    time: Option<String>,
    pulsewidth: Option<String>,
    angle_from: &str,
    flexion_positive: bool,
    radians: bool,
) -> PyResult<Trial> {
    use crate::formats::import::{AngleFrom, ImportOptions};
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
    let trial = crate::formats::import::load_trial(&path, &options).map_err(to_py)?;
    Ok(Trial {
        trial,
        source: Some(path),
    })
}

/// Two NumPy arrays.
type Arrays<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The programme a stimulator's log in a `.mat` file delivered, as `(time_s, pulsewidth_us)`
/// arrays on the log's clock (for `stimulation=` beside a trial from the same recording):
/// `time`, `pulsewidth` and `current` name its columns as `read_trial` names a `.mat`
/// column; a pulse counts where the current is above 0, a time logged twice keeps its later
/// sample. The same as `fesknee import PATH --programme-time … --programme-pulsewidth …
/// [--programme-current …]` and a session's `programme_import`.
#[pyfunction]
#[pyo3(signature = (path, *, time, pulsewidth, current=None))]
pub(super) fn read_programme<'py>(
    py: Python<'py>,
    path: PathBuf,
    time: String,
    pulsewidth: String,
    current: Option<String>,
) -> PyResult<Arrays<'py>> {
    use crate::formats::import::{LogColumns, load_log};
    let columns = LogColumns {
        time,
        pulsewidth,
        current,
    };
    let file = load_log(&path, &columns, ["time", "pulsewidth", "current"]).map_err(to_py)?;
    let (times, values) = (file.log().delivered()).map_err(|e| to_py(file.refused(e)))?;
    Ok((
        PyArray1::from_slice(py, &times),
        PyArray1::from_slice(py, &values),
    ))
}
