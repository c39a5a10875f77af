//! An identified knee in a rapier world of your own (issue 24): a chair, a thigh strapped to
//! it, and a shank–foot built with rapier's API from the model's mass properties; the model
//! file's knee attached to that revolute joint, stimulated with the default training programme
//! (SPEC §4.4), stepped at 1 ms. Nothing here uses the project's URDF.
//!
//! ```sh
//! cargo run --release -- pipeline            # writes out/model.json
//! cargo run --release --example own_world -- out/model.json > own.csv
//! ```
//!
//! Prints `time_s,knee_angle_deg` at 100 Hz; `fesknee export --model out/model.json --rate 100`
//! simulates the same model and programme on the URDF leg.

use fesknee::engine::knee::{KneeJointBuilder, KneeModel, KneeSet};
use fesknee::formats::stimulation::PulseTrain;
use fesknee::rapier3d::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).unwrap_or("out/model.json".into());
    let model = KneeModel::load(path.as_ref())?;
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        ..Default::default()
    };
    world.integration_parameters.dt = 0.001;
    world.integration_parameters.num_solver_iterations = 4;

    // A chair (fixed, with a seat to sit on) and the thigh strapped to it, horizontal along +x.
    let seat = Vector::new(0.0, 0.0, 0.5);
    let chair = world
        .bodies
        .insert(RigidBodyBuilder::fixed().translation(seat));
    let cushion =
        ColliderBuilder::cuboid(0.25, 0.25, 0.03).translation(Vector::new(0.1, 0.0, -0.1));
    let (bodies, colliders) = (&mut world.bodies, &mut world.colliders);
    colliders.insert_with_parent(cushion, chair, bodies);
    let thigh = bodies.insert(
        RigidBodyBuilder::dynamic()
            .translation(seat)
            .additional_mass(8.0),
    );
    let strap = FixedJointBuilder::new();
    world
        .multibody_joints
        .insert(chair, thigh, strap, true)
        .ok_or("strap")?;

    // The shank–foot hanging from the knee, 0.42 m along the thigh; the foot points along +x.
    let knee_at = Vector::new(0.42, 0.0, 0.0);
    let shank = world.bodies.insert(
        RigidBodyBuilder::dynamic()
            .translation(seat + knee_at)
            .can_sleep(false)
            .additional_mass_properties(model.mass_properties([0.0, 0.0, -1.0], [1.0, 0.0, 0.0])?),
    );
    // Extension lifts the foot forward: a rotation about −y.
    let hinge = RevoluteJointBuilder::new(-Vector::Y).local_anchor1(knee_at);
    let joint = world
        .multibody_joints
        .insert(thigh, shank, hinge, true)
        .ok_or("knee")?;

    // The identified knee on that joint, from its rest angle, under the training programme.
    let mut knees = KneeSet::new();
    let knee = knees.insert(
        KneeJointBuilder::new(joint).build(&mut world)?,
        model.moments(),
    );
    knees.set_state(knee, &mut world, model.rest_angle(), 0.0);
    let programme = PulseTrain::default_training(1.0);
    println!("time_s,knee_angle_deg");
    for k in 0..=(programme.duration() * 1000.0).round() as usize {
        if k % 10 == 0 {
            let angle = knees.angle(knee, &world).to_degrees();
            println!("{:.2},{angle:.6}", knees.time());
        }
        knees.set_pulsewidth(knee, programme.at(knees.time()))?;
        knees.step(&mut world)?;
    }
    Ok(())
}
