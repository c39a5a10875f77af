//! Several legs in one rapier world, stepped together through the knee plugin: how
//! identification evaluates a population (one world per batch of candidates, DESIGN.md's
//! Evaluator). Each leg carries its own body and moments; the legs share no contacts and hang
//! from fixed thighs, so a leg's trajectory does not depend on which batch it is in (tested
//! bit for bit).

use rapier3d::prelude::*;

use super::plugin::{KneeActuator, KneeJoint, step_knees};
use super::stepping::Stepping;
use super::urdf::{LegModel, UrdfError};
use crate::model::moments::{KneeState, MomentSet};
use crate::model::subject::BodyParams;

/// One leg of a batch: its inertial parameters, moments and initial knee state.
pub struct LegSetup {
    pub body: BodyParams,
    pub moments: MomentSet,
    /// rad
    pub theta0: f64,
    /// rad/s
    pub omega0: f64,
}

/// Legs stepped together in one world, each its own run of `sim::run`.
pub struct LegBatch {
    world: PhysicsWorld,
    knees: Vec<KneeActuator>,
    states: Vec<KneeState>,
    t: f64,
}

impl LegBatch {
    pub fn new(
        model: &LegModel,
        stepping: Stepping,
        legs: Vec<LegSetup>,
    ) -> Result<Self, UrdfError> {
        let mut world = stepping.world();
        let mut knees = Vec::with_capacity(legs.len());
        for leg in legs {
            // All at the same place (they have no colliders): a leg's floating-point arithmetic
            // is then the same in any batch, at any position in it.
            let inserted = model.insert_into(&mut world, &leg.body, Pose::IDENTITY)?;
            let joint =
                KneeJoint::new(&mut world, inserted.knee).expect("the URDF knee is revolute");
            joint.set_state(&mut world, leg.theta0, leg.omega0);
            knees.push(KneeActuator::new(joint, leg.moments));
        }
        let n = knees.len();
        Ok(Self {
            world,
            knees,
            states: Vec::with_capacity(n),
            t: 0.0,
        })
    }

    pub fn len(&self) -> usize {
        self.knees.len()
    }

    pub fn is_empty(&self) -> bool {
        self.knees.is_empty()
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn dt(&self) -> f64 {
        self.world.integration_parameters.dt as f64
    }

    /// Knee angle of leg `i` (rad).
    pub fn angle(&self, i: usize) -> f64 {
        self.knees[i].drive.joint.angle(&self.world)
    }

    /// Leg `i`'s state or moment stopped being finite.
    pub fn failed(&self, i: usize) -> bool {
        self.knees[i].failed
    }

    /// Leg `i`'s state now (pulsewidth 0).
    pub fn state(&self, i: usize) -> KneeState {
        self.knees[i].state(&self.world, self.t, 0.0)
    }

    /// Leg `i`'s state at the start of the last step, with its pulsewidth.
    pub fn last_start(&self, i: usize) -> KneeState {
        self.states[i]
    }

    /// One step of every leg, leg `i` under `pulsewidths[i]` (µs). Allocates nothing.
    pub fn step(&mut self, pulsewidths: &[f64]) {
        step_knees(
            &mut self.world,
            &mut self.knees,
            self.t,
            pulsewidths,
            &mut self.states,
        )
        .expect("one pulsewidth per leg");
        self.t += self.dt();
    }
}
