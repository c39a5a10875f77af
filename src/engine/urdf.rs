//! URDF → rapier: parse the leg once, then build as many worlds as the GA needs by cloning it
//! and overriding the inertial parameters (SPEC §2.3).

use std::path::{Path, PathBuf};

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot, urdf_rs};

use super::mass::shank_foot_mass;
use crate::model::subject::BodyParams;

/// The knee joint's name in a leg URDF.
pub const KNEE_JOINT: &str = "knee";

/// A problem with a leg URDF; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    #[error("{path}: cannot read URDF: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: malformed URDF: {message}")]
    Malformed { path: PathBuf, message: String },
    #[error("{path}: no joint named `{KNEE_JOINT}`")]
    NoKnee { path: PathBuf },
    #[error("{path}: joint `{joint}` is {kind}, but must be revolute")]
    NotRevolute {
        path: PathBuf,
        joint: String,
        kind: String,
    },
    #[error("{path}: {message}")]
    Structure { path: PathBuf, message: String },
}

/// Handles of a leg inserted into a world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsertedLeg {
    pub knee: MultibodyJointHandle,
    /// Thigh and shank–foot (the foot is fixed to the shank: one rigid body, SPEC §2.1).
    pub links: [RigidBodyHandle; 2],
}

/// A parsed leg URDF: the rapier blueprint and where the thigh, shank, foot and knee are in it.
#[derive(Clone, Debug)]
pub struct LegModel {
    pub path: PathBuf,
    robot: UrdfRobot,
    /// Index in `robot.links` of the knee's parent (thigh) and child (shank–foot).
    thigh: usize,
    shank: usize,
    /// Index in `robot.joints` of the knee.
    knee: usize,
    /// Ankle position in the shank frame (m), from the URDF.
    ankle_in_shank: [f64; 3],
    /// The knee's end stops (rad, `<limit lower upper>`); none for a continuous joint.
    knee_range: Option<[f64; 2]>,
}

pub(crate) fn loader_options() -> UrdfLoaderOptions {
    UrdfLoaderOptions {
        // The swinging leg needs no contacts: the mass properties come from <inertial>.
        create_colliders_from_collision_shapes: false,
        create_colliders_from_visual_shapes: false,
        apply_imported_mass_props: true,
        make_roots_fixed: true,
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
        squeeze_empty_fixed_links: false,
        ..Default::default()
    }
}

/// Removes link `link` and the joints into it from a blueprint, renumbering the later links.
pub(crate) fn remove_link(robot: &mut UrdfRobot, link: usize) {
    robot.joints.retain(|j| j.link2 != link);
    robot.links.remove(link);
    let after = |i: usize| if i > link { i - 1 } else { i };
    for j in &mut robot.joints {
        j.link1 = after(j.link1);
        j.link2 = after(j.link2);
    }
}

/// Zeroes the default joint damping of the multibodies holding `joints` (SPEC §2.3: multibody
/// joints start with an implicit 0.1 Nm·s/rad) and makes the links' mass properties current
/// (they read as zero until recomputed).
pub(crate) fn settle_multibodies(
    world: &mut PhysicsWorld,
    joints: &[MultibodyJointHandle],
    links: &[RigidBodyHandle],
) {
    for &joint in joints {
        let (multibody, _) = world.multibody_joints.get_mut(joint).expect("live joint");
        multibody.damping_mut().fill(0.0);
    }
    for &h in links {
        world.bodies[h].recompute_mass_properties_from_colliders(&world.colliders);
    }
}

