//! The knee as a library for rapier users (issue 24): an identified model file loaded as
//! moments and mass properties ([`KneeModel`]), attached to a revolute joint of your own world
//! ([`KneeJointBuilder`] checks it), and stepped with its clock and stimulation ([`KneeSet`]).
//!
//! ```no_run
//! use fesknee::engine::knee::{KneeJointBuilder, KneeModel, KneeSet};
//! # fn run(world: &mut fesknee::rapier3d::prelude::PhysicsWorld,
//! #        joint: fesknee::rapier3d::prelude::MultibodyJointHandle)
//! #     -> Result<(), Box<dyn std::error::Error>> {
//! let model = KneeModel::load("out/model.json".as_ref())?;
//! let mut knees = KneeSet::new();
//! let knee = knees.insert(KneeJointBuilder::new(joint).build(world)?, model.moments());
//! for _ in 0..2000 {
//!     knees.set_pulsewidth(knee, 250.0)?;
//!     knees.step(world)?;
//! }
//! println!("θ = {:.2}°", knees.angle(knee, world).to_degrees());
//! # Ok(()) }
//! ```

use std::path::Path;

use rapier3d::prelude::*;

use crate::dynamics::RigidShankFoot;
use crate::engine::{KneeActuator, KneeJoint, PluginError, apply_knees, read_knees, settle_knees};
use crate::formats::stimulation::MAX_PULSEWIDTH_US;
use crate::model::moments::fatigue::Fatigued;
use crate::model::moments::fuzzy::FuzzyActive;
use crate::model::moments::passive::PassiveMoment;
use crate::model::moments::{KneeState, MomentSet};
use crate::model::subject::BodyParams;
use crate::model::{ModelError, ModelFile};

pub use crate::engine::{
    KneeJointBuilder, MAX_AXIS_TILT_DEG, MAX_HANG_DEG, prepare_knee, shank_foot_mass_along,
};

/// Why a model file cannot drive a knee.
#[derive(Debug, thiserror::Error)]
pub enum KneeModelError {
    #[error(transparent)]
    Load(#[from] ModelError),
    #[error(
        "{0} has no complete model (body, passive and active): fit stage 2 (the FES trial) first"
    )]
    Incomplete(String),
    #[error("the model's fuzzy system is invalid: {0}")]
    Fuzzy(#[from] crate::fuzzy::FisError),
    #[error("the model's passive moment never balances gravity between −60° and 80°")]
    NoRest,
    #[error(
        "mass properties: {what} must be a finite, non-zero vector{also}, got [{}, {}, {}]",
        got[0],
        got[1],
        got[2]
    )]
    Direction {
        what: &'static str,
        also: &'static str,
        got: [f64; 3],
    },
}

/// A complete identified model (body, passive and active moment, activation and fatigue as
/// fitted), ready to drive a knee.
#[derive(Debug, Clone)]
pub struct KneeModel {
    file: ModelFile,
    body: BodyParams,
    passive: PassiveMoment,
    active: FuzzyActive,
    rest: f64,
}

impl KneeModel {
    /// Reads a model file (`fesknee fit active` or `fit session`) and checks it is complete.
    pub fn load(path: &Path) -> Result<Self, KneeModelError> {
        Self::from_file(ModelFile::load(path)?)
    }

    /// A model file already read (or built): checked complete, its fuzzy systems built and
    /// its rest angle found.
    pub fn from_file(file: ModelFile) -> Result<Self, KneeModelError> {
        let incomplete = || KneeModelError::Incomplete(file.subject.clone());
        let body = file.body.ok_or_else(incomplete)?;
        let passive = file.passive_model().ok_or_else(incomplete)?.moment()?;
        let active = file
            .active
            .as_ref()
            .ok_or_else(incomplete)?
            .knee_moment(file.activation.as_ref())?;
        let rest = RigidShankFoot::new(body)
            .rest_angle(|theta| passive.eval_deg(theta.to_degrees(), 0.0), 0.0)
            .ok_or(KneeModelError::NoRest)?;
        Ok(Self {
            file,
            body,
            passive,
            active,
            rest,
        })
    }

