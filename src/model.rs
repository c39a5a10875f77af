//! Model files (JSON): what an identification produces and a simulation loads back — the
//! subject's identified body parameters and the fuzzy knee moments.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::identify::stage1::Stage1Fit;
use crate::moments::fuzzy::{ActiveModel, PassiveModel};
use crate::subject::BodyParams;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a fesknee model file: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// An identified knee model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Name of the subject the model was identified for.
    #[serde(default)]
    pub subject: String,
    /// Identified inertia parameters (SPEC §2.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<BodyParams>,
    /// Fuzzy passive viscoelasticity (SPEC §3.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passive: Option<PassiveModel>,
    /// Fuzzy active properties (SPEC §3.3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub active: Option<ActiveModel>,
    /// How stage 1 produced `body` and `passive`: settings, seed, MSE, history.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage1: Option<Stage1Fit>,
}

impl ModelFile {
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| ModelError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let text = serde_json::to_string_pretty(self).expect("models serialise");
        std::fs::write(path, text).map_err(|source| ModelError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}
