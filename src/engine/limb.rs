//! The lower limb (issue 12): pelvis, two thighs and two shank–foot segments from one URDF into
//! one rapier multibody. Hips and knees are revolute (a hip may be locked at an angle), ankles
//! fixed, each foot merged into its shank as in the single leg, the pelvis fixed. The segments
//! follow the subject: thigh and shank lengths scale the URDF's joint origins along their
//! directions, the shank–foot gets the subject's (or an identified) body, the thighs de Leva's
//! (1996) parameters from the body mass.

use std::path::{Path, PathBuf};

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfMultibodyOptions, UrdfRobot, urdf_rs};

use super::mass::shank_foot_mass;
use super::urdf::{
    UrdfError, loader_options, parse_urdf, read_urdf, remove_link, settle_multibodies,
};
use crate::model::anthropometry::SegmentInertia;
use crate::model::subject::BodyParams;

/// The sides of the body, in the order their joints are reported.
pub const SIDES: [&str; 2] = ["left", "right"];

/// One side's segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideBody {
    /// Hip to knee (m).
    pub thigh_length_m: f64,
    pub thigh: SegmentInertia,
    /// The shank–foot (SPEC §2.1), `q2` its length.
    pub shank_foot: BodyParams,
}

/// How to build a lower limb.
#[derive(Debug, Clone, PartialEq)]
pub struct LimbSetup {
    pub left: SideBody,
    pub right: SideBody,
    /// Joints held fixed at an angle (rad), e.g. the hips of a seated subject.
    pub locked: Vec<(String, f64)>,
    /// Where the pelvis is.
    pub placement: Pose,
    pub pelvis_mass_kg: f64,
}

/// A lower limb in a world.
#[derive(Debug, Clone, PartialEq)]
pub struct InsertedLimb {
    /// The free (unlocked) revolute joints by name, in URDF order.
    pub joints: Vec<(String, MultibodyJointHandle)>,
    /// Every rigid body by link name (the feet are part of their shanks).
    pub links: Vec<(String, RigidBodyHandle)>,
}

/// A link's visual box, in the frame of the rigid body that carries it (a foot's box rides on
/// its shank).
#[derive(Debug, Clone, PartialEq)]
pub struct VisualBox {
    pub body: String,
    pub center: [f64; 3],
    pub size: [f64; 3],
}

/// A parsed lower-limb URDF.
#[derive(Debug, Clone)]
pub struct LimbModel {
    pub path: PathBuf,
    robot: urdf_rs::Robot,
}

fn structure(path: &Path, message: String) -> UrdfError {
    UrdfError::Structure {
        path: path.to_path_buf(),
        message,
    }
}

impl LimbModel {
    /// Reads a lower-limb URDF: a link `pelvis`; for each side, links `<side>_thigh`,
    /// `<side>_shank`, `<side>_foot` joined by revolute `<side>_hip`, `<side>_knee` and a fixed
    /// `<side>_ankle`.
    pub fn load(path: &Path) -> Result<Self, UrdfError> {
        Self::from_str(&read_urdf(path)?, path)
    }