    /// The model file it was read from.
    pub fn file(&self) -> &ModelFile {
        &self.file
    }

    /// The identified inertial parameters (SPEC §2.1).
    pub fn body(&self) -> &BodyParams {
        &self.body
    }

    /// The knee angle (rad) where gravity and the passive moment balance at rest.
    pub fn rest_angle(&self) -> f64 {
        self.rest
    }

    /// The passive moments (the papers' fuzzy part, SPEC §3.2, and stage 2's correction) and
    /// the fuzzy active moment (SPEC §3.3).
    pub fn parts(&self) -> (&PassiveMoment, &FuzzyActive) {
        (&self.passive, &self.active)
    }

    /// The knee's moments for a fresh muscle: the passive moment and the active one, which
    /// tires and recovers if the model has a fatigue (SPEC §4.5).
    pub fn moments(&self) -> MomentSet {
        self.moments_at(1.0)
    }

    /// [`KneeModel::moments`] with the muscle's fitness starting at `fitness` (0–1.5: a tired
    /// muscle, or a calibration's strength).
    pub fn moments_at(&self, fitness: f64) -> MomentSet {
        let active: Box<dyn crate::model::moments::KneeMoment> = match (self.file.fatigue, fitness)
        {
            (None, 1.0) => Box::new(self.active.clone()),
            (fatigue, _) => Box::new(Fatigued::new(
                Box::new(self.active.clone()),
                fatigue,
                fitness,
            )),
        };
        let mut moments = self.passive.clone().into_moments();
        moments.push(active);
        MomentSet::new(moments)
    }

    /// The shank–foot's mass properties for a rapier body in the shank's frame, its origin at
    /// the knee: the ankle along `ankle_direction` (the model's `q2` from the knee) and the
    /// foot pointing along `forward` (perpendicular to the shank, within 1°). Both need not be
    /// unit vectors.
    pub fn mass_properties(
        &self,
        ankle_direction: [f64; 3],
        forward: [f64; 3],
    ) -> Result<MassProperties, KneeModelError> {
        let unit = |v: [f64; 3], what, also| {
            let n = v.iter().map(|c| c * c).sum::<f64>().sqrt();
            if n.is_finite() && n > 0.0 {
                Ok(v.map(|c| c / n))
            } else {
                Err(KneeModelError::Direction { what, also, got: v })
            }
        };
        let shank = unit(ankle_direction, "the ankle direction", "")?;
        let foot = unit(forward, "the foot's forward", "")?;
        let cos: f64 = shank.iter().zip(&foot).map(|(a, b)| a * b).sum();
        if cos.abs() > 1f64.to_radians().sin() {
            return Err(KneeModelError::Direction {
                what: "the foot's forward",
                also: " perpendicular to the shank (within 1°)",
                got: forward,
            });
        }
        Ok(shank_foot_mass_along(
            &self.body,
            shank.map(|c| c * self.body.q2),
            foot,
        ))
    }
}

/// A knee of a [`KneeSet`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct KneeHandle(usize);

/// Why a knee set cannot step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KneeError {
    #[error("pulsewidth must be in [0, {MAX_PULSEWIDTH_US}] µs, got {0}")]
    Pulsewidth(f64),
    #[error(
        "knee {knee} failed at t = {t_s:.4} s: its state or moment stopped being finite; the world was not stepped"
    )]
    Failed { knee: usize, t_s: f64 },
    #[error(transparent)]
    Plugin(#[from] PluginError),
}

