//! Checkpoint plumbing: the random generator's exact state, non-finite numbers in JSON, and
//! atomic writes (a killed run never leaves half a checkpoint).

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use super::inf_as_null;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: cannot read checkpoint: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot write checkpoint: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a checkpoint of this run: {message}")]
    Mismatch { path: PathBuf, message: String },
    /// The run was asked to stop ([`super::Observer::interrupted`]) between generations.
    #[error("{}", interrupted_message(.path.as_deref()))]
    Interrupted { path: Option<PathBuf> },
}

fn interrupted_message(path: Option<&Path>) -> String {
    match path {
        Some(p) => format!(
            "interrupted: the run is saved in {}; run the same command again to resume it",
            p.display()
        ),
        // A fit given none (the library's, the pipeline's stages): a hint to give one would
        // name an option the caller may not have.
        None => "interrupted: nothing was saved; the same command starts the fit afresh".into(),
    }
}

/// Where the polish after a global search keeps its checkpoint: `<stem>.lm.json` beside the
/// search's.
pub fn polish_path(search: &Path) -> PathBuf {
    part_path(search, "lm")
}

/// Where a later part of a fit keeps its checkpoint: `<stem>.<part>.json` beside the first
/// part's.
pub fn part_path(first: &Path, part: &str) -> PathBuf {
    let stem = first
        .file_stem()
        .map_or("checkpoint".into(), |s| s.to_string_lossy());
    first.with_file_name(format!("{stem}.{part}.json"))
}

/// The exact position of a ChaCha8 stream.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    seed: String,
    stream: u64,
    word_pos: String,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    pub fn restore(&self) -> Option<ChaCha8Rng> {
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(self.seed.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse().ok()?);
        Some(rng)
    }
}

/// Bits as a `0`/`1` string.
pub fn bits_to_string(bits: &[u8]) -> String {
    bits.iter()
        .map(|&b| if b == 1 { '1' } else { '0' })
        .collect()
}

/// Chromosomes from their strings, each of length `len`; `None` if any is malformed.
pub fn strings_to_chromosomes(strings: &[String], len: usize) -> Option<Vec<Vec<u8>>> {
    strings
        .iter()
        .map(|s| string_to_bits(s).filter(|b| b.len() == len))
        .collect()
}

fn string_to_bits(s: &str) -> Option<Vec<u8>> {
    s.chars()
        .map(|c| match c {
            '0' => Some(0),
            '1' => Some(1),
            _ => None,
        })
        .collect()
}

/// Writes `value` as JSON to `path` through a temporary file and a rename.
pub fn save_json<T: Serialize>(path: &Path, value: &T) -> Result<(), CheckpointError> {
    let tmp = path.with_extension("json.tmp");
    let text = serde_json::to_string(value).expect("checkpoints serialise");
    std::fs::write(&tmp, text).map_err(|source| CheckpointError::Write {
        path: tmp.clone(),
        source,
    })?;
    std::fs::rename(&tmp, path).map_err(|source| CheckpointError::Write {
        path: path.to_path_buf(),
        source,
    })
}

pub fn load_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, CheckpointError> {
    let text = std::fs::read_to_string(path).map_err(|source| CheckpointError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| CheckpointError::Mismatch {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
