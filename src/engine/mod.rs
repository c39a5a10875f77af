//! The physics-engine leg (SPEC §2.3): URDF → rapier multibody, and the knee joint-torque
//! plugin that applies the knee moments every step.

mod leg;
pub mod plugin;
mod urdf;

pub use leg::{EngineLeg, LinkMass, Stepping};
pub use plugin::{KneeActuator, KneeJoint, MidpointPredictor, PluginError, step_with_knees};
pub use urdf::{FOOT_OWN_INERTIA, InsertedLeg, KNEE_JOINT, LegModel, UrdfError};
