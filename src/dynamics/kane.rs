use super::{GRAVITY, SegmentModel};
use crate::model::subject::BodyParams;

/// The papers' Kane equation, exactly as published, mapped to SPEC §1 (SPEC §2.2; 000 eq. 2–3,
/// 001 eq. 3): `(I1 + m1 r1² + m2 q2²) θ̈ = −g (m1 r1 + m2 q2) sin θ − m2 q2 r2 θ̇² + M_p + M_a`.
/// It drops the foot's offset `r2` from gravity and inertia and keeps a `θ̇²` term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kane {
    pub body: BodyParams,
    pub gravity: f64,
}

impl Kane {
    pub fn new(body: BodyParams) -> Self {
        Self {
            body,
            gravity: GRAVITY,
        }
    }

    /// `I1 + m1 r1² + m2 q2²` (SPEC §2.2).
    pub fn inertia(&self) -> f64 {
        let b = &self.body;
        b.i1 + b.m1 * b.r1 * b.r1 + b.m2 * b.q2 * b.q2
    }
}

impl SegmentModel for Kane {
    fn acceleration(&self, theta: f64, omega: f64, moment: f64) -> f64 {
        let b = &self.body;
        let gravity = -self.gravity * b.shank_lever() * theta.sin();
        let velocity = -b.m2 * b.q2 * b.r2 * omega * omega;
        (gravity + velocity + moment) / self.inertia()
    }
}
