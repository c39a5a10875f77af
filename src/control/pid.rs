//! PID on the knee angle with a filtered derivative and anti-windup.
//!
//! `u = b + Kp e + Ki ∫e dt − Kd ḋ`, with `e = r − y` and `ḋ` the measured angle's rate through
//! a first-order filter of time constant `T_f` (derivative on the measurement: no kick on a
//! reference step). Anti-windup by conditional integration: the integral does not grow while
//! the output is saturated at 0 or 500 µs in the direction the error pushes.

use serde::{Deserialize, Serialize};

use super::Stimulator;
use crate::formats::stimulation::MAX_PULSEWIDTH_US;

/// PID gains (µs per degree, per degree·s, per degree/s) and the pulsewidth bias (µs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Derivative filter time constant `T_f` (s).
    pub derivative_tau_s: f64,
    /// Output with zero error (µs), e.g. near the recruitment threshold.
    pub bias_us: f64,
}

/// Hand-picked on the default subject's identified model (the best step RMS of a small sweep),
/// not on its truth plant; a starting point, not a tuned design.
impl Default for PidGains {
    fn default() -> Self {
        Self {
            kp: 1.0,
            ki: 2.0,
            kd: 0.5,
            derivative_tau_s: 0.1,
            bias_us: 150.0,
        }
    }
}

impl PidGains {
    /// Every gain finite and ≥ 0, `T_f` > 0, the bias within 0–500 µs.
    pub fn check(&self) -> Result<(), String> {
        let gains = [("kp", self.kp), ("ki", self.ki), ("kd", self.kd)];
        if let Some((name, v)) = gains.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            return Err(format!("{name} must be a number ≥ 0, got {v}"));
        }
        if !(self.derivative_tau_s > 0.0 && self.derivative_tau_s <= 10.0) {
            return Err(format!(
                "derivative_tau_s must be in (0, 10] s, got {}",
                self.derivative_tau_s
            ));
        }
        if !(0.0..=MAX_PULSEWIDTH_US).contains(&self.bias_us) {
            return Err(format!(
                "bias_us must be in [0, 500] µs, got {}",
                self.bias_us
            ));
        }
        Ok(())
    }
}

/// A PID controller's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    pub gains: PidGains,
    /// `∫ e dt` (deg·s).
    pub integral: f64,
    rate: f64,
    last: Option<(f64, f64)>,
}

impl Pid {
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: 0.0,
            rate: 0.0,
            last: None,
        }
    }

    /// The output (µs, within 0–500) for the measurement `y` and reference `r` at `t`.
    pub fn update(&mut self, t: f64, y: f64, r: f64) -> f64 {
        self.update_with(t, y, r, 0.0)
    }

    /// [`Pid::update`] on top of a feedforward `u_ff` (µs): `u = u_ff + b + Kp e + Ki ∫e − Kd ẏ`,
    /// the anti-windup judging the total.
    pub fn update_with(&mut self, t: f64, y: f64, r: f64, u_ff: f64) -> f64 {
        let g = self.gains;
        let e = r - y;
        let dt = self.last.map_or(0.0, |(t0, _)| t - t0);
        if let Some((_, y0)) = self.last.filter(|_| dt > 0.0) {
            // First-order filter of the measured rate (exact for a rate held over dt).
            let a = (-dt / g.derivative_tau_s).exp();
            self.rate = a * self.rate + (1.0 - a) * (y - y0) / dt;
        }
        self.last = Some((t, y));
        let unclamped =
            |integral: f64| u_ff + g.bias_us + g.kp * e + g.ki * integral - g.kd * self.rate;
        let grown = self.integral + e * dt;
        let u = unclamped(grown);
        // Conditional integration: keep the new integral unless it drives further into a limit.
        let winding = (u > MAX_PULSEWIDTH_US && e > 0.0) || (u < 0.0 && e < 0.0);
        if !winding {
            self.integral = grown;
        }
        unclamped(self.integral).clamp(0.0, MAX_PULSEWIDTH_US)
    }
}

impl Stimulator for Pid {
    fn next(&mut self, t: f64, measured_deg: f64, reference_deg: f64) -> f64 {
        self.update(t, measured_deg, reference_deg)
    }
}
