//! Muscle fatigue and recovery (Riener 1998 form; SPEC §4.2, §4.5): a fitness `f ∈ [f_min, 1]`
//! scales the active moment, falls while the muscle is activated and recovers at rest,
//!
//! `ḟ = (f_min − f) a / T_fat + (1 − f)(1 − a) / T_rec`.
//!
//! For a constant activation `a` the ODE is linear in `f`: with `k = a/T_fat + (1 − a)/T_rec`
//! and `f∞ = (f_min a/T_fat + (1 − a)/T_rec) / k`, `f(t) = f∞ + (f₀ − f∞) e^(−k t)`. Every
//! step integrates it exactly with the activation of the step's start held, so a rest of any
//! length is one step, and the state never leaves `[f_min, 1]`.

use serde::{Deserialize, Serialize};

use super::{KneeMoment, KneeState};

/// The fitness parameters (the reference plant's `[active_reference.fatigue]`, a model file's
/// `fatigue`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fatigue {
    /// `f_min`: the fitness a muscle held fully activated tends to.
    pub min_fitness: f64,
    /// `T_fat` (s)
    pub fatigue_time_s: f64,
    /// `T_rec` (s)
    pub recovery_time_s: f64,
}

/// Illustrative values, not identified from data: held at half activation, fitness falls
/// towards 0.47 with a 40 s time constant (0.59 after a minute).
impl Default for Fatigue {
    fn default() -> Self {
        Self {
            min_fitness: 0.2,
            fatigue_time_s: 30.0,
            recovery_time_s: 60.0,
        }
    }
}

/// The physiological ranges identification searches (SPEC §4.5): `f_min`, `T_fat` (s),
/// `T_rec` (s).
pub const RANGES: [(&str, [f64; 2]); 3] = [
    ("min_fitness", [0.05, 0.95]),
    ("fatigue_time_s", [5.0, 900.0]),
    ("recovery_time_s", [30.0, 3600.0]),
];

impl Fatigue {
    /// The parameters in [`RANGES`] order.
    pub fn to_array(&self) -> [f64; 3] {
        [self.min_fitness, self.fatigue_time_s, self.recovery_time_s]
    }

    pub fn from_array([min_fitness, fatigue_time_s, recovery_time_s]: [f64; 3]) -> Self {
        Self {
            min_fitness,
            fatigue_time_s,
            recovery_time_s,
        }
    }

    /// `f_min ∈ [0, 1]`, both times positive, all finite: the ODE's own domain (a model file's
    /// fatigue is also within [`RANGES`], see [`Fatigue::check_ranges`]). Errors name the field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        for (name, v) in [
            ("fatigue_time_s", self.fatigue_time_s),
            ("recovery_time_s", self.recovery_time_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((name.into(), format!("must be positive, got {v}")));
            }
        }
        if !(0.0..=1.0).contains(&self.min_fitness) {
            return Err((
                "min_fitness".into(),
                format!("must lie in [0, 1], got {}", self.min_fitness),
            ));
        }
        Ok(())
    }

    /// Every parameter within the physiological [`RANGES`] of SPEC §4.5.
    pub fn check_ranges(&self) -> Result<(), (String, String)> {
        for (&(name, [lo, hi]), v) in RANGES.iter().zip(self.to_array()) {
            if !(lo..=hi).contains(&v) {
                return Err((
                    name.to_string(),
                    format!("must lie in [{lo}, {hi}], got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// The fitness `dt` seconds after `f` under a constant activation `a ∈ [0, 1]`: the exact
    /// solution `f∞ + (f − f∞) e^(−k dt)` of the module's ODE.
    pub fn advance(&self, f: f64, a: f64, dt: f64) -> f64 {
        let a = a.clamp(0.0, 1.0);
        let fatigue = a / self.fatigue_time_s;
        let recovery = (1.0 - a) / self.recovery_time_s;
        let k = fatigue + recovery;
        let f_inf = (self.min_fitness * fatigue + recovery) / k;
        f_inf + (f - f_inf) * (-k * dt).exp()
    }

    /// The fitness after a rest of `dt` seconds (no activation): `1 − (1 − f) e^(−dt/T_rec)`.
    pub fn recover(&self, f: f64, dt: f64) -> f64 {
        self.advance(f, 0.0, dt)
    }
}

/// An active moment scaled by the muscle's fitness: `f · M_a`, the fitness advanced every
/// step from the activation the wrapped moment reports ([`KneeMoment::activation`]); without
/// fatigue parameters, a strength that stays.
pub struct Fatigued {
    inner: Box<dyn KneeMoment>,
    fatigue: Option<Fatigue>,
    fitness: f64,
}

impl Fatigued {
    /// `inner` scaled by a fitness that starts at `fitness` (1 for a fresh muscle) and, with
    /// `fatigue`, tires and recovers.
    pub fn new(inner: Box<dyn KneeMoment>, fatigue: Option<Fatigue>, fitness: f64) -> Self {
        Self {
            inner,
            fatigue,
            fitness,
        }
    }

    /// The fitness now.
    pub fn fitness(&self) -> f64 {
        self.fitness
    }
}

impl KneeMoment for Fatigued {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn moment(&self, s: &KneeState) -> f64 {
        self.fitness * self.inner.moment(s)
    }

    /// The fitness over the step under the activation at its start, then the wrapped moment.
    fn advance(&mut self, s: &KneeState, dt: f64) {
        if let Some(f) = &self.fatigue {
            let a = self.inner.activation().unwrap_or(0.0);
            self.fitness = f.advance(self.fitness, a, dt);
        }
        self.inner.advance(s, dt);
    }

    fn activation(&self) -> Option<f64> {
        self.inner.activation()
    }

    fn fitness(&self) -> Option<f64> {
        Some(self.fitness)
    }

    fn internal_state(&self, out: &mut Vec<(&'static str, f64)>) {
        self.inner.internal_state(out);
        out.push(("fitness", self.fitness));
    }
}
