//! Optimisers behind one problem interface: the Sheffield-toolbox GA and Fonseca–Fleming MOGA
//! on binary chromosomes (SPEC §3.4–3.5), and CMA-ES as a baseline. All evaluate in parallel,
//! give bit-identical results for a seed on any thread count, report every generation to an
//! observer, and (GA, MOGA) checkpoint every generation so a killed run resumes exactly.

//!
//! Without the `tool` feature only what a model file records of a run: [`GenerationStats`].

#[cfg(feature = "tool")]
pub mod checkpoint;
#[cfg(feature = "tool")]
pub mod cmaes;
#[cfg(feature = "tool")]
pub mod encoding;
#[cfg(feature = "tool")]
pub mod ga;
pub mod inf_as_null;
#[cfg(feature = "tool")]
pub mod lm;
#[cfg(feature = "tool")]
pub mod moga;
pub mod observer;
#[cfg(feature = "tool")]
pub mod operators;
#[cfg(feature = "tool")]
pub mod problem;
#[cfg(feature = "tool")]
pub mod uncertainty;

#[cfg(feature = "tool")]
pub use cmaes::{CmaConfig, minimise_cma};
#[cfg(feature = "tool")]
pub use encoding::{Encoding, Gene};
#[cfg(feature = "tool")]
pub use ga::{GaConfig, Outcome, StopReason, minimise};
#[cfg(feature = "tool")]
pub use lm::{LmConfig, polish, polish_approximate};
#[cfg(feature = "tool")]
pub use moga::{MogaConfig, MogaOutcome, minimise_multi};
#[cfg(feature = "tool")]
pub use observer::Progress;
pub use observer::{Continuing, GenerationStats, Observer};
#[cfg(feature = "tool")]
pub use problem::{Anchored, LeastSquares, MeanSquare, MultiProblem, Problem};
#[cfg(feature = "tool")]
pub use uncertainty::{Uncertainty, long_run_variance};
