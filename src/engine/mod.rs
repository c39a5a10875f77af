//! The physics-engine leg (SPEC §2.3): URDF → rapier multibody, and the knee joint-torque
//! plugin that applies the knee moments every step. Without the `tool` feature, only the
//! plugin, its joint checks, the shank–foot's mass properties and the step.

#[cfg(feature = "tool")]
mod batch;
pub mod knee;
mod knee_joint;
#[cfg(feature = "tool")]
mod leg;
#[cfg(feature = "tool")]
mod limb;
mod mass;
pub mod plugin;
mod stepping;
#[cfg(feature = "tool")]
mod urdf;

#[cfg(feature = "tool")]
pub use batch::{LegBatch, LegSetup};
pub use knee_joint::{KneeJointBuilder, MAX_AXIS_TILT_DEG, MAX_HANG_DEG, prepare_knee};
#[cfg(feature = "tool")]
pub use leg::{EngineLeg, LinkMass};
#[cfg(feature = "tool")]
pub use limb::{InsertedLimb, LimbModel, LimbSetup, SIDES, SideBody, VisualBox};
pub use mass::{shank_foot_mass, shank_foot_mass_along};
pub use plugin::{
    KneeActuator, KneeDrive, KneeJoint, MidpointPredictor, PluginError, apply_knees, clear_torques,
    read_knees, settle_knees, step_knees, step_with_knees,
};
pub use stepping::Stepping;
#[cfg(feature = "tool")]
pub use urdf::{InsertedLeg, KNEE_JOINT, LegModel, UrdfError};
