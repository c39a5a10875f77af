//! fesknee's integration tests, one binary: each module is one part of the library, tested
//! through its public API (and `cli` through the built `fesknee` binary). One binary rather than
//! one per file: each links the whole library, rerun's SDK included, so separate binaries cost a
//! link and hundreds of megabytes each.

mod c3d;
mod cli;
mod common;
mod control;
mod engine;
mod experiment;
mod failure;
mod fuzzy;
mod identify;
mod import;
mod knee;
mod layout;
mod limb;
mod model;
mod optim;
mod plugin;
#[cfg(feature = "record")]
mod record;
mod robustness;
mod session;
mod stage2;
mod stimulation;
mod subject;
mod trial;
