//! The identification stages of the papers' method (000 §2.2): stage 1 fits the inertia and
//! the fuzzy passive model to a pendulum trial, stage 2 the active model to an FES trial;
//! validation measures a model on another trial.

pub mod active_problem;
pub mod calibrate;
mod estimates;
pub mod evaluate;
pub mod free_swing;
pub mod genes;
pub mod muscle;
pub mod noise_floor;
pub mod prior;
pub mod record;
pub mod schedule;
pub mod session;
pub mod stage1;
pub mod stage2;
pub mod validate;

pub use evaluate::Evaluator;

use crate::formats::trial::Trial;
use crate::optim::checkpoint::CheckpointError;

/// Why a fit ended without a model.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// Interrupted, or a checkpoint that cannot be read, written or resumed.
    #[error("{0}")]
    Checkpoint(#[from] CheckpointError),
    /// Every candidate failed to simulate (diverged, or an invalid fuzzy system): a fit never
    /// writes a model with a non-finite MSE.
    #[error(
        "no candidate simulated to a finite MSE in {evaluations} evaluations: check the subject's ranges and the trial"
    )]
    NoFiniteFit { evaluations: usize },
}

impl FitError {
    /// `Ok(mse)` if the fit found a finite MSE.
    pub fn check(mse: f64, evaluations: usize) -> Result<f64, Self> {
        if mse.is_finite() {
            Ok(mse)
        } else {
            Err(Self::NoFiniteFit { evaluations })
        }
    }
}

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

    /// From the first sample to the last (s).
    pub fn duration_s(&self) -> f64 {
        match (self.time_s.first(), self.time_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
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
