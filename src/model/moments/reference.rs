//! The physiological reference plant that generates the synthetic experiments (SPEC §4).
//! It is deliberately not a fuzzy model: the identification must recover it.

use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

use super::activation::DelayedLag;
use super::{KneeMoment, KneeState};

type FieldError = (String, String);

fn check_finite(fields: &[(&str, f64)]) -> Result<(), FieldError> {
    for (name, v) in fields {
        if !v.is_finite() {
            return Err((name.to_string(), format!("must be finite, got {v}")));
        }
    }
    Ok(())
}

fn check_positive(fields: &[(&str, f64)]) -> Result<(), FieldError> {
    for (name, v) in fields {
        if !(v.is_finite() && *v > 0.0) {
            return Err((name.to_string(), format!("must be positive, got {v}")));
        }
    }
    Ok(())
}

/// Passive viscoelasticity, Ferrarin–Pedotti exponential + Riener–Edrich end range (SPEC §4.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassiveReference {
    /// `λ` (Nm/rad)
    pub lambda_nm_per_rad: f64,
    /// `E` (1/rad)
    pub e_per_rad: f64,
    /// `ω` (rad), elastic rest angle in `θk`
    pub omega_rad: f64,
    /// `a` (-), end-range stiffness offset
    pub a: f64,
    /// `b` (1/deg), end-range stiffness slope
    pub b_per_deg: f64,
    /// `B` (Nm·s/rad), viscous damping
    pub viscous_nms_per_rad: f64,
    /// `c` (Nm), smooth Coulomb friction
    pub coulomb_nm: f64,
    /// `ε` (rad/s), width of the Coulomb tanh
    pub coulomb_eps_rad_s: f64,
}

impl Default for PassiveReference {
    /// The SPEC §4.1 values.
    fn default() -> Self {
        Self {
            lambda_nm_per_rad: 41.208,
            e_per_rad: 2.024,
            omega_rad: 2.918,
            a: 2.22,
            b_per_deg: 0.150,
            viscous_nms_per_rad: 0.27,
            coulomb_nm: 0.10,
            coulomb_eps_rad_s: 0.05,
        }
    }
}

impl PassiveReference {
    pub(crate) fn validate(&self) -> Result<(), FieldError> {
        check_finite(&[
            ("lambda_nm_per_rad", self.lambda_nm_per_rad),
            ("e_per_rad", self.e_per_rad),
            ("omega_rad", self.omega_rad),
            ("a", self.a),
            ("b_per_deg", self.b_per_deg),
            ("viscous_nms_per_rad", self.viscous_nms_per_rad),
            ("coulomb_nm", self.coulomb_nm),
        ])?;
        check_positive(&[("coulomb_eps_rad_s", self.coulomb_eps_rad_s)])
    }

    /// Elastic moment `−λ e^(−E θk) (θk − ω)`, `θk = θ + π/2` (SPEC §4.1, Ferrarin–Pedotti).
    pub fn elastic(&self, theta: f64) -> f64 {
        let theta_k = theta + FRAC_PI_2;
        -self.lambda_nm_per_rad * (-self.e_per_rad * theta_k).exp() * (theta_k - self.omega_rad)
    }

    /// End-range moment `−exp(a − b φK)`, `φK = 90 − θ` in degrees (SPEC §4.1, Riener–Edrich).
    pub fn end_range(&self, theta: f64) -> f64 {
        let phi_k = 90.0 - theta.to_degrees();
        -(self.a - self.b_per_deg * phi_k).exp()
    }

    /// Viscous moment `−B θ̇ − c tanh(θ̇/ε)` (SPEC §4.1).
    pub fn viscous(&self, omega: f64) -> f64 {
        -self.viscous_nms_per_rad * omega
            - self.coulomb_nm * (omega / self.coulomb_eps_rad_s).tanh()
    }

    /// `M_p` of SPEC §4.1.
    pub fn total(&self, theta: f64, omega: f64) -> f64 {
        self.elastic(theta) + self.end_range(theta) + self.viscous(omega)
    }
}

impl KneeMoment for PassiveReference {
    fn name(&self) -> &str {
        "passive_reference"
    }
    fn moment(&self, s: &KneeState) -> f64 {
        self.total(s.theta, s.omega)
    }
}

pub use super::fatigue::Fatigue;

/// Active FES moment: Ding recruitment, delay, first-order activation, angle and velocity
/// factors (SPEC §4.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActiveReference {
    /// Recruitment threshold pulsewidth (µs).
    pub threshold_us: f64,
    /// Recruitment scale (µs).
    pub scale_us: f64,
    /// `τ_a` (s)
    pub activation_time_s: f64,
    /// `δ` (s)
    pub delay_s: f64,
    /// `M_max` (Nm)
    pub max_moment_nm: f64,
    /// Flexion of maximal moment (deg).
    pub optimal_flexion_deg: f64,
    /// Width of the moment–angle Gaussian (deg).
    pub angle_width_deg: f64,
    /// Slope of the moment–velocity factor (s/rad).
    pub velocity_slope_s_per_rad: f64,
    /// Clamp of the moment–velocity factor.
    pub velocity_factor_range: [f64; 2],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fatigue: Option<Fatigue>,
}

