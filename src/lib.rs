//! # fesknee
//!
//! A knee-joint model of people with spinal cord injury under functional electrical
//! stimulation, after Ibrahim et al. (papers in `shared/seeds`, decisions in `SPEC.md`):
//! a URDF leg in a rapier multibody with a knee joint-torque plugin, the papers' Kane
//! equation beside the exact rigid body, fuzzy passive and active knee moments, and the
//! genetic identification of a subject from a pendulum and an FES swinging-leg test.
//!
//! Data flows one way: experiment → trial file → identification → model file →
//! simulation / control / recording. The modules follow it, each importing only those before
//! it: [`formats`] → [`fuzzy`], [`optim`] → [`model`] → [`dynamics`], [`engine`], [`sim`] →
//! `identify` → `control` → `record` → `apps`.
//!
//! Conventions (SPEC §1): knee angle `θ` from the hanging vertical, extension positive;
//! moments positive when they extend; SI units inside, degrees and µs at file boundaries.

#[cfg(feature = "tool")]
pub mod apps;
#[cfg(feature = "tool")]
pub mod control;
pub mod dynamics;
pub mod engine;
pub mod formats;
pub mod fuzzy;
#[cfg(feature = "tool")]
pub mod identify;
pub mod model;
pub mod optim;
#[cfg(feature = "python")]
mod python;
#[cfg(feature = "record")]
pub mod record;
pub mod sim;

/// The rapier and nalgebra this crate is built with: a world of your own that the knee drives
/// must use these (`fesknee::rapier3d::prelude::*`).
pub use nalgebra;
pub use rapier3d;

/// The README's Rust examples, compiled as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
