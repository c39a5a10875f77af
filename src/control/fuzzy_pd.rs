//! A fuzzy PD controller on our own Mamdani engine: error `e = r − y` (deg) and its rate `ė`
//! (deg/s, through a first-order filter like the PID's; unlike the PID's, on the error, so it
//! also answers changes of the reference), each scaled onto
//! [−1, 1] and read by five regular triangles NB…PB; the 25 rules of the MacVicar-Whelan
//! table conclude term `clamp(i + j − 2, 0, 4)` (a larger error or a faster-growing one asks
//! for more stimulation); `u = b + S_u · FIS(S_e e, S_ė ė)`, clamped to 0–500 µs.

use serde::{Deserialize, Serialize};

use super::Stimulator;
use crate::formats::stimulation::MAX_PULSEWIDTH_US;
use crate::fuzzy::{Clause, Connective, Fis, Mf, Rule, Term, Variable};

/// The fuzzy PD's scaling factors and bias.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuzzyPdGains {
    /// `S_e` (1/deg): the error that saturates the error input is `1/S_e`.
    pub s_error: f64,
    /// `S_ė` (1/(deg/s)).
    pub s_rate: f64,
    /// `S_u` (µs): the output swing.
    pub s_output_us: f64,
    /// Output at zero error and rate (µs).
    pub bias_us: f64,
    /// Error-rate filter time constant (s).
    pub derivative_tau_s: f64,
}

/// Starting values, not a tuned design: saturation at 20° of error and 100°/s of rate, ±200 µs
/// around 150 µs.
impl Default for FuzzyPdGains {
    fn default() -> Self {
        Self {
            s_error: 1.0 / 20.0,
            s_rate: 1.0 / 100.0,
            s_output_us: 200.0,
            bias_us: 150.0,
            derivative_tau_s: 0.1,
        }
    }
}

impl FuzzyPdGains {
    /// Scales positive and finite, the output swing and bias within 0–500 µs.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [("s_error", self.s_error), ("s_rate", self.s_rate)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be a positive number, got {v}"));
            }
        }
        for (name, v) in [("s_output_us", self.s_output_us), ("bias_us", self.bias_us)] {
            if !(0.0..=MAX_PULSEWIDTH_US).contains(&v) {
                return Err(format!("{name} must be in [0, 500] µs, got {v}"));
            }
        }
        if !(self.derivative_tau_s > 0.0 && self.derivative_tau_s <= 10.0) {
            return Err(format!(
                "derivative_tau_s must be in (0, 10] s, got {}",
                self.derivative_tau_s
            ));
        }
        Ok(())
    }
}

/// NB…PB on [−1, 1]: triangles centred at −1, −0.5, 0, 0.5, 1, half-width 0.5.
fn five_terms(name: &str) -> Variable {
    Variable {
        name: name.into(),
        range: [-1.0, 1.0],
        terms: ["NB", "NS", "ZE", "PS", "PB"]
            .iter()
            .enumerate()
            .map(|(j, n)| {
                let c = -1.0 + 0.5 * j as f64;
                Term {
                    name: (*n).into(),
                    mf: Mf::Trimf {
                        a: c - 0.5,
                        b: c,
                        c: c + 0.5,
                    },
                }
            })
            .collect(),
    }
}

/// The controller's rule base: error term `i`, rate term `j` → `clamp(i + j − 2, 0, 4)`.
pub fn pd_rules() -> Vec<Rule> {
    (0..25)
        .map(|r| Rule {
            antecedent: vec![Clause::Is(r / 5), Clause::Is(r % 5)],
            connective: Connective::And,
            weight: 1.0,
            consequent: (r / 5 + r % 5).saturating_sub(2).min(4),
        })
        .collect()
}

/// A fuzzy PD controller's state.
#[derive(Debug, Clone)]
pub struct FuzzyPd {
    pub gains: FuzzyPdGains,
    fis: Fis,
    rate: f64,
    last: Option<(f64, f64)>,
}

impl FuzzyPd {
    pub fn new(gains: FuzzyPdGains) -> Self {
        let fis = Fis::new(
            "fuzzy_pd",
            vec![five_terms("error"), five_terms("error_rate")],
            five_terms("output"),
            pd_rules(),
        )
        .expect("a regular 5 × 5 system is valid");
        Self {
            gains,
            fis,
            rate: 0.0,
            last: None,
        }
    }

    /// The output (µs, within 0–500) for the measurement `y` and reference `r` at `t`.
    pub fn update(&mut self, t: f64, y: f64, r: f64) -> f64 {
        let g = self.gains;
        let e = r - y;
        if let Some((t0, e0)) = self.last.filter(|&(t0, _)| t > t0) {
            let dt = t - t0;
            let a = (-dt / g.derivative_tau_s).exp();
            self.rate = a * self.rate + (1.0 - a) * (e - e0) / dt;
        }
        self.last = Some((t, e));
        let x = [
            (g.s_error * e).clamp(-1.0, 1.0),
            (g.s_rate * self.rate).clamp(-1.0, 1.0),
        ];
        (g.bias_us + g.s_output_us * self.fis.eval(&x)).clamp(0.0, MAX_PULSEWIDTH_US)
    }
}

impl Stimulator for FuzzyPd {
    fn next(&mut self, t: f64, measured_deg: f64, reference_deg: f64) -> f64 {
        self.update(t, measured_deg, reference_deg)
    }
}