/// The text of the URDF file at `path` (the shipped leg from any folder:
/// [`crate::formats::shipped`]).
pub(crate) fn read_urdf(path: &Path) -> Result<String, UrdfError> {
    crate::formats::shipped::read(path).map_err(|source| UrdfError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// URDF text parsed; `path` labels errors.
pub(crate) fn parse_urdf(text: &str, path: &Path) -> Result<urdf_rs::Robot, UrdfError> {
    urdf_rs::read_from_string(text).map_err(|e| UrdfError::Malformed {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

impl LegModel {
    pub fn load(path: &Path) -> Result<Self, UrdfError> {
        Self::from_str(&read_urdf(path)?, path)
    }

    /// Parses URDF text; `path` labels errors.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, UrdfError> {
        let err_path = || path.to_path_buf();
        let robot = parse_urdf(text, path)?;
        let knee_urdf = robot
            .joints
            .iter()
            .position(|j| j.name == KNEE_JOINT)
            .ok_or(UrdfError::NoKnee { path: err_path() })?;
        let knee_joint = &robot.joints[knee_urdf];
        let knee_range = matches!(knee_joint.joint_type, urdf_rs::JointType::Revolute)
            .then_some([knee_joint.limit.lower, knee_joint.limit.upper]);
        if !matches!(
            knee_joint.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
        ) {
            return Err(UrdfError::NotRevolute {
                path: err_path(),
                joint: KNEE_JOINT.into(),
                kind: format!("{:?}", knee_joint.joint_type).to_lowercase(),
            });
        }
        let structure = |message: String| UrdfError::Structure {
            path: err_path(),
            message,
        };
        let link_index = |name: &str| {
            robot
                .links
                .iter()
                .position(|l| l.name == name)
                .ok_or_else(|| structure(format!("link `{name}` is not defined")))
        };
        let thigh = link_index(&knee_joint.parent.link)?;
        let shank = link_index(&knee_joint.child.link)?;
        let ankle = robot
            .joints
            .iter()
            .find(|j| {
                j.parent.link == knee_joint.child.link
                    && matches!(j.joint_type, urdf_rs::JointType::Fixed)
            })
            .ok_or_else(|| {
                structure(format!(
                    "no foot: link `{}` has no child on a fixed joint",
                    knee_joint.child.link
                ))
            })?;
        let foot = link_index(&ankle.child.link)?;
        let ankle_in_shank = ankle.origin.xyz.0;
        if ankle_in_shank.iter().map(|c| c * c).sum::<f64>().sqrt() < 1e-3 {
            return Err(structure(
                "the ankle joint must sit away from the knee (it gives the shank's direction)"
                    .into(),
            ));
        }
        if ankle.origin.rpy.0 != [0.0; 3] {
            return Err(structure(
                "the ankle joint must not rotate the foot frame".into(),
            ));
        }
        if robot
            .joints
            .iter()
            .any(|j| j.parent.link == ankle.child.link)
        {
            return Err(structure(format!(
                "the foot `{}` must be the leg's last link",
                ankle.child.link
            )));
        }
        let mut robot = UrdfRobot::from_robot(&robot, loader_options(), Path::new("."));
        // The foot is fixed to the shank (SPEC §2.1), so the engine carries the shank–foot as
        // one rigid body (`robot_with` gives it both inertials): a multibody link less makes a
        // step about a third cheaper, and the foot's own inertia may be exactly 0.
        remove_link(&mut robot, foot);
        let after_foot = |i: usize| if i > foot { i - 1 } else { i };
        let knee = robot
            .joints
            .iter()
            .position(|j| j.urdf_joint_index == knee_urdf)
            .expect("the loader keeps every joint when squeezing is off");
        Ok(Self {
            path: path.to_path_buf(),
            robot,
            thigh: after_foot(thigh),
            shank: after_foot(shank),
            knee,
            ankle_in_shank,
            knee_range,
        })
    }

    /// The knee's range (rad): the revolute joint's `<limit lower upper>`, where rapier stops
    /// it (the shipped leg: 100°, 10° past full extension; flexion free to −178°); `None` for
    /// a continuous knee. The rigid-body and Kane references have no end stops.
    pub fn knee_range(&self) -> Option<[f64; 2]> {
        self.knee_range
    }

    /// Why a knee cannot start at `theta` (rad): outside its [`Self::knee_range`], which the
    /// text names with the URDF; `None` inside it or on a continuous knee.
    pub fn outside_range(&self, theta: f64) -> Option<String> {
        let [lo, hi] = self.knee_range?;
        (!(lo..=hi).contains(&theta)).then(|| {
            format!(
                "must lie within the knee's range in {} ({:.1}° to {:.1}°)",
                self.path.display(),
                lo.to_degrees(),
                hi.to_degrees()
            )
        })
    }

    /// Ankle position in the shank frame (m) of a shank of length `q2`: the URDF gives the
    /// direction from the knee to the ankle, the subject the length, so one URDF serves every
    /// subject.
    pub fn ankle_in_shank(&self, q2: f64) -> [f64; 3] {
        let scale = q2 / self.shank_length();
        self.ankle_in_shank.map(|c| c * scale)
    }

    /// Knee-to-ankle distance in the URDF (m): the `q2` this leg was drawn with.
    pub fn shank_length(&self) -> f64 {
        let [x, y, z] = self.ankle_in_shank;
        (x * x + y * y + z * z).sqrt()
    }

    /// The rapier blueprint with the shank–foot's inertials from `body` ([`shank_foot_mass`],
    /// the foot's own inertia `If` = 0). The shank runs from the knee towards the URDF's ankle;
    /// the foot's +x is "forward along the foot".
    pub fn robot_with(&self, body: &BodyParams) -> UrdfRobot {
        let mut robot = self.robot.clone();
        robot.links[self.shank].body.set_additional_mass_properties(
            shank_foot_mass(body, self.ankle_in_shank(body.q2)),
            false,
        );
        robot
    }

    /// Inserts this leg with `body`'s inertials into `world`, its URDF root moved by
    /// `placement` (e.g. the left and right leg of a larger scene). Zeroes the multibody's
    /// default joint damping (SPEC §2.3) and makes the mass properties current. The shank is
    /// `body.q2` long, whatever length the URDF was drawn with.
    pub fn insert_into(
        &self,
        world: &mut PhysicsWorld,
        body: &BodyParams,
        placement: Pose,
    ) -> Result<InsertedLeg, UrdfError> {
        if !(body.q2 > 0.0 && body.q2.is_finite()) {
            return Err(UrdfError::Structure {
                path: self.path.clone(),
                message: format!("the shank length must be positive, got {} m", body.q2),
            });
        }
        let mut robot = self.robot_with(body);
        robot.append_transform(&placement);
        let handles = robot.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let knee = handles.joints[self.knee]
            .joint
            .expect("the knee joins two links of one multibody");
        let links = [self.thigh, self.shank].map(|i| handles.links[i].body);
        settle_multibodies(world, &[knee], &links);
        Ok(InsertedLeg { knee, links })
    }
}