    /// Parses lower-limb URDF text; `path` labels errors.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, UrdfError> {
        let robot = parse_urdf(text, path)?;
        let model = Self {
            path: path.to_path_buf(),
            robot,
        };
        model.link("pelvis")?;
        if let Some(j) = model.robot.joints.iter().find(|j| {
            let o = &j.origin;
            !(o.xyz.0.iter().chain(&o.rpy.0).all(|v| v.is_finite())
                && j.axis.xyz.0.iter().all(|v| v.is_finite()))
        }) {
            return Err(structure(
                path,
                format!("joint `{}` has a non-finite origin or axis", j.name),
            ));
        }
        for side in SIDES {
            for (name, revolute) in [("hip", true), ("knee", true), ("ankle", false)] {
                let j = model.joint(&format!("{side}_{name}"))?;
                let kind = &model.robot.joints[j].joint_type;
                let ok = match revolute {
                    true => matches!(
                        kind,
                        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
                    ),
                    false => matches!(kind, urdf_rs::JointType::Fixed),
                };
                if !ok {
                    return Err(structure(
                        path,
                        format!(
                            "joint `{side}_{name}` is {kind:?}, but must be {}",
                            if revolute { "revolute" } else { "fixed" }
                        ),
                    ));
                }
            }
            for link in ["thigh", "shank", "foot"] {
                model.link(&format!("{side}_{link}"))?;
            }
            // The chain pelvis → thigh → shank → foot, as the joints' names say.
            for (joint, parent, child) in [
                ("hip", "pelvis".to_string(), format!("{side}_thigh")),
                ("knee", format!("{side}_thigh"), format!("{side}_shank")),
                ("ankle", format!("{side}_shank"), format!("{side}_foot")),
            ] {
                let j = &model.robot.joints[model.joint(&format!("{side}_{joint}"))?];
                if j.parent.link != parent || j.child.link != child {
                    return Err(structure(
                        path,
                        format!("joint `{side}_{joint}` must join `{parent}` to `{child}`"),
                    ));
                }
            }
            // The thigh runs along its frame's +x (its inertia is laid out so); the ankle sits
            // away from the knee (it gives the shank's direction).
            let [x, y, z] = model.robot.joints[model.joint(&format!("{side}_knee"))?]
                .origin
                .xyz
                .0;
            if !(x > 0.0 && y == 0.0 && z == 0.0) {
                return Err(structure(
                    path,
                    format!("joint `{side}_knee` must sit along the thigh's +x, got {x} {y} {z}"),
                ));
            }
            let ankle = model.robot.joints[model.joint(&format!("{side}_ankle"))?]
                .origin
                .xyz
                .0;
            let norm = ankle.iter().map(|c| c * c).sum::<f64>().sqrt();
            if !(norm >= 1e-3 && norm.is_finite()) {
                return Err(structure(
                    path,
                    format!("joint `{side}_ankle` must sit away from the knee"),
                ));
            }
        }
        Ok(model)
    }

    fn joint(&self, name: &str) -> Result<usize, UrdfError> {
        self.robot
            .joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| structure(&self.path, format!("no joint named `{name}`")))
    }

    fn link(&self, name: &str) -> Result<usize, UrdfError> {
        self.robot
            .links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| structure(&self.path, format!("no link named `{name}`")))
    }

    /// The names of the revolute joints, in URDF order.
    pub fn revolute_joints(&self) -> Vec<String> {
        self.robot
            .joints
            .iter()
            .filter(|j| {
                matches!(
                    j.joint_type,
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
                )
            })
            .map(|j| j.name.clone())
            .collect()
    }

    /// The links' visual boxes for `setup`'s segment lengths: a thigh's and a shank's boxes
    /// stretched along the segment, a foot's moved to the subject's ankle.
    pub fn visual_boxes(&self, setup: &LimbSetup) -> Result<Vec<VisualBox>, UrdfError> {
        let mut out = Vec::new();
        for (side, body) in SIDES.iter().zip([&setup.left, &setup.right]) {
            let segment = |joint: &str, length: f64| -> Result<([f64; 3], f64), UrdfError> {
                let v = self.robot.joints[self.joint(&format!("{side}_{joint}"))?]
                    .origin
                    .xyz
                    .0;
                let norm = v.iter().map(|c| c * c).sum::<f64>().sqrt();
                Ok((v.map(|c| c / norm), length / norm))
            };
            let (thigh_dir, thigh_ratio) = segment("knee", body.thigh_length_m)?;
            let (shank_dir, shank_ratio) = segment("ankle", body.shank_foot.q2)?;
            let ankle = shank_dir.map(|c| c * body.shank_foot.q2);
            for (link, carrier, stretch) in [
                ("thigh", "thigh", Some((thigh_dir, thigh_ratio))),
                ("shank", "shank", Some((shank_dir, shank_ratio))),
                ("foot", "shank", None),
            ] {
                let l = &self.robot.links[self.link(&format!("{side}_{link}"))?];
                for v in &l.visual {
                    let urdf_rs::Geometry::Box { size } = &v.geometry else {
                        continue;
                    };
                    let (mut center, mut size) = (v.origin.xyz.0, size.0);
                    match stretch {
                        Some((dir, ratio)) => {
                            let along: f64 = center.iter().zip(&dir).map(|(c, d)| c * d).sum();
                            for i in 0..3 {
                                center[i] += (ratio - 1.0) * along * dir[i];
                                if dir[i].abs() > 0.9 {
                                    size[i] *= ratio;
                                }
                            }
                        }
                        None => center = std::array::from_fn(|i| center[i] + ankle[i]),
                    }
                    out.push(VisualBox {
                        body: format!("{side}_{carrier}"),
                        center,
                        size,
                    });
                }
            }
        }
        let pelvis = &self.robot.links[self.link("pelvis")?];
        for v in &pelvis.visual {
            if let urdf_rs::Geometry::Box { size } = &v.geometry {
                out.push(VisualBox {
                    body: "pelvis".into(),
                    center: v.origin.xyz.0,
                    size: size.0,
                });
            }
        }
        Ok(out)
    }

    /// Inserts the limb built after `setup` into `world`.
    pub fn insert_into(
        &self,
        world: &mut PhysicsWorld,
        setup: &LimbSetup,
    ) -> Result<InsertedLimb, UrdfError> {
        let mut robot = self.robot.clone();
        let mut ankles = Vec::new();
        for (side, body) in SIDES.iter().zip([&setup.left, &setup.right]) {
            let q2 = body.shank_foot.q2;
            if !(q2 > 0.0 && body.thigh_length_m > 0.0) {
                return Err(structure(
                    &self.path,
                    format!("the {side} segment lengths must be positive"),
                ));
            }
            let knee = self.joint(&format!("{side}_knee"))?;
            let ankle = self.joint(&format!("{side}_ankle"))?;
            let along_thigh = scale_to(&mut robot.joints[knee].origin.xyz.0, body.thigh_length_m);
            ankles.push(scale_to(&mut robot.joints[ankle].origin.xyz.0, q2).map(|c| c * q2));
            let thigh = &mut robot.links[self.link(&format!("{side}_thigh"))?].inertial;
            let t = body.thigh;
            thigh.origin.xyz.0 = along_thigh.map(|c| c * t.com_m);
            thigh.origin.rpy.0 = [0.0; 3];
            thigh.mass.value = t.mass_kg;
            // Principal axes along the thigh (x in the URDF's thigh frame) and across it.
            thigh.inertia = urdf_rs::Inertia {
                ixx: t.longitudinal_kgm2,
                iyy: t.transverse_kgm2,
                izz: t.transverse_kgm2,
                ixy: 0.0,
                ixz: 0.0,
                iyz: 0.0,
            };
        }
        // The pelvis is fixed: only its mass is de Leva's (its inertia does not act).
        let pelvis = self.link("pelvis")?;
        robot.links[pelvis].inertial.mass.value = setup.pelvis_mass_kg;
        for (name, angle) in &setup.locked {
            let j = self.joint(name)?;
            let joint = &mut robot.joints[j];
            if joint.axis.xyz.0 != [0.0, -1.0, 0.0] || joint.origin.rpy.0 != [0.0; 3] {
                return Err(structure(
                    &self.path,
                    format!("joint `{name}` can be locked only with axis 0 -1 0 and no rpy"),
                ));
            }
            // A rotation by `angle` about −y is −angle about y (pitch).
            joint.joint_type = urdf_rs::JointType::Fixed;
            joint.origin.rpy.0 = [0.0, -angle, 0.0];
        }
        let mut blueprint = UrdfRobot::from_robot(&robot, loader_options(), Path::new("."));
        // A joint locked onto the fixed pelvis fixes its child to the world: the child becomes
        // a fixed root of its own multibody (what a locked hip is, with fewer links to solve;
        // a seated knee then steps exactly like the single leg's).
        let fixed_roots: Vec<usize> = blueprint
            .joints
            .iter()
            .filter(|j| {
                j.link1 == pelvis
                    && setup
                        .locked
                        .iter()
                        .any(|(n, _)| *n == robot.joints[j.urdf_joint_index].name)
            })
            .map(|j| j.link2)
            .collect();
        blueprint.joints.retain(|j| !fixed_roots.contains(&j.link2));
        for &link in &fixed_roots {
            blueprint.links[link]
                .body
                .set_body_type(RigidBodyType::Fixed, false);
        }
        for (side, (body, ankle)) in SIDES
            .iter()
            .zip([&setup.left, &setup.right].iter().zip(&ankles))
        {
            let shank = self.link(&format!("{side}_shank"))?;
            blueprint.links[shank]
                .body
                .set_additional_mass_properties(shank_foot_mass(&body.shank_foot, *ankle), false);
        }
        // The feet, last first so the earlier indices hold.
        let mut feet: Vec<usize> = SIDES
            .iter()
            .map(|side| self.link(&format!("{side}_foot")))
            .collect::<Result<_, _>>()?;
        feet.sort_unstable_by(|a, b| b.cmp(a));
        let names: Vec<String> = robot
            .links
            .iter()
            .enumerate()
            .filter(|(i, _)| !feet.contains(i))
            .map(|(_, l)| l.name.clone())
            .collect();
        for &foot in &feet {
            remove_link(&mut blueprint, foot);
        }
        let free: Vec<Option<String>> = blueprint
            .joints
            .iter()
            .map(|j| {
                let joint = &robot.joints[j.urdf_joint_index];
                (!matches!(joint.joint_type, urdf_rs::JointType::Fixed)).then(|| joint.name.clone())
            })
            .collect();
        blueprint.append_transform(&setup.placement);
        let handles = blueprint.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let links: Vec<(String, RigidBodyHandle)> = names
            .into_iter()
            .zip(handles.links.iter().map(|l| l.body))
            .collect();
        let joints: Vec<(String, MultibodyJointHandle)> = free
            .into_iter()
            .zip(&handles.joints)
            .filter_map(|(name, h)| Some((name?, h.joint.expect("a joint of the multibody"))))
            .collect();
        let bodies: Vec<RigidBodyHandle> = links.iter().map(|(_, h)| *h).collect();
        // Every multibody of the limb (one per leg with locked hips, else one).
        let multibody_joints: Vec<MultibodyJointHandle> =
            handles.joints.iter().filter_map(|h| h.joint).collect();
        settle_multibodies(world, &multibody_joints, &bodies);
        Ok(InsertedLimb { joints, links })
    }
}

/// Rescales `v` to `length` in place; returns its direction.
fn scale_to(v: &mut [f64; 3], length: f64) -> [f64; 3] {
    let norm = v.iter().map(|c| c * c).sum::<f64>().sqrt();
    let dir = v.map(|c| c / norm);
    *v = dir.map(|c| c * length);
    dir
}
