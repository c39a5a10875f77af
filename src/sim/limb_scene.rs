//! Multi-joint scenes (issue 12): the lower limb in one rapier world, every hip and knee
//! driven through the same plugin as the single leg and the identification batches
//! (`engine::apply_knees`/`settle_knees`): user torques cleared once per step, then a user's
//! own actuator and each joint's plugin add theirs, so they coexist. One column per joint.
//! Relative paths are relative to the scene file.
//!
//! ```toml
//! subject = "subjects/s1-truth.toml"
//! urdf = "../urdf/lower_limb.urdf"
//! duration_s = 10.0
//! dt_s = 0.001
//! substeps = 4
//! [[joints]]
//! name = "left_hip"
//! locked = true                 # held at initial_angle_deg
//! initial_angle_deg = 0.0
//! [[joints]]
//! name = "left_knee"
//! initial_angle_deg = "passive_equilibrium"
//! moments = [{ type = "passive_reference" }, { type = "active_reference" }]
//! stimulation = { type = "training" }
//! ```

use std::path::{Path, PathBuf};

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dynamics::LinkPose;
use crate::engine::{
    KneeActuator, KneeJoint, LimbModel, LimbSetup, SIDES, SideBody, Stepping, apply_knees,
    clear_torques, read_knees, settle_knees,
};
use crate::formats::stimulation::PulseTrain;
use crate::model::anthropometry::{PELVIS_MASS, THIGH};
use crate::model::moments::{KneeState, MomentSet};
use crate::model::subject::{BodyParams, Subject};
use crate::sim::scene::{
    InitialAngle, MomentSpec, Resolved, SceneError, StimulationSpec, check_stepping, initial_angle,
    programme, resolve,
};
use crate::sim::{Diverged, JointTrajectory, KneeWorld, Observer, Stimulation, moment_failure};

/// One joint of a limb scene as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// A revolute joint of the URDF (`left_hip`, `right_knee`, …).
    pub name: String,
    /// Held fixed at `initial_angle_deg` (no degree of freedom, no moments).
    #[serde(default)]
    pub locked: bool,
    /// Degrees within ±180, or (knees only) `"passive_equilibrium"`: the subject's rest with
    /// the thigh horizontal.
    pub initial_angle_deg: InitialAngle,
    /// Within ±3600 deg/s; 0 for a locked joint.
    #[serde(default)]
    pub initial_velocity_deg_s: f64,
    /// Knees: any knee moment; hips: `spring_damper`, `constant` or `none` (the reference and
    /// fuzzy moments are knee models).
    #[serde(default)]
    pub moments: Vec<MomentSpec>,
    #[serde(default)]
    pub stimulation: Option<StimulationSpec>,
}

/// A limb scene file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimbSceneFile {
    pub subject: PathBuf,
    pub urdf: PathBuf,
    /// Height of the pelvis above the ground (m): where the body is drawn.
    #[serde(default = "pelvis_height")]
    pub pelvis_height_m: f64,
    pub duration_s: f64,
    pub dt_s: f64,
    pub substeps: usize,
    pub joints: Vec<JointSpec>,
}

fn pelvis_height() -> f64 {
    1.0
}

/// A resolved joint.
#[derive(Debug, Clone)]
struct Joint {
    name: String,
    theta0: f64,
    omega0: f64,
    moments: Vec<Resolved>,
    stimulation: Option<PulseTrain>,
}

/// A limb scene ready to run.
#[derive(Debug, Clone)]
pub struct LimbScene {
    pub path: PathBuf,
    pub file: LimbSceneFile,
    pub subject: Subject,
    pub limb: LimbModel,
    pub setup: LimbSetup,
    joints: Vec<Joint>,
}

/// Whether a scene file is a limb scene (it has `[[joints]]`).
pub fn is_limb_scene(text: &str) -> bool {
    toml::from_str::<toml::Table>(text).is_ok_and(|t| t.contains_key("joints"))
}

