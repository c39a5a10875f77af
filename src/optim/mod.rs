//! Optimisers behind one problem interface: the Sheffield-toolbox GA and Fonseca–Fleming MOGA
//! on binary chromosomes (SPEC §3.4–3.5), and CMA-ES as a baseline. All evaluate in parallel,
//! give bit-identical results for a seed on any thread count, report every generation to an
//! observer, and (GA, MOGA) checkpoint every generation so a killed run resumes exactly.

pub mod checkpoint;
pub mod cmaes;
pub mod encoding;
pub mod ga;
pub mod lm;
pub mod moga;
pub mod observer;
pub mod operators;
pub mod problem;
pub mod uncertainty;

pub use cmaes::{CmaConfig, minimise_cma};
pub use encoding::{Encoding, Gene};
pub use ga::{GaConfig, Outcome, StopReason, minimise};
pub use lm::{LmConfig, polish};
pub use moga::{MogaConfig, MogaOutcome, minimise_multi};
pub use observer::{GenerationStats, Observer, Progress};
pub use problem::{Anchored, LeastSquares, MeanSquare, MultiProblem, Problem};
pub use uncertainty::Uncertainty;
