//! The knee as a library (issue 24): a model attached to a joint of a world built with rapier's
//! own API behaves as the project's URDF leg does, and a joint that breaks the conventions is
//! refused.

use std::path::Path;

use fesknee::engine::knee::{KneeError, KneeJointBuilder, KneeModel, KneeSet};
use fesknee::engine::{LegModel, PluginError};
use fesknee::formats::stimulation::PulseTrain;
use fesknee::rapier3d::prelude::*;

/// The project's leg built by hand: a fixed thigh, the knee 0.4239 m along it (as
/// `urdf/leg.urdf`), a shank–foot hanging along −z with the model's mass, the foot along +x,
/// a revolute joint about `axis`, stepped as `fesknee export` steps (1 ms, 4 solver
/// iterations). Returns the world and the joint.
fn own_world(
    model: &KneeModel,
    axis: Vector,
    shank_pose: Pose,
) -> (PhysicsWorld, MultibodyJointHandle) {
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        ..Default::default()
    };
    world.integration_parameters.dt = 0.001;
    world.integration_parameters.num_solver_iterations = 4;
    let knee = Vector::new(0.4239, 0.0, 0.0);
    let thigh = world.bodies.insert(RigidBodyBuilder::fixed());
    let shank = world.bodies.insert(
        RigidBodyBuilder::dynamic()
            .can_sleep(false)
            .pose(Pose::from_translation(knee) * shank_pose)
            .additional_mass_properties(
                model
                    .mass_properties([0.0, 0.0, -1.0], [1.0, 0.0, 0.0])
                    .unwrap(),
            ),
    );
    let joint = RevoluteJointBuilder::new(axis).local_anchor1(knee);
    let handle = world
        .multibody_joints
        .insert(thigh, shank, joint, true)
        .expect("a tree");
    (world, handle)
}

fn model() -> KneeModel {
    KneeModel::from_file(crate::common::complete_model()).unwrap()
}

#[test]
fn a_knee_attached_through_the_api_follows_the_urdf_leg() {
    let model = model();
    let programme = PulseTrain::default_training(1.0);
    let steps = 4000;
    // The URDF path, as `fesknee export` runs it.
    let leg = LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
    let mut plant =
        fesknee::control::model_plant(model.file(), &leg, fesknee::sim::truth::STEPPING).unwrap();
    let pw = |t: f64| programme.at(t);
    let urdf = fesknee::sim::simulate(&mut plant.leg, &mut plant.moments, &pw, steps).unwrap();
    // The same knee through the public API: the URDF's knee axis is −y (SPEC §2.3).
    let (mut world, joint) = own_world(&model, -Vector::Y, Pose::IDENTITY);
    let mut knees = KneeSet::new();
    let knee = knees.insert(
        KneeJointBuilder::new(joint).build(&mut world).unwrap(),
        model.moments(),
    );
    knees.set_state(knee, &mut world, model.rest_angle(), 0.0);
    let mut worst: f64 = 0.0;
    for k in 0..steps {
        assert_eq!(knees.time(), urdf.time[k]);
        worst = worst.max((knees.angle(knee, &world) - urdf.theta[k]).abs());
        knees
            .set_pulsewidth(knee, programme.at(knees.time()))
            .unwrap();
        knees.step(&mut world).unwrap();
    }
    println!("API vs URDF over 4 s: max |Δθ| {worst:e} rad");
    assert!(worst < 1e-9, "{worst} rad");
    // It moved: the training's first trapezoid (200 µs from 2 s) extends the knee.
    assert!(
        urdf.theta[steps] - urdf.theta[0] > 0.1,
        "{}",
        urdf.theta[steps]
    );
    assert!(knees.activation(knee).unwrap() > 0.0);
    // A pulsewidth the stimulator cannot give is refused.
    assert_eq!(
        knees.set_pulsewidth(knee, 600.0),
        Err(KneeError::Pulsewidth(600.0))
    );
}