impl LimbScene {
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let file: LimbSceneFile = toml::from_str(&text).map_err(|e| SceneError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        check_stepping(path, file.dt_s, file.duration_s, file.substeps)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let subject = Subject::load(&dir.join(&file.subject))?;
        let limb = LimbModel::load(&dir.join(&file.urdf))?;
        let invalid = |field: String, message: String| SceneError::Invalid {
            path: path.to_path_buf(),
            field,
            message,
        };
        if !(file.pelvis_height_m.is_finite() && (0.0..=10.0).contains(&file.pelvis_height_m)) {
            return Err(invalid(
                "pelvis_height_m".into(),
                format!("must lie in [0, 10] m, got {}", file.pelvis_height_m),
            ));
        }
        let revolute = limb.revolute_joints();
        let mut joints = Vec::new();
        let mut locked = Vec::new();
        // The shank–foot of each side: the identified body of its knee's model files, else
        // the subject's nominal one.
        let mut shank_foot = [subject.body(); 2];
        for (k, spec) in file.joints.iter().enumerate() {
            let field = |f: &str| format!("joints[{k}].{f}");
            if !revolute.contains(&spec.name) {
                return Err(invalid(
                    field("name"),
                    format!(
                        "`{}` is not a revolute joint of the URDF ({})",
                        spec.name,
                        revolute.join(", ")
                    ),
                ));
            }
            if file.joints[..k].iter().any(|j| j.name == spec.name) {
                return Err(invalid(
                    field("name"),
                    format!("`{}` appears twice", spec.name),
                ));
            }
            // Which side's knee this is (`None`: a hip, or any other joint of the URDF).
            let knee_side = SIDES.iter().position(|s| spec.name == format!("{s}_knee"));
            let knee = knee_side.is_some();
            if !knee && matches!(spec.initial_angle_deg, InitialAngle::Named(_)) {
                return Err(invalid(
                    field("initial_angle_deg"),
                    "must be degrees: \"passive_equilibrium\" is a knee's rest".into(),
                ));
            }
            let theta0 = initial_angle(&spec.initial_angle_deg, &subject)
                .map_err(|m| invalid(field("initial_angle_deg"), m))?;
            let v = spec.initial_velocity_deg_s;
            if !(v.is_finite() && v.abs() <= 3600.0) || (spec.locked && v != 0.0) {
                return Err(invalid(
                    field("initial_velocity_deg_s"),
                    format!("must lie within ±3600 deg/s, and be 0 for a locked joint, got {v}"),
                ));
            }
            let knee_model = |m: &MomentSpec| {
                !matches!(
                    m,
                    MomentSpec::None
                        | MomentSpec::SpringDamper { .. }
                        | MomentSpec::Constant { .. }
                )
            };
            if !knee && spec.moments.iter().any(knee_model) {
                return Err(invalid(
                    field("moments"),
                    "a hip (or any joint but a knee) takes spring_damper, constant or none: the reference and fuzzy moments are knee models".into(),
                ));
            }
            if spec.locked {
                if !spec.moments.is_empty() || spec.stimulation.is_some() {
                    return Err(invalid(
                        field("locked"),
                        "a locked joint takes no moments or stimulation".into(),
                    ));
                }
                locked.push((spec.name.clone(), theta0));
                continue;
            }
            if !spec.initial_velocity_deg_s.is_finite() {
                return Err(invalid(
                    field("initial_velocity_deg_s"),
                    "must be finite".into(),
                ));
            }
            let (moments, bodies): (Vec<Resolved>, Vec<Option<BodyParams>>) = spec
                .moments
                .iter()
                .filter(|m| **m != MomentSpec::None)
                .map(|m| resolve(m, &subject, path))
                .collect::<Result<Vec<_>, _>>()?
                .into_iter()
                .unzip();
            if let (Some(b), Some(side)) = (bodies.into_iter().flatten().next(), knee_side) {
                shank_foot[side] = b;
            }
            joints.push(Joint {
                name: spec.name.clone(),
                theta0,
                omega0: spec.initial_velocity_deg_s.to_radians(),
                moments,
                stimulation: spec
                    .stimulation
                    .as_ref()
                    .map(|s| programme(s, path, &field("stimulation")))
                    .transpose()?,
            });
        }
        // Every joint is said: a joint nobody drives or holds would swing unseen.
        if let Some(missing) = revolute
            .iter()
            .find(|r| !file.joints.iter().any(|j| j.name == **r))
        {
            return Err(invalid(
                "joints".into(),
                format!("`{missing}` is not listed: list every joint (`locked = true` holds one)"),
            ));
        }
        let thigh_length_m = subject.segments.thigh_length_m;
        let side = |shank_foot: BodyParams| SideBody {
            thigh_length_m,
            thigh: THIGH.segment(subject.mass_kg, thigh_length_m),
            shank_foot,
        };
        let setup = LimbSetup {
            left: side(shank_foot[0]),
            right: side(shank_foot[1]),
            locked,
            placement: Pose::from_translation(Vector::new(0.0, 0.0, file.pelvis_height_m as Real)),
            pelvis_mass_kg: PELVIS_MASS * subject.mass_kg,
        };
        Ok(Self {
            path: path.to_path_buf(),
            file,
            subject,
            limb,
            setup,
            joints,
        })
    }

