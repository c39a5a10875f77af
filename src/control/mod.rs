//! Closed-loop FES control of the knee angle (issue 13): a stimulator that, at each 25 Hz
//! pulse, reads an online goniometer and returns the next pulsewidth; the loop that drives any
//! knee plant (an identified model, or a truth subject's reference plant) with it; the
//! controllers (PID, fuzzy PD, inverse-model feedforward + PID), tuned on the model; tracking
//! tasks and their scores. The feedback controllers know no physics: they see angles and return
//! pulsewidths; only the feedforward reads the identified model.

mod calibration;
mod design;
mod feedforward;
mod fuzzy_pd;
mod pid;
mod task;
mod tune;

pub use calibration::{ControlCalibration, Offset, calibrate, probe_programme};
pub use design::{ControllerKind, Design, FfPid};
pub use feedforward::{FeedForward, inverse_recruitment};
pub use fuzzy_pd::{FuzzyPd, FuzzyPdGains, pd_rules};
pub use pid::{Pid, PidGains};
pub use task::{Task, TaskError};
pub use tune::{Tuning, cost_of};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use crate::dynamics::KneePlant;
use crate::engine::knee::KneeModel;
use crate::engine::{EngineLeg, LegModel, Stepping, UrdfError};
use crate::formats::stimulation::{PULSE_RATE_HZ, PulseTrain, deliverable};
use crate::model::ModelFile;
use crate::model::moments::fuzzy::FuzzyActive;
use crate::model::moments::passive::PassiveMoment;
use crate::model::moments::reference::Fatigue;
use crate::model::moments::{KneeState, MomentSet};
use crate::model::subject::BodyParams;
use crate::model::subject::Subject;
use crate::sim::truth::{TruthError, passive_equilibrium, tiring_moments};
use crate::sim::{Diverged, Leg, Stimulation};

