//! A small Mamdani fuzzy inference engine with MATLAB Fuzzy Logic Toolbox semantics
//! (SPEC §3.1), split as fuzzylite is: membership functions ([`terms`]), rules ([`rules`]),
//! the system and its evaluation ([`system`]), defuzzifiers ([`defuzz`]) and MATLAB `.fis`
//! import/export ([`fis_file`]).

pub mod cases;
mod compiled;
pub mod defuzz;
pub mod fis_file;
pub mod inference;
pub mod rules;
pub mod system;
pub mod table;
pub mod terms;

pub use defuzz::Defuzz;
pub use inference::Inference;
pub use rules::{Clause, Connective, Rule};
pub use system::{Fis, FisError, Term, Variable};
pub use terms::Mf;

/// Most inputs a system may have (evaluation uses fixed-size stack buffers).
pub const MAX_INPUTS: usize = 8;
/// Most terms a variable may have.
pub const MAX_TERMS: usize = 16;
/// MATLAB's default number of centroid sample points.
pub const SAMPLES: usize = 101;
