//! The knee plugin drives any revolute multibody joint: two legs in one scene, and a knee whose
//! parent (the thigh) swings on a hip.

use std::path::Path;

use fesknee::engine::{KneeActuator, KneeJoint, LegModel, step_with_knees};
use fesknee::model::moments::{ConstantMoment, MomentSet};
use fesknee::model::subject::Subject;
use rapier3d::prelude::*;

fn world(dt: f32) -> PhysicsWorld {
    let mut w = PhysicsWorld {
        gravity: Vector::ZERO,
        ..Default::default()
    };
    w.integration_parameters.dt = dt;
    w
}

#[test]
fn two_legs_in_one_scene_each_follow_their_own_knee_moment() {
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let body = subject.body();
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let mut w = world(0.001);
    let left = leg
        .insert_into(&mut w, &body, Pose::translation(0.0, 0.2, 0.0))
        .unwrap();
    let right = leg
        .insert_into(&mut w, &body, Pose::translation(0.0, -0.2, 0.0))
        .unwrap();
    let torques = [1.5, -0.75];
    let mut knees: Vec<KneeActuator> = [left.knee, right.knee]
        .iter()
        .zip(torques)
        .map(|(&h, tau)| {
            let joint = KneeJoint::new(&mut w, h).unwrap();
            KneeActuator::new(
                joint,
                MomentSet::new(vec![Box::new(ConstantMoment { moment_nm: tau })]),
            )
        })
        .collect();
    let steps = 300;
    for i in 0..steps {
        step_with_knees(&mut w, &mut knees, i as f64 * 0.001, &[0.0, 0.0]).unwrap();
    }
    let t = steps as f64 * 0.001;
    for (knee, tau) in knees.iter().zip(torques) {
        let alpha = knee.drive.joint.velocity(&w) / t;
        let expected = tau / body.knee_inertia();
        assert!(
            (alpha - expected).abs() < 1e-3 * expected.abs(),
            "{alpha} vs {expected}"
        );
    }
}

/// pelvis (fixed) —hip (revolute)→ thigh —knee (revolute)→ shank —ankle (fixed)→ foot.
fn hip_leg() -> LegModel {
    let text = std::fs::read_to_string("urdf/leg.urdf").unwrap().replace(
        r#"<link name="thigh">"#,
        r#"<link name="pelvis">
    <inertial><mass value="10"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <joint name="hip" type="revolute">
    <parent link="pelvis"/><child link="thigh"/><axis xyz="0 -1 0"/>
    <limit lower="-3.1" upper="3.1" effort="1000" velocity="100"/>
  </joint>
  <link name="thigh">"#,
    );
    // An isotropic thigh inertia keeps the angular momentum below a scalar product.
    let text = text.replace(
        r#"ixx="0.03" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.12""#,
        r#"ixx="0.12" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.12""#,
    );
    LegModel::from_str(&text, Path::new("hip-leg.urdf")).unwrap()
}

#[test]
fn knee_on_a_swinging_thigh_applies_the_reaction_and_conserves_angular_momentum() {
    let subject = Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    let leg = hip_leg();
    let mut w = world(0.0005);
    let inserted = leg
        .insert_into(&mut w, &subject.body(), Pose::IDENTITY)
        .unwrap();
    let joint = KneeJoint::new(&mut w, inserted.knee).unwrap();
    joint.set_state(&mut w, 0.3, 0.0);
    assert!(
        (joint.angle(&w) - 0.3).abs() < 1e-6,
        "set_state must address the knee's own dof"
    );
    let tau = 2.0;
    let mut knees = vec![KneeActuator::new(
        joint,
        MomentSet::new(vec![Box::new(ConstantMoment { moment_nm: tau })]),
    )];
    let steps = 400;
    for i in 0..steps {
        step_with_knees(&mut w, &mut knees, i as f64 * 0.0005, &[0.0]).unwrap();
    }
    // No external moment about the hip axis (zero gravity, frictionless hip): the knee moment
    // is internal, so the angular momentum about the hip stays zero, while the knee turns.
    let axis = Vector::new(0.0, -1.0, 0.0);
    let momentum: f32 = inserted
        .links
        .iter()
        .map(|&h| {
            let rb = &w.bodies[h];
            // axisᵀ R I Rᵀ ω with the body's full inertia tensor (the shank–foot's is not
            // isotropic).
            let local = rb
                .mass_properties()
                .local_mprops
                .reconstruct_inertia_matrix();
            let rot = rb.rotation();
            let w_local = rot.inverse() * rb.angvel();
            let spin = (rot * (local * w_local)).dot(axis);
            let orbit = rb.mass() * rb.center_of_mass().cross(rb.linvel()).dot(axis);
            spin + orbit
        })
        .sum();
    let impulse = tau as f32 * steps as f32 * 0.0005;
    assert!(knees[0].drive.joint.velocity(&w) > 0.5, "the knee extends");
    assert!(
        momentum.abs() < 2e-3 * impulse,
        "L = {momentum}, knee impulse {impulse}"
    );
}