    pub fn stepping(&self) -> Stepping {
        Stepping {
            dt: self.file.dt_s,
            substeps: self.file.substeps,
        }
    }

    /// Number of steps covering the duration.
    pub fn steps(&self) -> usize {
        (self.file.duration_s / self.file.dt_s).round() as usize
    }

    /// The free joints' names, in the scene's order.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Builds the world: the limb, each free joint at its initial state with its actuator.
    pub fn world(&self) -> Result<LimbWorld, SceneError> {
        let mut world = self.stepping().world();
        let inserted = self.limb.insert_into(&mut world, &self.setup)?;
        let mut actuators = Vec::new();
        for j in &self.joints {
            let handle = inserted
                .joints
                .iter()
                .find(|(n, _)| *n == j.name)
                .map(|(_, h)| *h)
                .expect("a free joint of the scene is a free joint of the limb");
            let joint = KneeJoint::new(&mut world, handle).map_err(|e| SceneError::Invalid {
                path: self.path.clone(),
                field: "joints".into(),
                message: format!("`{}`: {e}", j.name),
            })?;
            joint.set_state(&mut world, j.theta0, j.omega0);
            let moments = MomentSet::new(j.moments.iter().flat_map(Resolved::build).collect());
            actuators.push(KneeActuator::new(joint, moments));
        }
        Ok(LimbWorld {
            world,
            pulsewidths: vec![0.0; actuators.len()],
            states: Vec::with_capacity(actuators.len()),
            actuators,
            links: inserted.links,
            t: 0.0,
        })
    }

    /// Runs the scene, sampling every step.
    pub fn run(&self) -> Result<JointTrajectory, SceneError> {
        let mut w = self.world()?;
        let mut traj = JointTrajectory {
            names: self.joint_names(),
            links: w.links.iter().map(|(n, _)| n.clone()).collect(),
            angles: vec![vec![]; self.joints.len()],
            ..Default::default()
        };
        let mut stimulation = JointStimulation(&self.joints);
        let outcome = crate::sim::run(&mut w, &mut stimulation, &mut traj, self.steps());
        if let Some(Err(d)) = outcome.into_iter().find(Result::is_err) {
            return Err(SceneError::Invalid {
                path: self.path.clone(),
                field: "joints".into(),
                message: d.to_string(),
            });
        }
        Ok(traj)
    }
}

/// Each free joint's own `stimulation`, at the scene's time.
struct JointStimulation<'a>(&'a [Joint]);

