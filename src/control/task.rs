//! Tracking tasks: the reference angle over time.

use std::f64::consts::TAU;

/// `low + (high − low)(1 − cos φ)/2`: `low` at φ = 0, `high` at φ = π.
fn raised_cosine(low: f64, high: f64, phase: f64) -> f64 {
    low + (high - low) * (1.0 - phase.cos()) / 2.0
}

/// A reference trajectory for the knee angle (deg, SPEC §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// From the angle at rest `from` to `target` at t = 0.
    Step { from: f64, target: f64 },
    /// `low + (high − low)(1 − cos 2π f t)/2`: starts at `low`, peaks at `high`.
    Sine { freq_hz: f64, low: f64, high: f64 },
    /// Sustained extension at `target`.
    Hold { target: f64 },
    /// Ferrarin's "wobbling" sinusoid: the frequency sweeps linearly from `f0` to `f1` over
    /// `duration_s`, phase `φ = 2π (f0 t + (f1 − f0) t² / (2 T))`, angle
    /// `low + (high − low)(1 − cos φ)/2`.
    Chirp {
        f0_hz: f64,
        f1_hz: f64,
        low: f64,
        high: f64,
        duration_s: f64,
    },
}

#[derive(Debug, thiserror::Error)]
#[error(
    "task `{text}`: {reason} (step:DEG, sine:HZ:LOW:HIGH, chirp:F0:F1:LOW:HIGH or hold:DEG; angles in [-30, 90]°, frequencies in (0, 5] Hz)"
)]
pub struct TaskError {
    pub text: String,
    pub reason: String,
}

impl Task {
    /// Parses `step:45`, `sine:0.2:20:60`, `chirp:0.13:0.4:20:60`, `hold:60`; `rest_deg` is
    /// where a step starts, `duration_s` the run a chirp sweeps over.
    pub fn parse(text: &str, rest_deg: f64, duration_s: f64) -> Result<Self, TaskError> {
        let err = |reason: &str| TaskError {
            text: text.into(),
            reason: reason.into(),
        };
        let mut parts = text.split(':');
        let kind = parts.next().unwrap_or("");
        let numbers: Vec<f64> = parts
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| err("not a number"))?;
        let angle = |v: f64| {
            if (-30.0..=90.0).contains(&v) {
                Ok(v)
            } else {
                Err(err("angle out of range"))
            }
        };
        match (kind, numbers.as_slice()) {
            ("step", &[target]) if (target - rest_deg).abs() < 1.0 => Err(err(&format!(
                "the step must move at least 1° from the rest angle ({rest_deg:.2}°)"
            ))),
            ("step", &[target]) => Ok(Task::Step {
                from: rest_deg,
                target: angle(target)?,
            }),
            ("sine", &[f, low, high]) if f > 0.0 && f <= 5.0 && low < high => Ok(Task::Sine {
                freq_hz: f,
                low: angle(low)?,
                high: angle(high)?,
            }),
            ("sine", &[_, _, _]) => Err(err("need 0 < HZ ≤ 5 and LOW < HIGH")),
            ("chirp", &[f0, f1, low, high])
                if [f0, f1].iter().all(|f| *f > 0.0 && *f <= 5.0) && low < high =>
            {
                Ok(Task::Chirp {
                    f0_hz: f0,
                    f1_hz: f1,
                    low: angle(low)?,
                    high: angle(high)?,
                    duration_s,
                })
            }
            ("chirp", &[_, _, _, _]) => Err(err("need 0 < F0, F1 ≤ 5 and LOW < HIGH")),
            ("hold", &[target]) => Ok(Task::Hold {
                target: angle(target)?,
            }),
            _ => Err(err("unknown task or wrong number of values")),
        }
    }

    /// The reference angle (deg) at `t` (s).
    pub fn reference(&self, t: f64) -> f64 {
        match *self {
            Task::Step { target, .. } | Task::Hold { target } => target,
            Task::Sine { freq_hz, low, high } => raised_cosine(low, high, TAU * freq_hz * t),
            Task::Chirp {
                f0_hz,
                f1_hz,
                low,
                high,
                duration_s,
            } => raised_cosine(
                low,
                high,
                TAU * (f0_hz * t + (f1_hz - f0_hz) * t * t / (2.0 * duration_s)),
            ),
        }
    }

    /// The shortest period of a sine or chirp (s); `None` for steps and holds. A lag is
    /// unambiguous only below half of it.
    pub fn shortest_period(&self) -> Option<f64> {
        match *self {
            Task::Sine { freq_hz, .. } => Some(1.0 / freq_hz),
            Task::Chirp { f0_hz, f1_hz, .. } => Some(1.0 / f0_hz.max(f1_hz)),
            Task::Step { .. } | Task::Hold { .. } => None,
        }
    }

    /// A step's start and target.
    pub fn step(&self) -> Option<(f64, f64)> {
        match *self {
            Task::Step { from, target } => Some((from, target)),
            _ => None,
        }
    }
}
