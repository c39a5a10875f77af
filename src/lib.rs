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
#[cfg(feature = "tool")]
pub mod bench;
#[cfg(feature = "tool")]
pub mod compare;
#[cfg(feature = "tool")]
pub mod control;
pub mod csv_table;
pub mod dynamics;
pub mod engine;
#[cfg(feature = "tool")]
pub mod experiment;
#[cfg(feature = "tool")]
pub mod export;
#[cfg(feature = "tool")]
pub mod figures;
pub mod fuzzy;
#[cfg(feature = "tool")]
pub mod identify;
#[cfg(feature = "tool")]
pub mod import;
pub mod knee;
#[cfg(feature = "tool")]
pub mod limb_scene;
pub mod model;
pub mod moments;
pub mod optim;
#[cfg(feature = "tool")]
pub mod pipeline;
#[cfg(feature = "python")]
mod python;
#[cfg(feature = "record")]
pub mod record;
#[cfg(feature = "record")]
pub mod recordings;
#[cfg(feature = "tool")]
pub mod scene;
#[cfg(feature = "tool")]
pub mod session;
pub mod sim;
pub mod stimulation;
pub mod subject;
pub mod trial;

/// The rapier and nalgebra this crate is built with: a world of your own that the knee drives
/// must use these (`fesknee::rapier3d::prelude::*`).
pub use nalgebra;
pub use rapier3d;

/// The README's Rust examples, compiled as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
