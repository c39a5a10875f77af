//! The physics-engine leg (SPEC §2.3): URDF → rapier multibody, and the knee joint-torque
//! plugin that applies the knee moments every step.

mod batch;
mod leg;
mod limb;
pub mod plugin;
mod urdf;

pub use batch::{LegBatch, LegSetup};
pub use leg::{EngineLeg, LinkMass, Stepping};
pub use limb::{InsertedLimb, LimbModel, LimbSetup, SIDES, SideBody, VisualBox};
pub use plugin::{
    KneeActuator, KneeDrive, KneeJoint, MidpointPredictor, PluginError, apply_knees, clear_torques,
    settle_knees, step_knees, step_with_knees,
};
pub use urdf::{InsertedLeg, KNEE_JOINT, LegModel, UrdfError};
