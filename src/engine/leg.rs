//! The physics-engine leg: a rapier multibody built from the URDF with the knee plugin on it.

use rapier3d::prelude::*;

use super::plugin::{KneeJoint, MidpointPredictor, clear_torques};
use super::urdf::{LegModel, UrdfError};
use crate::dynamics::{GRAVITY, KneePlant, LinkPose};
use crate::moments::{KneeState, MomentSet};
use crate::subject::BodyParams;

/// Time step and rapier substeps (`num_solver_iterations`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stepping {
    pub dt: f64,
    pub substeps: usize,
}

/// Mass properties of one link as rapier holds them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkMass {
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub local_com: [f64; 3],
    /// Principal inertia about the COM (kg m²).
    pub principal_inertia: [f64; 3],
}

/// The URDF leg in a rapier world, knee driven by the plugin.
pub struct EngineLeg {
    world: PhysicsWorld,
    knee: KneeJoint,
    /// Thigh, shank, foot.
    links: [RigidBodyHandle; 3],
    predictor: MidpointPredictor,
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
        let mut world = PhysicsWorld {
            gravity: Vector::new(0.0, 0.0, -GRAVITY as Real),
            ..Default::default()
        };
        world.integration_parameters.dt = stepping.dt as Real;
        world.integration_parameters.num_solver_iterations = stepping.substeps.max(1);
        let leg = model.insert_into(&mut world, body, Pose::IDENTITY)?;
        let knee = KneeJoint::new(&mut world, leg.knee).expect("the URDF knee is revolute");
        let links = leg.links;
        knee.set_state(&mut world, theta0, omega0);
        Ok(Self {
            world,
            knee,
            links,
            predictor: MidpointPredictor::default(),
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

    /// Mass properties of thigh, shank and foot as loaded into rapier.
    pub fn link_masses(&self) -> [LinkMass; 3] {
        self.links.map(|h| {
            let p = self.world.bodies[h].mass_properties().local_mprops;
            let com = p.local_com;
            let inertia = p.principal_inertia();
            LinkMass {
                mass: p.mass() as f64,
                local_com: [com.x as f64, com.y as f64, com.z as f64],
                principal_inertia: [inertia.x as f64, inertia.y as f64, inertia.z as f64],
            }
        })
    }
}

impl KneePlant for EngineLeg {
    fn state(&self) -> KneeState {
        KneeState {
            t: self.t,
            theta: self.knee.angle(&self.world),
            omega: self.knee.velocity(&self.world),
            pulsewidth_us: 0.0,
        }
    }

    /// Knee plugin: reset torques, apply the moments' sum at the predicted midpoint state,
    /// step rapier.
    fn step(&mut self, moments: &MomentSet, s: &KneeState) {
        let dt = self.dt();
        clear_torques(&mut self.world);
        let mid = self.predictor.predict(s, dt);
        self.knee.add_moment(&mut self.world, moments.total(&mid));
        self.world.step();
        let omega = self.knee.velocity(&self.world);
        self.predictor.update(s.omega, omega, dt);
        self.t += dt;
    }

    fn dt(&self) -> f64 {
        self.world.integration_parameters.dt as f64
    }

    fn link_poses(&self) -> [LinkPose; 3] {
        self.links.map(|h| {
            let p = self.world.bodies[h].position();
            let (t, r) = (p.translation, p.rotation);
            LinkPose {
                translation: [t.x, t.y, t.z],
                rotation_xyzw: [r.x, r.y, r.z, r.w],
            }
        })
    }
}
