//! Segment dynamics of the shank–foot about the knee (SPEC §2): the exact rigid body (§2.1),
//! the Kane form as published (§2.2), and the fixed-step RK4 that integrates either.
//! The physics-engine leg implements the same [`KneePlant`] interface.

mod kane;
mod kinematics;
mod rigid;
mod rk4;

pub use kane::Kane;
pub use kinematics::{LegGeometry, LinkPose};
pub use rigid::RigidShankFoot;
pub use rk4::Rk4Plant;

use crate::model::moments::{KneeState, MomentSet};

/// Standard gravity (m/s²).
pub const GRAVITY: f64 = 9.81;

/// A model that gives the knee acceleration `θ̈` for a state and a total applied moment.
pub trait SegmentModel: Send {
    /// `θ̈` (rad/s²) at angle `theta` (rad), velocity `omega` (rad/s) under `moment` (Nm).
    fn acceleration(&self, theta: f64, omega: f64, moment: f64) -> f64;
}

/// Anything that simulates one knee step by step: the RK4 references and the rapier leg.
pub trait KneePlant {
    /// Time, angle and velocity now (the pulsewidth field is the caller's to fill).
    fn state(&self) -> KneeState;
    /// Advances one step of `dt()` from `start` (this plant's `state()` with the step's
    /// pulsewidth), the moments evaluated as the integrator needs them. `false` if a moment it
    /// evaluated was not finite: the step is then not to be trusted, and every loop ends the
    /// run there (a moment failure).
    fn step(&mut self, moments: &MomentSet, start: &KneeState) -> bool;
    /// Step length (s).
    fn dt(&self) -> f64;
    /// World poses of thigh, shank and foot, for recordings.
    fn link_poses(&self) -> [LinkPose; 3];
}
