use super::{GRAVITY, SegmentModel};
use crate::model::subject::BodyParams;

/// Exact rigid-body equation of motion of the shank–foot (SPEC §2.1):
/// `I_k θ̈ = −g[(m1 r1 + m2 q2) sin θ + m2 r2 cos θ] + M_p + M_a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidShankFoot {
    pub body: BodyParams,
    /// Gravity (m/s²); [`GRAVITY`] unless a test turns it off.
    pub gravity: f64,
}

impl RigidShankFoot {
    pub fn new(body: BodyParams) -> Self {
        Self {
            body,
            gravity: GRAVITY,
        }
    }

    /// Gravitational moment `M_g = −g[(m1 r1 + m2 q2) sin θ + m2 r2 cos θ]` (SPEC §2.1).
    pub fn gravity_moment(&self, theta: f64) -> f64 {
        let b = &self.body;
        -self.gravity * (b.shank_lever() * theta.sin() + b.m2 * b.r2 * theta.cos())
    }

    /// Where the leg rests under the passive moment `passive(θ)` (Nm at velocity 0): the
    /// stable root of `M_g(θ) + M_p(θ, 0) = 0` (SPEC §2.1; the net moment falls through zero)
    /// between −60° and 80° nearest `near` (rad), by a 0.5° scan and bisection. `None` if the
    /// leg has no rest angle there.
    pub fn rest_angle(&self, passive: impl Fn(f64) -> f64, near: f64) -> Option<f64> {
        let f = |theta: f64| self.gravity_moment(theta) + passive(theta);
        let grid: Vec<f64> = (0..=280)
            .map(|i| (-60.0 + 0.5 * i as f64).to_radians())
            .collect();
        let bracket = grid
            .windows(2)
            .filter(|w| f(w[0]) >= 0.0 && f(w[1]) < 0.0)
            .min_by(|a, b| {
                let d = |w: &&[f64]| (0.5 * (w[0] + w[1]) - near).abs();
                d(a).total_cmp(&d(b))
            })?;
        let (mut lo, mut hi) = (bracket[0], bracket[1]);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if f(mid) >= 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    }
}

impl SegmentModel for RigidShankFoot {
    fn acceleration(&self, theta: f64, _omega: f64, moment: f64) -> f64 {
        (self.gravity_moment(theta) + moment) / self.body.knee_inertia()
    }
}
