//! What the commands and the pipeline record: fits, runs and scenes turned into the plain
//! traces that [`crate::record`] draws. The one place that knows both the results and the
//! recorder, so that `record` imports nothing above it.

use std::path::Path;

use crate::control::ControlRun;
use crate::dynamics::LegGeometry;
use crate::engine::{LegModel, UrdfError};
use crate::formats::session::Session;
use crate::formats::trial::Trial;
use crate::identify::TrialSeries;
use crate::identify::schedule::Schedule;
use crate::identify::session::{SessionFitError, SessionSettings};
use crate::identify::stage2::{ActiveProblem, Stage2Result};
use crate::model::moments::fuzzy::PassiveModel;
use crate::model::subject::Subject;
use crate::model::{Generation, ModelFile};
use crate::record::{ControlTrace, RecordError, Recorder, SessionTrace, Stage2Trace};
use crate::sim::limb_scene::LimbScene;
use crate::sim::{JointTrajectory, Trajectory};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Session(#[from] SessionFitError),
}

/// The fitness curve of a session recording: a point every this many seconds of stimulation.
const FITNESS_EVERY_S: f64 = 0.2;

/// Writes one recording to `path`: `draw` logs into it.
fn write(
    path: &Path,
    draw: impl FnOnce(&mut Recorder) -> Result<(), RecordError>,
) -> Result<(), RecordError> {
    let mut rec = Recorder::create(path)?;
    draw(&mut rec)?;
    rec.finish()
}

/// A simulated run of the leg drawn from `geometry`, sampled at `rate_hz`, with the trial it
/// was measured as (an experiment) when there is one.
pub fn run(
    path: &Path,
    geometry: &LegGeometry,
    traj: &Trajectory,
    rate_hz: f64,
    measured: Option<&Trial>,
) -> Result<(), RecordError> {
    write(path, |rec| {
        rec.leg_geometry(geometry)?;
        rec.trajectory(traj, rate_hz)?;
        measured.map_or(Ok(()), |t| rec.trial("measured", t))
    })
}

/// A stage-1 fit: its history, the trial and the fitted model's prediction of it.
pub fn stage1_fit(
    path: &Path,
    history: &[Generation],
    trial: &TrialSeries,
    predicted: &[f64],
    passive: &PassiveModel,
) -> Result<(), RecordError> {
    write(path, |rec| {
        rec.stage1_fit(
            history,
            (&trial.time_s, &trial.angle_deg),
            predicted,
            passive,
        )
    })
}

/// A stage-2 fit: the fitted model is simulated again on the fit's trial.
pub fn stage2_fit(
    path: &Path,
    problem: &ActiveProblem,
    result: &Stage2Result,
) -> Result<(), RecordError> {
    let activation = result.activation.as_ref();
    let simulated = problem.trajectory(&result.active, activation);
    let trial = &problem.evaluator.trial;
    let trace = Stage2Trace {
        history: &result.fit.history,
        front: &result.fit.front,
        time_s: &trial.time_s,
        measured_deg: &trial.angle_deg,
        simulated: simulated.as_ref(),
        geometry: &problem.evaluator.geometry,
        active: &result.active,
        activation: activation.is_some(),
    };
    write(path, |rec| rec.stage2_fit(&trace))
}

/// A session fit: every scored trial predicted again under `model`, and the muscle's fitness
/// through the session.
pub fn session_fit(
    path: &Path,
    model: &ModelFile,
    session: &Session,
    (settings, subject, leg): (&SessionSettings, &Subject, &LegModel),
) -> Result<(), RecordingError> {
    let predicted =
        crate::identify::session::predict(model, session, settings.offsets, subject, leg)?;
    let series: Vec<(TrialSeries, &str, f64, &[f64])> = predicted
        .iter()
        .filter_map(|(score, p)| {
            let trial = session.trials.iter().find(|t| t.name == score.name)?;
            let series = TrialSeries::of(trial.trial.as_ref()?);
            Some((series, score.name.as_str(), score.start_s, p.as_slice()))
        })
        .collect();
    let traces: Vec<SessionTrace> = series
        .iter()
        .map(|(s, name, start_s, p)| SessionTrace {
            name,
            start_s: *start_s,
            time_s: &s.time_s,
            measured_deg: &s.angle_deg,
            predicted_deg: p,
        })
        .collect();
    let fitness = match (&model.activation, &model.fatigue) {
        (Some(stage), Some(f)) => {
            Schedule::of(session).fitness_curve((stage, f), settings.stage2.dt_s, FITNESS_EVERY_S)
        }
        _ => Vec::new(),
    };
    let history = model.stage2.as_ref().map_or(&[][..], |f| &f.history);
    Ok(write(path, |rec| {
        rec.session_fit(history, &traces, &fitness)
    })?)
}

/// A closed-loop run at its pulses, with the leg at the true angle when `geometry` is known.
pub fn control_run(
    path: &Path,
    run: &ControlRun,
    geometry: Option<&LegGeometry>,
) -> Result<(), RecordError> {
    let trace = ControlTrace {
        time_s: &run.time_s,
        reference_deg: &run.reference_deg,
        measured_deg: &run.measured_deg,
        angle_deg: &run.angle_deg,
        pulsewidth_us: &run.pulsewidth_us,
        activation: &run.activation,
    };
    write(path, |rec| rec.control_run(&trace, geometry))
}

/// A limb scene's run, its bodies drawn as the scene's boxes.
pub fn limb(
    path: &Path,
    scene: &LimbScene,
    traj: &JointTrajectory,
    rate_hz: f64,
) -> Result<(), RecordingError> {
    let boxes = scene.limb.visual_boxes(&scene.setup)?;
    Ok(write(path, |rec| rec.limb(&boxes, traj, rate_hz))?)
}
