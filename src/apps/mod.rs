//! The applications on top of the library: the synthetic experiments, the main job
//! (`pipeline`: fits, validation, report), its figures, export to OpenSim, Kane vs engine
//! comparison, the benchmark, and what the commands record.

pub mod bench;
pub mod compare;
pub mod experiment;
pub mod export;
pub mod figures;
pub mod pipeline;
#[cfg(feature = "record")]
pub mod recordings;
