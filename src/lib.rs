//! # fesknee
//!
//! A knee-joint model of people with spinal cord injury under functional electrical
//! stimulation, after Ibrahim et al. (papers in `shared/seeds`, decisions in `SPEC.md`):
//! a URDF leg in a rapier multibody with a knee joint-torque plugin, the papers' Kane
//! equation beside the exact rigid body, fuzzy passive and active knee moments, and the
//! genetic identification of a subject from a pendulum and an FES swinging-leg test.
//!
//! Data flows one way: experiment → trial file → identification → model file →
//! simulation / recording.
//!
//! Conventions (SPEC §1): knee angle `θ` from the hanging vertical, extension positive;
//! moments positive when they extend; SI units inside, degrees and µs at file boundaries.

pub mod anthropometry;
pub mod bench;
pub mod compare;
pub mod control;
pub mod csv_table;
pub mod dynamics;
pub mod engine;
pub mod experiment;
pub mod figures;
pub mod fuzzy;
pub mod identify;
pub mod import;
pub mod limb_scene;
pub mod model;
pub mod moments;
pub mod optim;
pub mod pipeline;
#[cfg(feature = "record")]
pub mod record;
pub mod scene;
pub mod session;
pub mod sim;
pub mod stimulation;
pub mod subject;
pub mod trial;
