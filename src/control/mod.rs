//! Closed-loop FES control of the knee angle (issue 13, first slice): a stimulator that, at
//! each 25 Hz pulse, reads an online goniometer and returns the next pulsewidth; the loop that
//! drives any knee plant (an identified model, or a truth subject's reference plant) with it;
//! tracking tasks and their scores. Controllers know no physics: they see angles and return
//! pulsewidths.

mod pid;
mod task;
mod tune;

pub use pid::{Pid, PidGains};
pub use task::{Task, TaskError};
pub use tune::Tuning;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use crate::dynamics::{KneePlant, RigidBody};
use crate::engine::{EngineLeg, LegModel, Stepping, UrdfError};
use crate::experiment::{ExperimentError, passive_equilibrium, reference_moments};
use crate::model::ModelFile;
use crate::moments::MomentSet;
use crate::sim::Diverged;
use crate::stimulation::{PULSE_RATE_HZ, PulseTrain, deliverable};
use crate::subject::Subject;

#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    #[error("{0} has no complete model (body, passive and active): run `fesknee fit active` first")]
    Incomplete(String),
    #[error("the model's passive moment never balances gravity between −60° and 80°")]
    NoRest,
    #[error("the model's fuzzy system is invalid: {0}")]
    Fuzzy(#[from] crate::fuzzy::FisError),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    Diverged(#[from] Diverged),
}

/// A leg to control, hanging at rest where it starts.
pub struct Plant {
    pub leg: EngineLeg,
    pub moments: MomentSet,
    pub rest_deg: f64,
}

/// The identified complete model on the rapier leg (the design side), from its own rest.
pub fn model_plant(
    model: &ModelFile,
    leg: &LegModel,
    stepping: Stepping,
) -> Result<Plant, ControlError> {
    let incomplete = || ControlError::Incomplete(model.subject.clone());
    let body = model.body.ok_or_else(incomplete)?;
    let passive = model.passive.as_ref().ok_or_else(incomplete)?.moment()?;
    let active = model
        .active
        .as_ref()
        .ok_or_else(incomplete)?
        .knee_moment(model.activation.as_ref())?;
    let rest = RigidBody::new(body)
        .rest_angle(|theta| passive.eval_deg(theta.to_degrees(), 0.0), 0.0)
        .ok_or(ControlError::NoRest)?;
    Ok(Plant {
        leg: EngineLeg::new(leg, &body, rest, 0.0, stepping)?,
        moments: MomentSet::new(vec![Box::new(passive), Box::new(active)]),
        rest_deg: rest.to_degrees(),
    })
}

/// A truth subject's reference plant (SPEC §4; the evaluation side), from its passive
/// equilibrium.
pub fn truth_plant(
    subject: &Subject,
    leg: &LegModel,
    stepping: Stepping,
) -> Result<Plant, ControlError> {
    let rest = passive_equilibrium(subject)?;
    Ok(Plant {
        leg: EngineLeg::new(leg, &subject.body(), rest, 0.0, stepping)?,
        moments: reference_moments(subject, true)?,
        rest_deg: rest.to_degrees(),
    })
}

/// Decides each pulse's width from the measured knee angle.
pub trait Stimulator {
    /// The pulsewidth (µs) requested for the pulse at `t` (s), given the measured angle (deg)
    /// and the reference (deg); the loop makes it deliverable.
    fn next(&mut self, t: f64, measured_deg: f64, reference_deg: f64) -> f64;
}

/// An open-loop programme is a stimulator that ignores the measurement.
impl Stimulator for PulseTrain {
    fn next(&mut self, t: f64, _: f64, _: f64) -> f64 {
        self.at(t)
    }
}

/// The goniometer read online: Gaussian noise σ (deg, seeded) and 0.01° resolution.
pub struct OnlineGoniometer {
    noise: Option<Normal<f64>>,
    rng: ChaCha8Rng,
}

