//! A pendulum test inside an FES trial (project extension, SPEC §4.5): many labs never run a
//! pendulum test, but a stimulated trial that ends with a rest holds one. Once the last pulse
//! is over and the activation has died away, the leg swings freely; from its first turning
//! point on (zero velocity, as a release from rest), the rest of the trial is a pendulum test
//! that stage 1 can fit.

use super::TrialSeries;
use crate::formats::stimulation::{PULSE_RATE_HZ, PulseTrain};
use crate::model::subject::Subject;

/// Half-width of the moving average the turning point is found on (s).
const SMOOTHING_S: f64 = 0.05;
/// The swing must start at least this far from where the leg comes to rest (deg).
const MIN_AMPLITUDE_DEG: f64 = 3.0;
/// And last at least this long (s), with at least `MIN_SAMPLES` samples.
pub const MIN_SWING_S: f64 = 3.0;
const MIN_SAMPLES: usize = 30;
/// The last second of the trial is where the leg comes to rest.
const SETTLED_S: f64 = 1.0;
/// Activation time constants after the last pulse before the leg counts as free.
const DECAY_TIME_CONSTANTS: f64 = 5.0;

/// A free swing found in a stimulated trial.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeSwing {
    /// The swing, time from its turning point.
    pub series: TrialSeries,
    /// Where it starts in the trial (s from the trial's first sample).
    pub start_s: f64,
}

/// The free swing of `trial` under `programme`: from the first turning point once
/// `5 max(τ, τ_d) + δ` (the subject's nominal activation stage) have passed after the last
/// pulse, to the trial's end; `None` if the leg does not swing by at least 3° there or the
/// swing is shorter than [`MIN_SWING_S`].
pub fn free_swing(
    trial: &TrialSeries,
    programme: &PulseTrain,
    subject: &Subject,
) -> Option<FreeSwing> {
    let last_pulse = programme.pulsewidths_us.iter().rposition(|&p| p > 0.0)?;
    let stage = subject.activation_ranges();
    let quiet = (last_pulse + 1) as f64 / PULSE_RATE_HZ
        + DECAY_TIME_CONSTANTS
            * stage
                .time_constant_s
                .value
                .max(stage.deactivation_time_constant_s.value)
        + stage.delay_s.value;
    let (t, a) = (&trial.time_s, &trial.angle_deg);
    let end = *t.last()?;
    let smooth: Vec<f64> = t
        .iter()
        .map(|&ti| {
            let from = t.partition_point(|&s| s < ti - SMOOTHING_S);
            let to = t.partition_point(|&s| s <= ti + SMOOTHING_S);
            a[from..to].iter().sum::<f64>() / (to - from) as f64
        })
        .collect();
    let settled = {
        let from = t.partition_point(|&s| s < end - SETTLED_S);
        let mut last: Vec<f64> = smooth[from..].to_vec();
        last.sort_by(f64::total_cmp);
        last[last.len() / 2]
    };
    let first = t.partition_point(|&s| s < quiet);
    // The first sample after which the smoothed angle turns back: a turning point, judged
    // against the smoothed angle a half-width before and after (the neighbouring samples at
    // 20 Hz; at 200 Hz, one sample's step is within the smoothed noise), then moved to the
    // smoothed angle's extremum between those two.
    let (last, near) = (smooth.len().saturating_sub(1), 1e-9);
    let window = |i: usize| {
        let back = t.partition_point(|&s| s <= t[i] - SMOOTHING_S + near);
        let ahead = t.partition_point(|&s| s < t[i] + SMOOTHING_S - near);
        (back.saturating_sub(1).min(i - 1), ahead.clamp(i + 1, last))
    };
    let turn = (first.max(1)..last).find(|&i| {
        let (b, f) = window(i);
        let (before, after) = (smooth[i] - smooth[b], smooth[f] - smooth[i]);
        before * after <= 0.0 && before != after && (smooth[i] - settled).abs() >= MIN_AMPLITUDE_DEG
    })?;
    let (b, f) = window(turn);
    let sign = if smooth[turn] >= smooth[b] { 1.0 } else { -1.0 };
    let turn = (b..=f).fold(turn, |best, j| {
        if sign * smooth[j] > sign * smooth[best] {
            j
        } else {
            best
        }
    });
    let start_s = t[turn];
    if end - start_s < MIN_SWING_S || t.len() - turn < MIN_SAMPLES {
        return None;
    }
    Some(FreeSwing {
        series: TrialSeries {
            time_s: t[turn..].iter().map(|s| s - start_s).collect(),
            angle_deg: a[turn..].to_vec(),
        },
        start_s,
    })
}
