//! Optimisers: chromosome encoding, the Sheffield-toolbox GA and MOGA, CMA-ES, checkpoints.

pub mod encoding;

pub use encoding::Gene;
