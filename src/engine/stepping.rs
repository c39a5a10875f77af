//! The engine's time step.

use rapier3d::prelude::*;

use crate::dynamics::GRAVITY;

/// Time step and rapier substeps (`num_solver_iterations`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stepping {
    pub dt: f64,
    pub substeps: usize,
}

impl Stepping {
    /// An empty rapier world with this stepping and gravity along −z.
    pub fn world(&self) -> PhysicsWorld {
        let mut world = PhysicsWorld {
            gravity: Vector::new(0.0, 0.0, -GRAVITY as Real),
            ..Default::default()
        };
        world.integration_parameters.dt = self.dt as Real;
        world.integration_parameters.num_solver_iterations = self.substeps.max(1);
        world
    }
}