impl Stimulation<LimbWorld> for JointStimulation<'_> {
    fn pulsewidth(&mut self, _: &LimbWorld, i: usize, _: usize, s: &KneeState) -> f64 {
        self.0[i].stimulation.as_ref().map_or(0.0, |p| p.at(s.t))
    }
}

/// A limb scene's trajectory records every joint's angle, and the time and every link's pose
/// once per boundary.
impl Observer<LimbWorld> for JointTrajectory {
    fn observe(&mut self, w: &LimbWorld, i: usize, _: usize, s: &KneeState) {
        if i == 0 {
            self.time.push(s.t);
            self.poses.push(w.poses());
        }
        self.angles[i].push(s.theta);
    }
}

/// A limb scene's world while it runs.
pub struct LimbWorld {
    pub world: PhysicsWorld,
    /// One per free joint, in the scene's order.
    pub actuators: Vec<KneeActuator>,
    /// The pulsewidth each joint's moments see this step (µs).
    pulsewidths: Vec<f64>,
    states: Vec<KneeState>,
    /// Every rigid body by link name.
    pub links: Vec<(String, RigidBodyHandle)>,
    pub t: f64,
}

impl LimbWorld {
    /// Sets the pulsewidth (µs) joint `k`'s moments see from the next step on.
    pub fn set_pulsewidth(&mut self, k: usize, pw_us: f64) {
        self.pulsewidths[k] = pw_us;
    }

    /// One step of every joint through the plugin.
    pub fn step(&mut self) -> Result<(), Diverged> {
        self.step_with(|_| {})
    }

    /// One step with a user's own actuator beside the plugin: the torques are cleared once,
    /// `actuator` adds its own, every joint's plugin adds its moments, the world steps. A
    /// joint whose state or moment is not finite ends the run before the world steps.
    pub fn step_with(&mut self, actuator: impl FnOnce(&mut PhysicsWorld)) -> Result<(), Diverged> {
        read_knees(
            &self.world,
            &self.actuators,
            self.t,
            &self.pulsewidths,
            &mut self.states,
        )
        .expect("one pulsewidth per joint");
        clear_torques(&mut self.world);
        actuator(&mut self.world);
        apply_knees(&mut self.world, &mut self.actuators, &self.states);
        if let Some(k) = self.actuators.iter().position(|a| a.failed) {
            let s = self.states[k];
            let (t, theta_deg) = (s.t, s.theta.to_degrees());
            return Err(if s.theta.is_finite() && s.omega.is_finite() {
                moment_failure(&s)
            } else {
                Diverged::State { t, theta_deg }
            });
        }
        self.world.step();
        settle_knees(&self.world, &mut self.actuators, &self.states);
        self.t += self.world.integration_parameters.dt as f64;
        Ok(())
    }

    /// Every link's world pose, in [`LimbWorld::links`] order.
    pub fn poses(&self) -> Vec<LinkPose> {
        self.links
            .iter()
            .map(|(_, h)| {
                let p = self.world.bodies[*h].position();
                let (t, r) = (p.translation, p.rotation);
                LinkPose {
                    translation: [t.x, t.y, t.z],
                    rotation_xyzw: [r.x, r.y, r.z, r.w],
                }
            })
            .collect()
    }
}

/// A limb scene's joints move one body: the first failure ends the run of all of them.
impl KneeWorld for LimbWorld {
    fn knees(&self) -> usize {
        self.actuators.len()
    }

    fn state(&self, i: usize) -> KneeState {
        self.actuators[i].state(&self.world, self.t, 0.0)
    }

    fn step(&mut self, pulsewidths: &[f64]) -> bool {
        self.pulsewidths.copy_from_slice(pulsewidths);
        self.step_with(|_| {}).is_err()
    }

    fn failure(&self, i: usize) -> Option<Diverged> {
        self.actuators[i]
            .failed
            .then(|| moment_failure(&self.states[i]))
    }
}
