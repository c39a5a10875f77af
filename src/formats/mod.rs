//! What comes in and goes out as files, and their readers: trial CSVs and lab files (OpenSim,
//! MATLAB, C3D), pulsewidth programmes, session files, the one CSV reading path, and the
//! default files compiled in (shipped.rs). Nothing here knows a model or a simulation.

pub mod csv_table;
#[cfg(feature = "tool")]
pub mod import;
#[cfg(feature = "tool")]
pub mod session;
pub mod shipped;
pub mod stimulation;
pub mod trial;