#[test]
fn a_joint_that_breaks_the_conventions_is_refused() {
    let model = model();
    let build = |axis: Vector, pose: Pose, b: fn(KneeJointBuilder) -> KneeJointBuilder| {
        let (mut world, joint) = own_world(&model, axis, pose);
        b(KneeJointBuilder::new(joint)).build(&mut world)
    };
    let same = |b: KneeJointBuilder| b;
    // The axis flipped: θ > 0 would swing the foot backwards and down.
    let e = build(Vector::Y, Pose::IDENTITY, same).unwrap_err();
    assert!(matches!(e, PluginError::FlippedAxis { .. }), "{e}");
    assert!(e.to_string().contains("flexion_positive"), "{e}");
    // ... unless the joint says its positive rotation flexes.
    assert!(build(Vector::Y, Pose::IDENTITY, |b| b.flexion_positive()).is_ok());
    // An axis tilted 17° out of the horizontal.
    let e = build(
        Vector::new(0.0, -1.0, 0.3).normalize(),
        Pose::IDENTITY,
        same,
    )
    .unwrap_err();
    match e {
        PluginError::AxisTilted { tilt_deg } => assert!((tilt_deg - 16.70).abs() < 0.01),
        e => panic!("{e}"),
    }
    // A shank built horizontal (turned 90° about the axis): it does not hang at θ = 0 ...
    let horizontal = Pose::from_rotation(Rotation::from_axis_angle(
        -Vector::Y,
        std::f32::consts::FRAC_PI_2,
    ));
    let e = build(-Vector::Y, horizontal, same).unwrap_err();
    assert!(
        matches!(e, PluginError::NotHanging { angle_deg } if angle_deg > 80.0),
        "{e}"
    );
    // Mass properties need an ankle direction and a forward across it.
    for (ankle, forward, want) in [
        (
            [0.0; 3],
            [1.0, 0.0, 0.0],
            "the ankle direction must be a finite, non-zero vector",
        ),
        (
            [0.0, 0.0, -1.0],
            [f64::NAN, 0.0, 0.0],
            "the foot's forward must be a finite",
        ),
        (
            [0.0, 0.0, -1.0],
            [1.0, 0.0, -0.1],
            "perpendicular to the shank (within 1°)",
        ),
    ] {
        let e = model
            .mass_properties(ankle, forward)
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{e}");
    }
    // The shank's mass at r1 and the foot's at the ankle plus r2 forward (SPEC §2.1).
    let body = model.body();
    let m = model
        .mass_properties([0.0, 0.0, -2.0], [3.0, 0.0, 0.0])
        .unwrap();
    assert!((m.mass() as f64 - (body.m1 + body.m2)).abs() < 1e-5);
    let com_x = body.m2 * body.r2 / (body.m1 + body.m2);
    let com_z = -(body.m1 * body.r1 + body.m2 * body.q2) / (body.m1 + body.m2);
    assert!(
        (m.local_com.x as f64 - com_x).abs() < 1e-6,
        "{:?}",
        m.local_com
    );
    assert!(
        (m.local_com.z as f64 - com_z).abs() < 1e-6,
        "{:?}",
        m.local_com
    );
    // ... but hangs at the joint coordinate −90°: the zero offset says so.
    assert!(
        build(-Vector::Y, horizontal, |b| b
            .zero_offset(-std::f64::consts::FRAC_PI_2))
        .is_ok()
    );
}

#[test]
fn a_knee_whose_moment_fails_ends_the_step_before_the_world_moves() {
    use crate::common::FailsAt;
    use fesknee::model::moments::MomentSet;
    let model = model();
    let (mut world, joint) = own_world(&model, -Vector::Y, Pose::IDENTITY);
    let mut knees = KneeSet::new();
    let knee = knees.insert(
        KneeJointBuilder::new(joint).build(&mut world).unwrap(),
        MomentSet::new(vec![Box::new(FailsAt(0.0102))]),
    );
    knees.set_state(knee, &mut world, 0.3, 0.0);
    let mut steps = 0;
    let err = loop {
        match knees.step(&mut world) {
            Ok(()) => steps += 1,
            Err(e) => break e,
        }
    };
    // The moment of step k is taken at its midpoint, (k + ½) ms: the first past 10.2 ms is
    // step 10's.
    assert_eq!(steps, 10);
    assert!(matches!(err, KneeError::Failed { knee: 0, .. }), "{err}");
    let angle = knees.angle(knee, &world);
    assert!(knees.step(&mut world).is_err());
    assert_eq!(knees.angle(knee, &world), angle, "the world did not step");
}
