//! A knee joint of a world of your own (issue 24): the checks that the plugin's conventions
//! hold there (SPEC §1: θ = 0 with the shank hanging, extension positive) before the joint is
//! driven, and the multibody preparation the plugin needs (SPEC §2.3).

use nalgebra::{Rotation3, Unit, Vector3};
use rapier3d::prelude::*;

use super::plugin::{KneeJoint, PluginError};

/// Largest tilt of the knee axis out of the horizontal plane (deg).
pub const MAX_AXIS_TILT_DEG: f64 = 5.0;
/// Largest angle between gravity and the line from the knee to the shank–foot's centre of
/// mass at θ = 0 (deg): a foot in front of the shank leans it by a few degrees.
pub const MAX_HANG_DEG: f64 = 20.0;
/// The centre of mass's lean (rad) past which its side says which way extension turns.
const SIDE_RAD: f64 = 0.01;

/// Checks a revolute multibody joint against the knee's conventions and makes it a
/// [`KneeJoint`]. The knee angle is `θ = s (q − q₀)` of the joint's coordinate `q`:
/// [`zero_offset`](Self::zero_offset) sets `q₀` (where the shank hangs straight down, default
/// 0) and [`flexion_positive`](Self::flexion_positive) `s = −1` (default +1: the joint's
/// positive rotation extends the knee).
///
/// [`build`](Self::build) prepares the multibody ([`prepare_knee`]) and refuses, with the
/// angle it found:
/// - an axis tilted more than [`MAX_AXIS_TILT_DEG`] out of the horizontal;
/// - a shank–foot (the joint's child link and every link below it) whose centre of mass, at
///   θ = 0, is more than [`MAX_HANG_DEG`] from straight below the knee: it does not hang there;
/// - a shank–foot whose centre of mass lies on the side that `θ > 0` lowers: the foot sits in
///   front of the shank (SPEC §2.1), so extension must raise it; a flipped axis or sign would
///   reverse every moment. A centre of mass within 0.01 rad of the vertical cannot tell, and
///   is accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeJointBuilder {
    handle: MultibodyJointHandle,
    zero: f64,
    sign: f64,
}

impl KneeJointBuilder {
    /// The knee on revolute multibody joint `handle`: `θ = q` until told otherwise.
    pub fn new(handle: MultibodyJointHandle) -> Self {
        Self {
            handle,
            zero: 0.0,
            sign: 1.0,
        }
    }

    /// The joint coordinate `q₀` (rad) at which the shank hangs: θ = 0 there.
    pub fn zero_offset(self, q0_rad: f64) -> Self {
        Self {
            zero: q0_rad,
            ..self
        }
    }

    /// The joint's positive rotation flexes the knee: `θ = −(q − q₀)`.
    pub fn flexion_positive(self) -> Self {
        Self { sign: -1.0, ..self }
    }

    /// Prepares the joint's multibody, checks the conventions, and returns the knee.
    pub fn build(self, world: &mut PhysicsWorld) -> Result<KneeJoint, PluginError> {
        if !self.zero.is_finite() {
            return Err(PluginError::ZeroOffset(self.zero));
        }
        prepare_knee(world, self.handle)?;
        let joint = KneeJoint::new(world, self.handle)?.with_convention(self.zero, self.sign);
        let g = vector(world.gravity);
        if g.norm() == 0.0 {
            return Err(PluginError::NoGravity);
        }
        let down = g.normalize();
        let (axis, anchor) = joint.world_axis_and_anchor(world);
        let (axis, anchor) = (vector(axis), vector(anchor));
        let tilt = axis.dot(&down).abs().asin().to_degrees();
        if tilt > MAX_AXIS_TILT_DEG {
            return Err(PluginError::AxisTilted { tilt_deg: tilt });
        }
        let (mass, com) = subtree_mass(world, self.handle);
        if mass <= 0.0 {
            return Err(PluginError::Massless);
        }
        // The centre of mass as it would be at θ = 0: the joint turned back by s θ about its
        // axis.
        let turn =
            Rotation3::from_axis_angle(&Unit::new_normalize(axis), -self.sign * joint.angle(world));
        let arm = turn * (com - anchor);
        let hang = arm.angle(&down);
        if hang.to_degrees() > MAX_HANG_DEG {
            return Err(PluginError::NotHanging {
                angle_deg: hang.to_degrees(),
            });
        }
        // Gravity's moment about the extension direction s·axis at θ = 0: a foot in front
        // flexes the knee (moment < 0, SPEC §2.1's −g m2 r2).
        let lean = (self.sign * axis).dot(&arm.cross(&down)) / arm.norm();
        if lean > SIDE_RAD {
            return Err(PluginError::FlippedAxis {
                lean_deg: lean.asin().to_degrees(),
            });
        }
        Ok(joint)
    }
}

fn vector(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// The mass (kg) and world centre of mass of the joint's child link and every link below it.
fn subtree_mass(world: &PhysicsWorld, handle: MultibodyJointHandle) -> (f64, Vector3<f64>) {
    let (multibody, link_id) = world.multibody_joints.get(handle).expect("live joint");
    // Links are ordered parents first: a link is below the knee if its parent is.
    let mut below = vec![false; multibody.num_links()];
    let (mut mass, mut moment) = (0.0, Vector3::zeros());
    for (i, link) in multibody.links().enumerate() {
        below[i] = i == link_id || link.parent_id().is_some_and(|p| below[p]);
        if below[i] {
            let body = &world.bodies[link.rigid_body_handle()];
            let local = body.mass_properties().local_mprops;
            let com = vector(body.position().transform_point(local.local_com));
            mass += local.mass() as f64;
            moment += local.mass() as f64 * com;
        }
    }
    (mass, moment / mass.max(f64::MIN_POSITIVE))
}

/// What the plugin needs of the multibody that holds knee joint `handle` (SPEC §2.3): the
/// knee's own joint damping zeroed (rapier gives every multibody joint 0.1 Nm·s/rad, which
/// would damp the knee twice: the passive moment holds its viscosity) and every link's mass
/// properties made current (a multibody reads them as zero until they are recomputed). The
/// other joints of the multibody keep their damping. [`KneeJointBuilder::build`] calls it.
pub fn prepare_knee(
    world: &mut PhysicsWorld,
    handle: MultibodyJointHandle,
) -> Result<(), PluginError> {
    let (multibody, link_id) = world
        .multibody_joints
        .get_mut(handle)
        .ok_or(PluginError::NoSuchJoint(handle))?;
    let dof: usize = multibody
        .links()
        .take(link_id)
        .map(|l| l.joint().ndofs())
        .sum();
    let ndofs = multibody.link(link_id).expect("live link").joint().ndofs();
    for d in dof..dof + ndofs {
        multibody.damping_mut()[d] = 0.0;
    }
    let links: Vec<RigidBodyHandle> = multibody.links().map(|l| l.rigid_body_handle()).collect();
    for h in links {
        world.bodies[h].recompute_mass_properties_from_colliders(&world.colliders);
    }
    Ok(())
}
