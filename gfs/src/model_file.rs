//! The versioned surface-quality model file: one trained classifier for one production
//! step, with everything needed to use it again identically.
//!
//! JSON with keys `format` (`"spraycell-gfs-surface-model"`), `version`, `step`,
//! `radius_m`, `method`, `feature_names` (all K per-pixel features, in the order the
//! feature images have), `selected` (indices into them, the classifier's inputs),
//! `forest`, `validation` (the held-out report). Loading a file of another format,
//! version or step is an error naming what was found. Writing is atomic; a saved and
//! reloaded model is equal to the original and writes the same bytes.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::features::Method;
use crate::forest::RandomForest;
use crate::metrics::Report;
use crate::steps::CheckedStep;

/// The `format` value of a model file.
pub const MODEL_FORMAT: &str = "spraycell-gfs-surface-model";
/// The version this code writes and reads.
pub const MODEL_VERSION: u32 = 1;

/// A trained surface-quality model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceModel {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// Always [`MODEL_VERSION`] when written by this code.
    pub version: u32,
    /// The production step it classifies.
    pub step: CheckedStep,
    /// Search radius of the features (m).
    pub radius_m: f64,
    /// Neighbourhood method of the features.
    pub method: Method,
    /// Names of all per-pixel features, in feature-image order.
    pub feature_names: Vec<String>,
    /// Indices of the features the forest reads, in its input order.
    pub selected: Vec<usize>,
    /// The classifier: class 0 desired, class 1 undesired.
    pub forest: RandomForest,
    /// Scores on the held-out pixels.
    pub validation: Option<Report>,
}

/// Why a model file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// Cannot read or parse.
    #[error("cannot read model {path}: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Not a model file.
    #[error("{path} is not a surface model (format {found:?}, expected {MODEL_FORMAT:?})")]
    Format {
        /// The file.
        path: PathBuf,
        /// The format found.
        found: String,
    },
    /// Another version.
    #[error("model {path} has version {found}, this gfs reads version {MODEL_VERSION}: retrain it with `gfs train`")]
    Version {
        /// The file.
        path: PathBuf,
        /// The version found.
        found: u32,
    },
    /// Another step.
    #[error("model {path} is for step {found}, not step {expected}")]
    Step {
        /// The file.
        path: PathBuf,
        /// Step found.
        found: &'static str,
        /// Step asked for.
        expected: &'static str,
    },
    /// Inconsistent content.
    #[error("model {path} is inconsistent: {message}")]
    Inconsistent {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Cannot write.
    #[error(transparent)]
    Write(#[from] crate::io::IoError),
}

impl SurfaceModel {
    /// Serialises to the file's JSON text.
    pub fn to_json(&self) -> String {
        // A model holds only plain numbers and strings: serialisation cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Writes the model atomically.
    pub fn save(&self, path: &Path) -> Result<(), ModelFileError> {
        let text = self.to_json();
        crate::io::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
        Ok(())
    }

    /// Reads a model; `expected_step` (if given) must match.
    pub fn load(path: &Path, expected_step: Option<CheckedStep>) -> Result<Self, ModelFileError> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelFileError::Read { path: path.into(), message: e.to_string() })?;
        // Check format and version before the full structure, so an old file gets the
        // version message rather than a missing-field one.
        let header: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ModelFileError::Read { path: path.into(), message: e.to_string() })?;
        let format = header.get("format").and_then(|v| v.as_str()).unwrap_or("").to_string();
        if format != MODEL_FORMAT {
            return Err(ModelFileError::Format { path: path.into(), found: format });
        }
        let version = header.get("version").and_then(|v| v.as_u64()).unwrap_or(0) as u32;
        if version != MODEL_VERSION {
            return Err(ModelFileError::Version { path: path.into(), found: version });
        }
        let model: Self = serde_json::from_value(header).map_err(|e| ModelFileError::Read { path: path.into(), message: e.to_string() })?;
        if let Some(expected) = expected_step
            && model.step != expected {
                return Err(ModelFileError::Step { path: path.into(), found: model.step.name(), expected: expected.name() });
            }
        // The features this gfs computes, by name and order: a model of another feature set
        // would fail on its first image, after a step's work.
        let names = crate::features::feature_names();
        if model.feature_names != names {
            let differ = model.feature_names.iter().zip(&names).position(|(a, b)| a != b).unwrap_or(model.feature_names.len().min(names.len()));
            return Err(ModelFileError::Inconsistent {
                path: path.into(),
                message: format!(
                    "its {} features are not the {} this gfs computes (they differ from position {differ}, {:?}): retrain it with `gfs train`",
                    model.feature_names.len(),
                    names.len(),
                    model.feature_names.get(differ).map_or("(none)", String::as_str)
                ),
            });
        }
        if model.selected.len() != model.forest.n_features() || model.selected.iter().any(|&i| i >= model.feature_names.len()) {
            return Err(ModelFileError::Inconsistent {
                path: path.into(),
                message: format!(
                    "{} selected features of {} for a forest of {} inputs",
                    model.selected.len(),
                    model.feature_names.len(),
                    model.forest.n_features()
                ),
            });
        }
        Ok(model)
    }
}