impl Default for ActiveReference {
    /// The SPEC §4.2 values, fatigue off.
    fn default() -> Self {
        Self {
            threshold_us: 131.4,
            scale_us: 194.1,
            activation_time_s: 0.30,
            delay_s: 0.05,
            max_moment_nm: 25.0,
            optimal_flexion_deg: 60.0,
            angle_width_deg: 60.0,
            velocity_slope_s_per_rad: 0.10,
            velocity_factor_range: [0.5, 1.2],
            fatigue: None,
        }
    }
}

impl ActiveReference {
    pub(crate) fn validate(&self) -> Result<(), FieldError> {
        check_positive(&[
            ("scale_us", self.scale_us),
            ("activation_time_s", self.activation_time_s),
            ("angle_width_deg", self.angle_width_deg),
        ])?;
        check_finite(&[
            ("threshold_us", self.threshold_us),
            ("max_moment_nm", self.max_moment_nm),
            ("optimal_flexion_deg", self.optimal_flexion_deg),
            ("velocity_slope_s_per_rad", self.velocity_slope_s_per_rad),
        ])?;
        if !(self.delay_s.is_finite() && self.delay_s >= 0.0) {
            return Err((
                "delay_s".into(),
                format!("must be >= 0, got {}", self.delay_s),
            ));
        }
        let [lo, hi] = self.velocity_factor_range;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err((
                "velocity_factor_range".into(),
                format!("must be [min, max] with min <= max, got [{lo}, {hi}]"),
            ));
        }
        if let Some(f) = &self.fatigue {
            f.validate()
                .map_err(|(field, reason)| (format!("fatigue.{field}"), reason))?;
        }
        Ok(())
    }

    /// Recruitment `r(PW) = 1 − exp(−(PW − PW_thr)/PW_s)` above threshold, else 0 (SPEC §4.2, Ding).
    pub fn recruitment(&self, pw_us: f64) -> f64 {
        super::activation::recruitment(pw_us, self.threshold_us, self.scale_us)
    }

    /// Moment–angle factor `exp(−((φK − 60)/60)²)`, `φK = 90 − θ` in degrees (SPEC §4.2).
    pub fn angle_factor(&self, theta: f64) -> f64 {
        let phi_k = 90.0 - theta.to_degrees();
        let x = (phi_k - self.optimal_flexion_deg) / self.angle_width_deg;
        (-x * x).exp()
    }

    /// Moment–velocity factor `clamp(1 − 0.10 θ̇, 0.5, 1.2)`, `θ̇` in rad/s (SPEC §4.2).
    pub fn velocity_factor(&self, omega: f64) -> f64 {
        let [lo, hi] = self.velocity_factor_range;
        (1.0 - self.velocity_slope_s_per_rad * omega).clamp(lo, hi)
    }

    /// The moment-producing plugin, activation `a = 0` and full fitness at the start.
    pub fn plant(&self) -> ActiveReferenceMoment {
        self.plant_with_fitness(1.0)
    }

    /// The plugin at rest with the muscle's fitness `fitness` (a later trial of a session,
    /// SPEC §4.5; ignored without fatigue).
    pub fn plant_with_fitness(&self, fitness: f64) -> ActiveReferenceMoment {
        ActiveReferenceMoment {
            params: *self,
            lag: DelayedLag::new([self.activation_time_s; 2], self.delay_s),
            fitness: if self.fatigue.is_some() { fitness } else { 1.0 },
        }
    }
}

/// [`ActiveReference`] with its state: activation `a` (the delayed lag of the recruitment)
/// and fitness.
#[derive(Debug, Clone)]
pub struct ActiveReferenceMoment {
    pub params: ActiveReference,
    lag: DelayedLag,
    fitness: f64,
}

impl ActiveReferenceMoment {
    /// Current activation `a ∈ [0, 1]`.
    pub fn activation(&self) -> f64 {
        self.lag.value()
    }
}

impl KneeMoment for ActiveReferenceMoment {
    fn name(&self) -> &str {
        "active_reference"
    }

    /// `M_a = M_max · a · f(φK) · g(θ̇)` (SPEC §4.2), times fitness when fatigue is on.
    fn moment(&self, s: &KneeState) -> f64 {
        let p = &self.params;
        p.max_moment_nm
            * self.activation()
            * self.fitness
            * p.angle_factor(s.theta)
            * p.velocity_factor(s.omega)
    }

    /// `τ_a ȧ = r(PW(t − δ)) − a`, integrated exactly for the step's piecewise-constant input
    /// (SPEC §4.2; `r` is memoryless, so delaying the recruitment is delaying the pulsewidth).
    fn advance(&mut self, s: &KneeState, dt: f64) {
        if let Some(f) = self.params.fatigue {
            self.fitness = f.advance(self.fitness, self.activation(), dt);
        }
        self.lag
            .advance(s.t, self.params.recruitment(s.pulsewidth_us), dt);
    }

    fn activation(&self) -> Option<f64> {
        Some(self.lag.value())
    }

    fn fitness(&self) -> Option<f64> {
        self.params.fatigue.map(|_| self.fitness)
    }

    fn internal_state(&self, out: &mut Vec<(&'static str, f64)>) {
        out.push(("activation", self.lag.value()));
        if self.params.fatigue.is_some() {
            out.push(("fitness", self.fitness));
        }
    }
}
