//! An identified model: saved, simulated, validated, stepped.

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::trial::Trial;
use super::{from_send, json_loads, json_of, leg_of, programme_of, subject_of, to_py, warn};
use crate::formats::stimulation::PulseTrain;
use crate::model::ModelFile;
use crate::model::moments::{KneeState, MomentSet};

/// An identified knee model (the JSON model file of `fesknee fit`).
#[pyclass(module = "fesknee")]
pub struct Model {
    pub(super) file: ModelFile,
    /// The moments `Model::step` advances, and their clock (s).
    stepping: std::sync::Mutex<Option<(MomentSet, f64)>>,
}

impl Model {
    pub(super) fn of(file: ModelFile) -> Self {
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
        use crate::apps::export::{Motion, simulate_model};
        let leg = leg_of(urdf)?;
        let motion = match (release_deg, programme) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "release_deg swings the passive model unstimulated: give it or a programme, not both",
                ));
            }
            (Some(release_deg), None) => Motion::Release { release_deg },
            (None, Some(p)) => Motion::Programme(programme_of("programme", p, 0.0)?),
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
    /// "max_error_deg", "start_deg", "noise_floor"}` (the trial's noise floor, absent when too
    /// few samples are evenly spaced); with `calibrate` seconds, the muscle's fitness and the
    /// sensor offset (and `min_fitness`, `fatigue_time_s`, where the session did not pin them
    /// and the probe shows them) are fitted on the trial's start and the rest is scored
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
        let programme = (stimulation
            .map(|s| programme_of("stimulation", s, trial.trial.start_s())))
        .transpose()?;
        let (json, warning) = py.detach(|| match calibrate {
            None => (
                json_of(crate::identify::validate::validate_model(
                    &self.file,
                    &trial.trial,
                    programme,
                    &subject,
                    leg,
                )),
                None,
            ),
            Some(s) => {
                let c = crate::identify::calibrate::calibrate(
                    &self.file,
                    &trial.trial,
                    programme,
                    s,
                    &subject,
                    leg,
                );
                let warning = c.as_ref().ok().and_then(|c| c.state.bound_warning());
                (json_of(c), warning)
            }
        });
        let out = json_loads(py, &json.map_err(|(io, m)| from_send(io, m))?)?;
        warn(py, warning)?;
        Ok(out)
    }

    /// Scores every fitting and validation trial of the session file `path` (`fesknee validate
    /// --session`): a list of `{"name", "kind", "role", "start_s", "fitness_start",
    /// "offset_deg", "mse", "max_error_deg", "samples", "noise_floor"}` (the noise floor, the
    /// MSE a model that followed the knee exactly would score, estimated from the trial's own
    /// samples: absent when too few are evenly spaced), the fitness at each start walked
    /// through the session's stimulation and rests with the model's fatigue; with
    /// `offsets=False` each FES trial starts at its measured rest, read as it is. What the
    /// model's own session fit left unidentified (its fatigue not pinned, say) is raised as
    /// `UserWarning`. With `calibrate=S` (`validate --session --calibrate S`), each validation
    /// FES trial calibrated on its first S s instead, from where the session left the muscle:
    /// a list of `{"name", "start_s", "expected": {"fitness", "offset_deg"},
    /// "uncalibrated_rest", "calibration"}`, both scores over the samples after S.
    #[pyo3(signature = (path, *, offsets=true, calibrate=None, subject=None, urdf=None))]
    fn score_session<'py>(
        &self,
        py: Python<'py>,
        path: PathBuf,
        offsets: bool,
        calibrate: Option<f64>,
        subject: Option<PathBuf>,
        urdf: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyAny>> {
        use crate::identify::session;
        let (subject, leg) = (subject_of(subject)?, leg_of(urdf)?);
        let session_file = crate::formats::session::Session::load(&path).map_err(to_py)?;
        let (json, bounds) = py.detach(|| match calibrate {
            None => (
                json_of(session::score(
                    &self.file,
                    &session_file,
                    offsets,
                    &subject,
                    &leg,
                )),
                Vec::new(),
            ),
            Some(s) => {
                let c = session::calibrate(&self.file, &session_file, s, offsets, (&subject, &leg));
                let bounds = c.as_ref().map_or(Vec::new(), |c| {
                    c.iter()
                        .filter_map(|t| {
                            let w = t.calibration.state.bound_warning()?;
                            Some(format!("trial `{}`: {w}", t.name))
                        })
                        .collect()
                });
                (json_of(c), bounds)
            }
        });
        let out = json_loads(py, &json.map_err(|(io, m)| from_send(io, m))?)?;
        warn(py, bounds.into_iter().chain(session::warnings(&self.file)))?;
        Ok(out)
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
            let knee =
                crate::engine::knee::KneeModel::from_file(self.file.clone()).map_err(to_py)?;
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
