//! The knee joint-torque plugin: every step it reads a revolute multibody joint's angle and
//! velocity, asks the knee moments, and applies their sum about the joint axis (SPEC §2.3).
//! It works on any revolute multibody joint, so a larger scene can carry one per knee.

use rapier3d::prelude::*;

use crate::model::moments::{KneeState, MomentSet};

/// The plugin cannot drive this joint.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PluginError {
    #[error("multibody joint {0:?} does not exist")]
    NoSuchJoint(MultibodyJointHandle),
    #[error("multibody joint {0:?} is not revolute (one free angular axis)")]
    NotRevolute(MultibodyJointHandle),
    #[error("{knees} knees but {pulsewidths} pulsewidths: one pulsewidth per knee")]
    Inputs { knees: usize, pulsewidths: usize },
    #[error("the knee's zero offset must be a finite angle (rad), got {0}")]
    ZeroOffset(f64),
    #[error("the world has no gravity: a knee's θ = 0 is where the shank hangs")]
    NoGravity,
    #[error(
        "the knee axis is tilted {tilt_deg:.1}° out of the horizontal plane (at most 5°): a knee turns about a horizontal axis"
    )]
    AxisTilted { tilt_deg: f64 },
    #[error("the shank–foot below the knee has no mass: give its bodies mass properties")]
    Massless,
    #[error(
        "at θ = 0 the shank–foot's centre of mass is {angle_deg:.1}° from straight below the knee (at most 20°): the shank must hang at θ = 0 (set the zero offset to the joint coordinate where it hangs)"
    )]
    NotHanging { angle_deg: f64 },
    #[error(
        "θ > 0 would lower the shank–foot's centre of mass, which leans {lean_deg:.1}° to the side extension raises it (the foot is in front): the axis is flipped; reverse it or use flexion_positive()"
    )]
    FlippedAxis { lean_deg: f64 },
}

/// A revolute multibody joint seen as a knee: angle, velocity, and torque about its axis.
/// The knee angle is `θ = s (q − q₀)` (SPEC §1: 0 hanging, extension positive) of the joint's
/// coordinate `q`, with `q₀` the coordinate where the shank hangs and `s = ±1` whether the
/// joint's positive rotation extends the knee; moments act as `s M` about the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeJoint {
    handle: MultibodyJointHandle,
    /// `q₀` (rad).
    zero: f64,
    /// `s`: +1 or −1.
    sign: f64,
}

impl KneeJoint {
    /// The joint as it is: `θ = q` (the project's own URDF leg). A joint of a world of your
    /// own is checked against gravity by [`KneeJointBuilder`](super::KneeJointBuilder).
    pub fn new(
        world: &mut PhysicsWorld,
        handle: MultibodyJointHandle,
    ) -> Result<Self, PluginError> {
        let (multibody, link_id) = world
            .multibody_joints
            .get_mut(handle)
            .ok_or(PluginError::NoSuchJoint(handle))?;
        // A fixed root counts as a free joint until the multibody reads the root body's type.
        multibody.forward_kinematics(&world.bodies, true);
        let joint = &multibody.link(link_id).expect("link of a live joint").joint;
        if joint.data.locked_axes != JointAxesMask::LOCKED_REVOLUTE_AXES {
            return Err(PluginError::NotRevolute(handle));
        }
        Ok(Self {
            handle,
            zero: 0.0,
            sign: 1.0,
        })
    }

    /// The multibody joint it drives.
    pub fn handle(&self) -> MultibodyJointHandle {
        self.handle
    }

    /// The same joint with `θ = sign (q − zero)`.
    pub(super) fn with_convention(self, zero: f64, sign: f64) -> Self {
        Self { zero, sign, ..self }
    }

    /// The joint's own coordinate `q` about its axis (rad).
    fn coordinate(&self, world: &PhysicsWorld) -> f64 {
        // The free angular axis of a revolute joint is its local X: coordinate 3 (SPEC §2.3).
        self.multibody(world).1.joint().coords()[3] as f64
    }

