//! An identified model simulated on the URDF leg at the experiments' physics (SPEC §2.3): what
//! `fesknee export` writes as an OpenSim motion and the Python package's `Model.simulate`
//! returns. Either the passive model swinging from a release (a pendulum test), or the
//! complete model from its own rest under a stimulation programme.

use crate::dynamics::KneePlant;
use crate::engine::knee::{KneeModel, KneeModelError};
use crate::engine::{EngineLeg, LegModel, UrdfError};
use crate::formats::stimulation::PulseTrain;
use crate::formats::trial::MAX_DURATION_S;
use crate::formats::trial::Trial;
use crate::fuzzy::FisError;
use crate::model::ModelFile;
use crate::model::moments::MomentSet;
use crate::sim::truth::STEPPING;
use crate::sim::{Diverged, simulate};

/// How the leg moves.
#[derive(Debug, Clone)]
pub enum Motion {
    /// The passive model alone, released at rest from this knee angle (deg, within ±180°);
    /// 12 s by default.
    Release { release_deg: f64 },
    /// The complete model from its own rest under this programme; the programme's length by
    /// default.
    Programme(PulseTrain),
}

/// Why a model could not be simulated.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("the output rate must be in (0, 10000] Hz, got {0}")]
    Rate(f64),
    #[error("the release angle must be within ±180°, got {0}")]
    Release(f64),
    #[error("the duration must be in (0, {MAX_DURATION_S}] s, got {0}")]
    Duration(f64),
    #[error("the programme is empty: give a duration")]
    EmptyProgramme,
    #[error("the model has no body and passive model to swing (fit stage 1 first)")]
    NoPassive,
    #[error(transparent)]
    Model(#[from] KneeModelError),
    #[error(transparent)]
    Fis(#[from] FisError),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Diverged(#[from] Diverged),
}

/// The highest output rate (Hz).
pub const MAX_RATE_HZ: f64 = 10_000.0;

/// The knee angle of `model` on `leg` moving as `motion` for `duration_s` (or the motion's
/// default), sampled at `rate_hz` from t = 0; with the pulsewidth delivered for a programme.
/// A state or moment that stops being finite ends it with [`ExportError::Diverged`].
pub fn simulate_model(
    model: &ModelFile,
    leg: &LegModel,
    motion: &Motion,
    duration_s: Option<f64>,
    rate_hz: f64,
) -> Result<Trial, ExportError> {
    if !(rate_hz > 0.0 && rate_hz <= MAX_RATE_HZ) {
        return Err(ExportError::Rate(rate_hz));
    }
    let (mut plant, mut moments, programme, default_s) = match motion {
        Motion::Release { release_deg } => {
            let r = *release_deg;
            if !(r.is_finite() && r.abs() <= 180.0) {
                return Err(ExportError::Release(r));
            }
            let (Some(body), Some(passive)) = (&model.body, model.passive_model()) else {
                return Err(ExportError::NoPassive);
            };
            let plant = EngineLeg::new(leg, body, r.to_radians(), 0.0, STEPPING)?;
            let moments = MomentSet::new(passive.moment()?.into_moments());
            (plant, moments, None, 12.0)
        }
        Motion::Programme(programme) => {
            let knee = KneeModel::from_file(model.clone())?;
            let plant = EngineLeg::new(leg, knee.body(), knee.rest_angle(), 0.0, STEPPING)?;
            (plant, knee.moments(), Some(programme), programme.duration())
        }
    };
    let duration = match duration_s {
        Some(d) => d,
        None if default_s > 0.0 => default_s,
        None => return Err(ExportError::EmptyProgramme),
    };
    if !(duration > 0.0 && duration <= MAX_DURATION_S) {
        return Err(ExportError::Duration(duration));
    }
    sample_run(&mut plant, &mut moments, programme, duration, rate_hz)
}

/// Runs `plant` under `moments` and `programme` (none: unstimulated) for `duration_s`, and
/// samples the knee angle (and the pulsewidth delivered) at `rate_hz` from t = 0: the loop of
/// [`simulate_model`], for any plant and moments. A state or moment that stops being finite
/// ends it with [`ExportError::Diverged`], and nothing is sampled.
pub fn sample_run(
    plant: &mut dyn KneePlant,
    moments: &mut MomentSet,
    programme: Option<&PulseTrain>,
    duration_s: f64,
    rate_hz: f64,
) -> Result<Trial, ExportError> {
    let pw = |t: f64| programme.map_or(0.0, |p| p.at(t));
    let steps = (duration_s / plant.dt()).round() as usize;
    let traj = simulate(plant, moments, &pw, steps)?;
    let n = (duration_s * rate_hz).floor() as usize + 1;
    let times: Vec<f64> = (0..n).map(|i| i as f64 / rate_hz).collect();
    Ok(Trial {
        knee_angle_deg: traj.angles_deg_at(&times),
        pulsewidth_us: programme.map(|p| times.iter().map(|&t| p.at(t)).collect()),
        time_s: times,
        ..Default::default()
    })
}