/// The knees of a world and their clock: each knee's joint, moments and pulsewidth. One
/// [`KneeSet::step`] clears the world's user torques, adds every knee's moment at its
/// predicted midpoint state (SPEC §2.3), steps the world and advances the moments' internal
/// states (activation, fatigue) and the clock by the world's `dt`.
#[derive(Default)]
pub struct KneeSet {
    knees: Vec<KneeActuator>,
    pulsewidths: Vec<f64>,
    states: Vec<KneeState>,
    t: f64,
}

impl KneeSet {
    /// No knees, the clock at 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a knee driven by `moments` (e.g. [`KneeModel::moments`]), unstimulated.
    pub fn insert(&mut self, joint: KneeJoint, moments: MomentSet) -> KneeHandle {
        self.knees.push(KneeActuator::new(joint, moments));
        self.pulsewidths.push(0.0);
        KneeHandle(self.knees.len() - 1)
    }

    /// The pulsewidth (µs, 0–500) that stimulates `knee` from the next step until changed.
    pub fn set_pulsewidth(&mut self, knee: KneeHandle, pw_us: f64) -> Result<(), KneeError> {
        if !(0.0..=MAX_PULSEWIDTH_US).contains(&pw_us) {
            return Err(KneeError::Pulsewidth(pw_us));
        }
        self.pulsewidths[knee.0] = pw_us;
        Ok(())
    }

    /// The pulsewidth (µs) `knee` is stimulated with.
    pub fn pulsewidth(&self, knee: KneeHandle) -> f64 {
        self.pulsewidths[knee.0]
    }

    /// The knees' clock (s): 0 at the start, the world's `dt` more after each step.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// One step of `world` with every knee driven. A knee whose state or moment is not finite
    /// ends it with [`KneeError::Failed`] before the world steps.
    pub fn step(&mut self, world: &mut PhysicsWorld) -> Result<(), KneeError> {
        read_knees(
            world,
            &self.knees,
            self.t,
            &self.pulsewidths,
            &mut self.states,
        )?;
        crate::engine::clear_torques(world);
        apply_knees(world, &mut self.knees, &self.states);
        if let Some(knee) = self.knees.iter().position(|k| k.failed) {
            crate::engine::clear_torques(world);
            return Err(KneeError::Failed { knee, t_s: self.t });
        }
        world.step();
        settle_knees(world, &mut self.knees, &self.states);
        self.t += world.integration_parameters.dt as f64;
        Ok(())
    }

    /// The knee angle θ (rad; 0 hanging, extension positive).
    pub fn angle(&self, knee: KneeHandle, world: &PhysicsWorld) -> f64 {
        self.knees[knee.0].drive.joint.angle(world)
    }

    /// The knee's angular velocity θ̇ (rad/s).
    pub fn velocity(&self, knee: KneeHandle, world: &PhysicsWorld) -> f64 {
        self.knees[knee.0].drive.joint.velocity(world)
    }

    /// Places `knee` at `angle` (rad) moving at `velocity` (rad/s).
    pub fn set_state(&self, knee: KneeHandle, world: &mut PhysicsWorld, angle: f64, velocity: f64) {
        self.knees[knee.0]
            .drive
            .joint
            .set_state(world, angle, velocity);
    }

    /// The muscle's activation `a ∈ [0, 1]` (`None` for moments without an activation state).
    pub fn activation(&self, knee: KneeHandle) -> Option<f64> {
        self.knees[knee.0].moments.activation()
    }

    /// The muscle's fitness (`None` for moments that do not tire).
    pub fn fitness(&self, knee: KneeHandle) -> Option<f64> {
        self.knees[knee.0].moments.fitness()
    }

    /// The knee's moments, by name, at its state now (Nm).
    pub fn moments(&self, knee: KneeHandle, world: &PhysicsWorld) -> Vec<(String, f64)> {
        let k = &self.knees[knee.0];
        let s = k.state(world, self.t, self.pulsewidths[knee.0]);
        let mut values = Vec::new();
        k.moments.each(&s, &mut values);
        k.moments.names().into_iter().zip(values).collect()
    }
}
