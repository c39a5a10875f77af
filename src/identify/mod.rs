//! The identification stages of the papers' method (000 §2.2): stage 1 fits the inertia and
//! the fuzzy passive model to a pendulum trial; validation measures a model on another trial.

pub mod stage1;
pub mod validate;

use crate::dynamics::LegGeometry;
use crate::engine::{LegModel, Stepping};
use crate::moments::MomentSet;
use crate::moments::fuzzy::PassiveModel;
use crate::sim::{Backend, build_plant, simulate_angles};
use crate::subject::{BodyParams, Subject};
use crate::trial::Trial;

/// The measured samples a fit compares against.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSeries {
    pub time_s: Vec<f64>,
    pub angle_deg: Vec<f64>,
}

impl TrialSeries {
    /// The trial from its first sample on, time shifted to start at 0.
    pub fn of(trial: &Trial) -> Self {
        let t0 = trial.time_s[0];
        Self {
            time_s: trial.time_s.iter().map(|t| t - t0).collect(),
            angle_deg: trial.knee_angle_deg.clone(),
        }
    }

    pub fn max_abs_angle(&self) -> f64 {
        self.angle_deg.iter().fold(1.0f64, |m, a| m.max(a.abs()))
    }

    /// Largest |θ̇| (deg/s) from central differences of the samples.
    pub fn max_abs_velocity(&self) -> f64 {
        let (t, a) = (&self.time_s, &self.angle_deg);
        (1..t.len().saturating_sub(1))
            .map(|i| ((a[i + 1] - a[i - 1]) / (t[i + 1] - t[i - 1])).abs())
            .fold(1.0, f64::max)
    }
}

/// Mean squared error (deg²) of `predicted` against `measured`.
pub fn mse(measured: &[f64], predicted: &[f64]) -> f64 {
    let n = measured.len().max(1) as f64;
    measured
        .iter()
        .zip(predicted)
        .map(|(m, p)| (m - p) * (m - p))
        .sum::<f64>()
        / n
}

/// Simulates the pendulum trial for a body and passive model: the objective of stage 1.
pub struct PassiveEvaluator {
    pub trial: TrialSeries,
    pub leg: LegModel,
    pub geometry: LegGeometry,
    pub dynamics: Backend,
    pub stepping: Stepping,
}

impl PassiveEvaluator {
    pub fn new(
        trial: TrialSeries,
        subject: &Subject,
        leg: LegModel,
        dynamics: Backend,
        stepping: Stepping,
    ) -> Self {
        Self {
            trial,
            leg,
            geometry: LegGeometry::of(subject),
            dynamics,
            stepping,
        }
    }

    /// Simulated angles (deg) at the trial's sample times, released at rest from
    /// `release_deg`; `None` if the model is invalid or the simulation diverges.
    pub fn predict(
        &self,
        body: &BodyParams,
        passive: &PassiveModel,
        release_deg: f64,
    ) -> Option<Vec<f64>> {
        let moment = passive.moment().ok()?;
        let mut plant = build_plant(
            self.dynamics,
            &self.leg,
            body,
            self.geometry,
            (release_deg.to_radians(), 0.0),
            self.stepping,
        )
        .ok()?;
        let dt = self.stepping.dt;
        let t_end = *self.trial.time_s.last()?;
        let steps = (t_end / dt).ceil() as usize + 1;
        let theta = simulate_angles(
            plant.as_mut(),
            &mut MomentSet::new(vec![Box::new(moment)]),
            &|_| 0.0,
            steps,
        )
        .ok()?;
        Some(
            self.trial
                .time_s
                .iter()
                .map(|&t| {
                    let u = t / dt;
                    let i = (u.floor() as usize).min(theta.len() - 2);
                    let w = u - i as f64;
                    ((1.0 - w) * theta[i] + w * theta[i + 1]).to_degrees()
                })
                .collect(),
        )
    }

    /// MSE (deg²) of the prediction; `+∞` when it fails.
    pub fn mse(&self, body: &BodyParams, passive: &PassiveModel, release_deg: f64) -> f64 {
        self.predict(body, passive, release_deg)
            .map_or(f64::INFINITY, |p| mse(&self.trial.angle_deg, &p))
    }
}