    fn multibody<'a>(&self, world: &'a PhysicsWorld) -> (&'a Multibody, &'a MultibodyLink) {
        let (multibody, link_id) = world.multibody_joints.get(self.handle).expect("live joint");
        (multibody, multibody.link(link_id).expect("live link"))
    }

    /// Knee angle `θ` (rad).
    pub fn angle(&self, world: &PhysicsWorld) -> f64 {
        self.sign * (self.coordinate(world) - self.zero)
    }

    /// Knee angular velocity `θ̇` (rad/s).
    pub fn velocity(&self, world: &PhysicsWorld) -> f64 {
        let (multibody, link) = self.multibody(world);
        self.sign * multibody.joint_velocity(link)[0] as f64
    }

    /// Places the knee at `angle` (rad) moving at `velocity` (rad/s) and updates the bodies.
    pub fn set_state(&self, world: &mut PhysicsWorld, angle: f64, velocity: f64) {
        let (angle, velocity) = (self.zero + self.sign * angle, self.sign * velocity);
        let current = self.coordinate(world);
        let (multibody, link_id) = world
            .multibody_joints
            .get_mut(self.handle)
            .expect("live joint");
        // Offset of this joint's degree of freedom in the generalized coordinates.
        let dof: usize = multibody
            .links()
            .take(link_id)
            .map(|l| l.joint().ndofs())
            .sum();
        let mut displacement = vec![0.0; multibody.ndofs()];
        displacement[dof] = (angle - current) as Real;
        multibody.apply_displacements(&displacement);
        multibody.generalized_velocity_mut()[dof] = velocity as Real;
        multibody.forward_kinematics(&world.bodies, false);
        multibody.update_rigid_bodies(&mut world.bodies, true);
    }

    /// The joint axis in world coordinates.
    fn world_axis(&self, world: &PhysicsWorld) -> (Vector, RigidBodyHandle, RigidBodyHandle) {
        let (multibody, link) = self.multibody(world);
        let parent = multibody
            .link(link.parent_id().expect("a revolute joint has a parent"))
            .expect("parent link");
        let parent_pose = parent.local_to_world();
        let local_axis = link.joint().data.local_frame1.rotation * Vector::X;
        (
            parent_pose.rotation * local_axis,
            parent.rigid_body_handle(),
            link.rigid_body_handle(),
        )
    }

    /// The joint axis and its anchor (the knee) in world coordinates.
    pub(super) fn world_axis_and_anchor(&self, world: &PhysicsWorld) -> (Vector, Vector) {
        let (multibody, link) = self.multibody(world);
        let parent = multibody
            .link(link.parent_id().expect("a revolute joint has a parent"))
            .expect("parent link");
        let frame = parent.local_to_world() * link.joint().data.local_frame1;
        (self.world_axis(world).0, frame.translation)
    }

    /// Adds `moment` (Nm) about the axis to the child link and its reaction to the parent
    /// (a fixed parent ignores it). Call [`clear_torques`] once per step before.
    pub fn add_moment(&self, world: &mut PhysicsWorld, moment: f64) {
        let (axis, parent, child) = self.world_axis(world);
        let torque = axis * (self.sign * moment) as Real;
        world.bodies[child].add_torque(torque, true);
        if world.bodies[parent].is_dynamic() {
            world.bodies[parent].add_torque(-torque, true);
        }
    }
}

/// Resets the user torques of every dynamic body: torques accumulate in rapier until reset.
pub fn clear_torques(world: &mut PhysicsWorld) {
    for (_, body) in world.bodies.iter_mut() {
        if body.is_dynamic() {
            body.reset_torques(false);
        }
    }
}

/// Where the plugin evaluates the moments: rapier holds a torque constant over the step, so
/// evaluating it at the step's start lags by `dt/2` (first order; 0.17° after 10 s with a stiff
/// spring). The plugin evaluates at the midpoint state predicted from the last measured
/// acceleration instead, which makes the held torque second-order accurate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MidpointPredictor {
    /// Knee acceleration over the last step (rad/s²).
    alpha: f64,
}

impl MidpointPredictor {
    /// The state half a step after `s`.
    pub fn predict(&self, s: &KneeState, dt: f64) -> KneeState {
        let h = dt / 2.0;
        KneeState {
            t: s.t + h,
            theta: s.theta + s.omega * h + self.alpha * h * h / 2.0,
            omega: s.omega + self.alpha * h,
            pulsewidth_us: s.pulsewidth_us,
        }
    }

    /// Records the step's velocity change.
    pub fn update(&mut self, omega_before: f64, omega_after: f64, dt: f64) {
        self.alpha = (omega_after - omega_before) / dt;
    }
}

/// The plugin's per-knee state: the joint and its midpoint predictor. Every driven knee steps
/// through these two calls, whoever owns the moments (a single leg, a batch, a scene).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeDrive {
    pub joint: KneeJoint,
    predictor: MidpointPredictor,
}

impl KneeDrive {
    /// The plugin on `joint`, its predictor at rest.
    pub fn new(joint: KneeJoint) -> Self {
        Self {
            joint,
            predictor: MidpointPredictor::default(),
        }
    }

    /// The knee's state at time `t` under pulsewidth `pw_us`.
    pub fn state(&self, world: &PhysicsWorld, t: f64, pw_us: f64) -> KneeState {
        KneeState {
            t,
            theta: self.joint.angle(world),
            omega: self.joint.velocity(world),
            pulsewidth_us: pw_us,
        }
    }

