//! The physics-engine leg: a rapier multibody built from the URDF with the knee plugin on it.

use rapier3d::prelude::*;

use super::plugin::{KneeDrive, KneeJoint, clear_torques};
use super::stepping::Stepping;
use super::urdf::{LegModel, UrdfError};
use crate::dynamics::{KneePlant, LinkPose};
use crate::model::moments::{KneeState, MomentSet};
use crate::model::subject::BodyParams;

/// Mass properties of one link as rapier holds them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkMass {
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub local_com: [f64; 3],
    /// Inertia tensor about the COM in the link frame (kg m², symmetric).
    pub inertia: [[f64; 3]; 3],
}

/// The URDF leg in a rapier world, knee driven by the plugin.
pub struct EngineLeg {
    world: PhysicsWorld,
    knee: KneeDrive,
    /// Thigh and shank–foot.
    links: [RigidBodyHandle; 2],
    /// The foot's frame in the shank's (m).
    ankle: Vector,
    t: f64,
}

impl EngineLeg {
    /// Builds a world from the parsed leg with `body`'s inertial parameters, knee at `theta0`
    /// (rad) moving at `omega0` (rad/s).
    pub fn new(
        model: &LegModel,
        body: &BodyParams,
        theta0: f64,
        omega0: f64,
        stepping: Stepping,
    ) -> Result<Self, UrdfError> {
        let mut world = stepping.world();
        let leg = model.insert_into(&mut world, body, Pose::IDENTITY)?;
        let knee = KneeJoint::new(&mut world, leg.knee).expect("the URDF knee is revolute");
        knee.set_state(&mut world, theta0, omega0);
        let [x, y, z] = model.ankle_in_shank(body.q2);
        Ok(Self {
            world,
            knee: KneeDrive::new(knee),
            links: leg.links,
            ankle: Vector::new(x as Real, y as Real, z as Real),
            t: 0.0,
        })
    }

    /// Gravity along −z (m/s²); 0 for the zero-gravity checks.
    pub fn set_gravity(&mut self, g: f64) {
        self.world.gravity = Vector::new(0.0, 0.0, -g as Real);
    }

    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// Mass properties of the thigh and the shank–foot as loaded into rapier.
    pub fn link_masses(&self) -> [LinkMass; 2] {
        self.links.map(|h| {
            let p = self.world.bodies[h].mass_properties().local_mprops;
            let com = p.local_com;
            let m = p.reconstruct_inertia_matrix();
            LinkMass {
                mass: p.mass() as f64,
                local_com: [com.x as f64, com.y as f64, com.z as f64],
                inertia: [m.x_axis, m.y_axis, m.z_axis]
                    .map(|c| [c.x as f64, c.y as f64, c.z as f64]),
            }
        })
    }
}

impl KneePlant for EngineLeg {
    fn state(&self) -> KneeState {
        KneeState {
            t: self.t,
            theta: self.knee.joint.angle(&self.world),
            omega: self.knee.joint.velocity(&self.world),
            pulsewidth_us: 0.0,
        }
    }

    /// Knee plugin: reset torques, apply the moments' sum at the predicted midpoint state,
    /// step rapier.
    fn step(&mut self, moments: &MomentSet, s: &KneeState) -> bool {
        clear_torques(&mut self.world);
        let moment = self.knee.apply(&mut self.world, moments, s);
        self.world.step();
        self.knee.settle(&self.world, s);
        self.t += self.dt();
        moment.is_finite()
    }

    fn dt(&self) -> f64 {
        self.world.integration_parameters.dt as f64
    }

    fn link_poses(&self) -> [LinkPose; 3] {
        let pose = |p: &Pose| {
            let (t, r) = (p.translation, p.rotation);
            LinkPose {
                translation: [t.x, t.y, t.z],
                rotation_xyzw: [r.x, r.y, r.z, r.w],
            }
        };
        let [thigh, shank] = self.links.map(|h| *self.world.bodies[h].position());
        let foot = shank * Pose::from_translation(self.ankle);
        [pose(&thigh), pose(&shank), pose(&foot)]
    }
}