impl OnlineGoniometer {
    /// `noise_deg` ≥ 0 (0: exact readings).
    pub fn new(noise_deg: f64, seed: u64) -> Self {
        Self {
            noise: (noise_deg > 0.0).then(|| Normal::new(0.0, noise_deg).expect("σ > 0")),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn read(&mut self, theta_deg: f64) -> f64 {
        let e = self.noise.map_or(0.0, |n| n.sample(&mut self.rng));
        ((theta_deg + e) * 100.0).round() / 100.0
    }
}

/// One closed-loop run, sampled at the pulses.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlRun {
    pub time_s: Vec<f64>,
    pub reference_deg: Vec<f64>,
    pub measured_deg: Vec<f64>,
    /// The plant's true angle (deg).
    pub angle_deg: Vec<f64>,
    pub pulsewidth_us: Vec<f64>,
}

/// Runs `stimulator` on `plant` for `duration_s`: at each pulse (k / 25 Hz) the goniometer reads
/// the plant, the stimulator answers, and the deliverable pulsewidth holds until the next pulse.
pub fn run(
    plant: &mut dyn KneePlant,
    moments: &mut MomentSet,
    stimulator: &mut dyn Stimulator,
    task: &Task,
    goniometer: &mut OnlineGoniometer,
    duration_s: f64,
) -> Result<ControlRun, Diverged> {
    let dt = plant.dt();
    let steps = (duration_s / dt).round() as usize;
    let steps_per_pulse = ((1.0 / PULSE_RATE_HZ) / dt).round().max(1.0) as usize;
    let mut out = ControlRun {
        time_s: vec![],
        reference_deg: vec![],
        measured_deg: vec![],
        angle_deg: vec![],
        pulsewidth_us: vec![],
    };
    let mut pw = 0.0;
    for k in 0..steps {
        let mut s = plant.state();
        crate::sim::check(&s)?;
        if k % steps_per_pulse == 0 {
            let theta = s.theta.to_degrees();
            let measured = goniometer.read(theta);
            let reference = task.reference(s.t);
            pw = deliverable(stimulator.next(s.t, measured, reference));
            out.time_s.push(s.t);
            out.reference_deg.push(reference);
            out.measured_deg.push(measured);
            out.angle_deg.push(theta);
            out.pulsewidth_us.push(pw);
        }
        s.pulsewidth_us = pw;
        crate::sim::step_from(plant, moments, &s);
    }
    Ok(out)
}

/// How well a run tracked its task, on the plant's true angle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Score {
    pub rms_deg: f64,
    pub max_error_deg: f64,
    /// Steps: the largest excursion past the target, in % of the step.
    pub overshoot_pct: Option<f64>,
    /// Steps: the time after which the angle stays within 2 % of the step of the target.
    pub settling_s: Option<f64>,
    pub mean_pulsewidth_us: f64,
}

impl Score {
    pub fn of(run: &ControlRun, task: &Task) -> Self {
        let errors: Vec<f64> = run
            .angle_deg
            .iter()
            .zip(&run.reference_deg)
            .map(|(a, r)| a - r)
            .collect();
        let n = errors.len().max(1) as f64;
        let (overshoot_pct, settling_s) = match task.step() {
            Some((from, to)) => {
                let size = to - from;
                let past = run
                    .angle_deg
                    .iter()
                    .map(|a| (a - to) * size.signum())
                    .fold(0.0f64, f64::max);
                let band = 0.02 * size.abs();
                let last_out = errors.iter().rposition(|e| e.abs() > band);
                let settling = match last_out {
                    None => 0.0,
                    Some(i) if i + 1 < run.time_s.len() => run.time_s[i + 1],
                    Some(_) => f64::INFINITY,
                };
                (Some(100.0 * past / size.abs()), Some(settling))
            }
            None => (None, None),
        };
        Self {
            rms_deg: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
            max_error_deg: errors.iter().fold(0.0f64, |m, e| m.max(e.abs())),
            overshoot_pct,
            settling_s,
            mean_pulsewidth_us: run.pulsewidth_us.iter().sum::<f64>() / n,
        }
    }
}