    /// Before the world steps: adds the moments' sum at the step's predicted midpoint state and
    /// returns it (Nm). User torques must have been cleared once this step ([`clear_torques`]).
    pub fn apply(&self, world: &mut PhysicsWorld, moments: &MomentSet, s: &KneeState) -> f64 {
        let dt = world.integration_parameters.dt as f64;
        let moment = moments.total(&self.predictor.predict(s, dt));
        if moment.is_finite() {
            self.joint.add_moment(world, moment);
        }
        moment
    }

    /// After the world stepped from `s`: records the step's acceleration for the next prediction.
    pub fn settle(&mut self, world: &PhysicsWorld, s: &KneeState) {
        let dt = world.integration_parameters.dt as f64;
        let omega = self.joint.velocity(world);
        self.predictor.update(s.omega, omega, dt);
    }
}

/// The plugin for one knee: the joint and the moments acting on it.
pub struct KneeActuator {
    pub drive: KneeDrive,
    pub moments: MomentSet,
    /// Set once the knee's state or moment stopped being finite; it gets no torque after.
    pub failed: bool,
}

impl KneeActuator {
    /// `joint` driven by `moments`, not failed.
    pub fn new(joint: KneeJoint, moments: MomentSet) -> Self {
        Self {
            drive: KneeDrive::new(joint),
            moments,
            failed: false,
        }
    }

    /// The knee's state at time `t` under pulsewidth `pw_us`.
    pub fn state(&self, world: &PhysicsWorld, t: f64, pw_us: f64) -> KneeState {
        self.drive.state(world, t, pw_us)
    }
}

/// One step of a scene with any number of driven knees: reset torques once, apply each knee's
/// moment at its predicted midpoint state, step the world, advance the moments' internal
/// state. `pulsewidths[i]` stimulates knee `i`; `states` receives the states at the step's
/// start (reused, so a loop allocates nothing). A knee whose state or moment stops being
/// finite is marked [`KneeActuator::failed`] and gets no torque from then on; the others go on.
pub fn step_knees(
    world: &mut PhysicsWorld,
    knees: &mut [KneeActuator],
    t: f64,
    pulsewidths: &[f64],
    states: &mut Vec<KneeState>,
) -> Result<(), PluginError> {
    read_knees(world, knees, t, pulsewidths, states)?;
    clear_torques(world);
    apply_knees(world, knees, states);
    world.step();
    settle_knees(world, knees, states);
    Ok(())
}

/// Every knee's state at time `t`, knee `i` under `pulsewidths[i]`, into `states` (reused).
pub fn read_knees(
    world: &PhysicsWorld,
    knees: &[KneeActuator],
    t: f64,
    pulsewidths: &[f64],
    states: &mut Vec<KneeState>,
) -> Result<(), PluginError> {
    if pulsewidths.len() != knees.len() {
        return Err(PluginError::Inputs {
            knees: knees.len(),
            pulsewidths: pulsewidths.len(),
        });
    }
    states.clear();
    states.extend(
        knees
            .iter()
            .zip(pulsewidths)
            .map(|(k, &pw)| k.state(world, t, pw)),
    );
    Ok(())
}

/// The plugin's half of a step before the world steps: every knee adds its moment (at its
/// predicted midpoint state from `states[i]`, its state at the step's start) to the user
/// torques, beside whatever other actuators added since the torques were cleared
/// ([`clear_torques`], once per step). A knee whose state or moment is not finite is marked
/// [`KneeActuator::failed`].
pub fn apply_knees(world: &mut PhysicsWorld, knees: &mut [KneeActuator], states: &[KneeState]) {
    for (knee, s) in knees.iter_mut().zip(states) {
        let finite = s.theta.is_finite() && s.omega.is_finite();
        knee.failed =
            knee.failed || !finite || !knee.drive.apply(world, &knee.moments, s).is_finite();
    }
}

/// The plugin's half of a step after the world stepped from `states`: predictors and the
/// moments' internal states advance.
pub fn settle_knees(world: &PhysicsWorld, knees: &mut [KneeActuator], states: &[KneeState]) {
    let dt = world.integration_parameters.dt as f64;
    for (knee, s) in knees.iter_mut().zip(states) {
        if !knee.failed {
            knee.drive.settle(world, s);
            knee.moments.advance(s, dt);
        }
    }
}

/// [`step_knees`] returning the states at the step's start.
pub fn step_with_knees(
    world: &mut PhysicsWorld,
    knees: &mut [KneeActuator],
    t: f64,
    pulsewidths: &[f64],
) -> Result<Vec<KneeState>, PluginError> {
    let mut states = Vec::with_capacity(knees.len());
    step_knees(world, knees, t, pulsewidths, &mut states)?;
    Ok(states)
}
