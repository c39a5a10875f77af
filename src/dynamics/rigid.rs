use super::{GRAVITY, SegmentModel};
use crate::subject::BodyParams;

/// Exact rigid-body equation of motion of the shank–foot (SPEC §2.1):
/// `I_k θ̈ = −g[(m1 r1 + m2 q2) sin θ + m2 r2 cos θ] + M_p + M_a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    pub body: BodyParams,
    /// Gravity (m/s²); [`GRAVITY`] unless a test turns it off.
    pub gravity: f64,
}

impl RigidBody {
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
}

impl SegmentModel for RigidBody {
    fn acceleration(&self, theta: f64, _omega: f64, moment: f64) -> f64 {
        (self.gravity_moment(theta) + moment) / self.body.knee_inertia()
    }
}
