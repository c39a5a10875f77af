//! Calibration before control (issue 20, SPEC §4.5): what a lab does at the start of a session
//! with a short probe. An open-loop probe stimulates the plant; the goniometer's readings fit
//! the identified model's muscle state (fitness) and the sensor's offset
//! ([`fit_state`]); the controller then starts from that state: the feedforward from the
//! calibrated fitness with the probe's pulses delivered, every controller from readings with
//! the offset taken off.

use super::{ControlError, ControlRun, OnlineGoniometer, Plant, Stimulator, Task, run};
use crate::engine::LegModel;
use crate::formats::stimulation::{PULSE_RATE_HZ, PulseTrain};
use crate::identify::TrialSeries;
use crate::identify::calibrate::{MuscleState, fit_state};
use crate::model::ModelFile;
use crate::model::subject::Subject;

/// The built-in probe's trapezoid period (s): the default training's (SPEC §4.4).
const PROBE_PERIOD_S: f64 = 7.0;
/// The built-in probe's first rest (s).
const PROBE_REST_S: f64 = 1.0;

/// The built-in probe of `duration_s` seconds: 1 s of rest, then the default training's
/// trapezoids (200, 250, 300, 250 µs, repeated) as many as end within it, then rest.
/// `None` below one trapezoid (8 s).
pub fn probe_programme(duration_s: f64) -> Option<PulseTrain> {
    let count = ((duration_s - PROBE_REST_S) / PROBE_PERIOD_S).floor();
    if count.is_nan() || count < 1.0 {
        return None;
    }
    let training = PulseTrain::default_training(1.0);
    let cycle = training.duration() - PROBE_REST_S;
    let end = PROBE_REST_S + count * PROBE_PERIOD_S;
    Some(PulseTrain::from_fn(duration_s, |t| {
        if t < PROBE_REST_S || t >= end {
            0.0
        } else {
            training.at(PROBE_REST_S + (t - PROBE_REST_S) % cycle)
        }
    }))
}

/// A calibration before control: the probe, what the plant did under it, and what it showed.
#[derive(Debug, Clone)]
pub struct ControlCalibration {
    pub probe: PulseTrain,
    /// The probe run at the pulses (its reference is the plant's rest).
    pub run: ControlRun,
    pub state: MuscleState,
}

/// Runs `probe` on `plant`, read by `goniometer`, and fits `model`'s muscle state and the
/// sensor's offset to the readings. The plant is left where the probe ended, for the task.
pub fn calibrate(
    plant: &mut Plant,
    model: &ModelFile,
    (subject, leg): (&Subject, &LegModel),
    probe: PulseTrain,
    goniometer: &mut OnlineGoniometer,
) -> Result<ControlCalibration, ControlError> {
    let probe_run = run(
        &mut plant.leg,
        &mut plant.moments,
        &mut probe.clone(),
        &Task::Hold {
            target: plant.rest_deg,
        },
        goniometer,
        probe.pulsewidths_us.len() as f64 / PULSE_RATE_HZ,
    )?;
    let series = TrialSeries {
        time_s: probe_run.time_s.clone(),
        angle_deg: probe_run.measured_deg.clone(),
    };
    let state = fit_state(model, series, probe.clone(), subject, leg.clone())?;
    Ok(ControlCalibration {
        probe,
        run: probe_run,
        state,
    })
}

/// A stimulator that reads the goniometer with the calibrated offset taken off.
pub struct Offset {
    pub inner: Box<dyn Stimulator>,
    pub offset_deg: f64,
}

impl Stimulator for Offset {
    fn next(&mut self, t: f64, measured_deg: f64, reference_deg: f64) -> f64 {
        self.inner
            .next(t, measured_deg - self.offset_deg, reference_deg)
    }
}