#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    #[error(transparent)]
    Model(#[from] crate::engine::knee::KneeModelError),
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    #[error(transparent)]
    Truth(#[from] TruthError),
    #[error(transparent)]
    Diverged(#[from] Diverged),
    #[error("calibration: {0}")]
    Calibrate(#[from] crate::identify::calibrate::CalibrateError),
}

/// A leg to control, hanging at rest where it starts.
pub struct Plant {
    pub leg: EngineLeg,
    pub moments: MomentSet,
    pub rest_deg: f64,
}

/// The parts of a complete model: body, passive and active moment.
pub(crate) fn complete_parts(
    model: &ModelFile,
) -> Result<(BodyParams, PassiveMoment, FuzzyActive), ControlError> {
    let knee = KneeModel::from_file(model.clone())?;
    let (passive, active) = knee.parts();
    Ok((*knee.body(), passive.clone(), active.clone()))
}

/// The identified complete model on the rapier leg (the design side), from its own rest.
pub fn model_plant(
    model: &ModelFile,
    leg: &LegModel,
    stepping: Stepping,
) -> Result<Plant, ControlError> {
    model_plant_at(model, leg, stepping, 1.0)
}

/// [`model_plant`] with its muscle's fitness starting at `fitness` (a tired muscle).
pub fn model_plant_at(
    model: &ModelFile,
    leg: &LegModel,
    stepping: Stepping,
    fitness: f64,
) -> Result<Plant, ControlError> {
    let knee = KneeModel::from_file(model.clone())?;
    let rest = knee.rest_angle();
    Ok(Plant {
        leg: EngineLeg::new(leg, knee.body(), rest, 0.0, stepping)?,
        moments: knee.moments_at(fitness),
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
    truth_plant_at(subject, leg, stepping, 1.0)
}

/// [`truth_plant`] with its muscle's fitness starting at `fitness` (a tired muscle; it stays
/// at 1 unless the subject's plant tires, [`with_fatigue`]).
pub fn truth_plant_at(
    subject: &Subject,
    leg: &LegModel,
    stepping: Stepping,
    fitness: f64,
) -> Result<Plant, ControlError> {
    let rest = passive_equilibrium(subject)?;
    Ok(Plant {
        leg: EngineLeg::new(leg, &subject.body(), rest, 0.0, stepping)?,
        moments: tiring_moments(subject, fitness)?,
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

/// The goniometer read online: Gaussian noise σ (deg, seeded), an offset (a sensor zeroed
/// elsewhere) and 0.01° resolution.
pub struct OnlineGoniometer {
    noise: Option<Normal<f64>>,
    rng: ChaCha8Rng,
    offset_deg: f64,
}

impl OnlineGoniometer {
    /// `noise_deg` ≥ 0 (0: exact readings).
    pub fn new(noise_deg: f64, seed: u64) -> Self {
        Self {
            noise: (noise_deg > 0.0).then(|| Normal::new(0.0, noise_deg).expect("σ > 0")),
            rng: ChaCha8Rng::seed_from_u64(seed),
            offset_deg: 0.0,
        }
    }

    /// The same goniometer reading `offset_deg` more than the true angle.
    pub fn with_offset(self, offset_deg: f64) -> Self {
        Self { offset_deg, ..self }
    }

    fn read(&mut self, theta_deg: f64) -> f64 {
        let e = self.noise.map_or(0.0, |n| n.sample(&mut self.rng));
        ((theta_deg + self.offset_deg + e) * 100.0).round() / 100.0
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
    /// The plant's muscle activation `a ∈ [0, 1]` (0 for a plant without an activation state).
    pub activation: Vec<f64>,
}

impl ControlRun {
    /// The run as CSV, one row per pulse.
    pub fn to_csv(&self) -> String {
        let mut csv =
            String::from("time_s,reference_deg,measured_deg,angle_deg,pulsewidth_us,activation\n");
        for i in 0..self.time_s.len() {
            csv.push_str(&format!(
                "{},{:.3},{:.2},{:.3},{},{:.4}\n",
                self.time_s[i],
                self.reference_deg[i],
                self.measured_deg[i],
                self.angle_deg[i],
                self.pulsewidth_us[i],
                self.activation[i]
            ));
        }
        csv
    }
}

/// Turns on muscle fatigue in a truth subject's reference plant: its own
/// `[active_reference.fatigue]` if it has one, else [`Fatigue::default`].
pub fn with_fatigue(truth: &mut Subject) -> Result<(), String> {
    let active = truth
        .active_reference
        .as_mut()
        .ok_or("no [active_reference] table: a truth subject is needed")?;
    active.fatigue.get_or_insert_with(Fatigue::default);
    Ok(())
}

/// Runs `stimulator` on `plant` for `duration_s`: at each pulse (k / 25 Hz) the goniometer reads
/// the plant, the stimulator answers, and the deliverable pulsewidth holds until the next pulse.
/// The task's and the stimulator's clock starts at 0 where the run starts (after a probe, the
/// plant's own clock is ahead).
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
    let mut closed = ClosedLoop {
        stimulator,
        task,
        goniometer,
        steps,
        steps_per_pulse: ((1.0 / PULSE_RATE_HZ) / dt).round().max(1.0) as usize,
        start: plant.state().t,
        pw: 0.0,
        out: ControlRun {
            time_s: vec![],
            reference_deg: vec![],
            measured_deg: vec![],
            angle_deg: vec![],
            pulsewidth_us: vec![],
            activation: vec![],
        },
    };
    Leg::new(plant, moments).run(&mut closed, &mut (), steps)?;
    Ok(closed.out)
}

/// The stimulation of a closed-loop run: at each pulse before the run's end the goniometer
/// reads the knee, the stimulator answers, and the pulse is recorded.
struct ClosedLoop<'a> {
    stimulator: &'a mut dyn Stimulator,
    task: &'a Task,
    goniometer: &'a mut OnlineGoniometer,
    steps: usize,
    steps_per_pulse: usize,
    /// The plant's time where the run starts (s).
    start: f64,
    /// The pulsewidth in force (µs).
    pw: f64,
    out: ControlRun,
}

impl Stimulation<Leg<'_>> for ClosedLoop<'_> {
    fn pulsewidth(&mut self, leg: &Leg<'_>, _: usize, k: usize, s: &KneeState) -> f64 {
        if k < self.steps && k.is_multiple_of(self.steps_per_pulse) {
            let (t, theta) = (s.t - self.start, s.theta.to_degrees());
            let measured = self.goniometer.read(theta);
            let reference = self.task.reference(t);
            self.pw = deliverable(self.stimulator.next(t, measured, reference));
            let out = &mut self.out;
            out.time_s.push(t);
            out.reference_deg.push(reference);
            out.measured_deg.push(measured);
            out.angle_deg.push(theta);
            out.pulsewidth_us.push(self.pw);
            out.activation.push(leg.moments.activation().unwrap_or(0.0));
        }
        self.pw
    }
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
    /// Sines and chirps: how far the angle trails the reference (s), by cross-correlation.
    pub lag_s: Option<f64>,
    pub mean_pulsewidth_us: f64,
}

impl Score {
    /// One line for the terminal.
    pub fn summary(&self) -> String {
        let mut line = format!(
            "RMS {:.2}°, max error {:.2}°, mean pulsewidth {:.0} µs",
            self.rms_deg, self.max_error_deg, self.mean_pulsewidth_us
        );
        if let (Some(o), Some(s)) = (self.overshoot_pct, self.settling_s) {
            line += &match s.is_finite() {
                true => format!(", overshoot {o:.1} %, settling {s:.2} s"),
                false => format!(", overshoot {o:.1} %, not settled within the run"),
            };
        }
        if let Some(l) = self.lag_s {
            line += &format!(", lag {l:.2} s");
        }
        line
    }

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
            lag_s: task.shortest_period().map(|period| {
                lag(
                    &run.reference_deg,
                    &run.angle_deg,
                    sample_interval(run),
                    MAX_LAG_S.min(period / 2.0),
                )
            }),
            mean_pulsewidth_us: run.pulsewidth_us.iter().sum::<f64>() / n,
        }
    }
}

/// The spacing of a run's samples (s): the pulse interval.
fn sample_interval(run: &ControlRun) -> f64 {
    match run.time_s.as_slice() {
        [t0, t1, ..] => t1 - t0,
        _ => 1.0 / PULSE_RATE_HZ,
    }
}

/// Longest lag a score looks for (s).
const MAX_LAG_S: f64 = 2.0;

/// The delay `d ≥ 0` (s) that best aligns `y(t)` with `r(t − d)`: the peak of the correlation
/// coefficient of the overlapping parts, `ρ(k) = corr(r_0…r_{n−1−k}, y_k…y_{n−1})`, over whole
/// samples `k ≤ max_lag_s / dt` (and half the run), refined by the parabola through the peak
/// and its neighbours. Periodic signals repeat their correlation every period: keep
/// `max_lag_s` below half the shortest one.
pub fn lag(reference: &[f64], angle: &[f64], dt: f64, max_lag_s: f64) -> f64 {
    let n = reference.len().min(angle.len());
    if n < 4 {
        return 0.0;
    }
    let c = |k: usize| correlation(&reference[..n - k], &angle[k..n]);
    let kmax = ((max_lag_s / dt) as usize).min(n / 2);
    let cs: Vec<f64> = (0..=kmax).map(c).collect();
    let best = (0..cs.len())
        .max_by(|&a, &b| cs[a].total_cmp(&cs[b]))
        .unwrap_or(0);
    let offset = if best > 0 && best + 1 < cs.len() {
        let (l, m, r) = (cs[best - 1], cs[best], cs[best + 1]);
        let curvature = l - 2.0 * m + r;
        if curvature < 0.0 {
            0.5 * (l - r) / curvature
        } else {
            0.0
        }
    } else {
        0.0
    };
    (best as f64 + offset) * dt
}

/// Pearson's correlation coefficient of two equally long series (0 if either is constant).
fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx > 0.0 && syy > 0.0 {
        sxy / (sxx * syy).sqrt()
    } else {
        0.0
    }
}
