//! Calibration files: the versioned JSON that `gfs calibrate` writes and `gfs thickness`
//! and the surface check read.
//!
//! ```json
//! {
//!   "format": "spraycell-gfs-calibration",
//!   "version": 2,
//!   "kind": "hand_eye",            // or "depth", "reflectance", "deposition"
//!   "camera_id": "cam0",           // null for "deposition"
//!   "created_by": "gfs 0.1.0",
//!   "model": { ... },              // the fitted model of that kind, SI units
//!   "report": { ... }              // fit residuals and counts (informative)
//! }
//! ```
//!
//! A reader refuses another `format`, a newer `version` and a different `kind` than it
//! asked for, naming the file. Version 2 added the deposition relation's
//! `line_spacing_m` (the test rasters' spacing, without which the relation cannot give the
//! thickness of a raster of another spacing): a version-1 deposition file is refused with
//! that reason; the other kinds are unchanged and read at either version.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::deposition::DepositionRelation;
use crate::depth_compensation::DepthCompensation;
use crate::hand_eye::HandEyeCalibration;
use crate::io::{self, IoError};
use crate::reflectance::ReflectanceCalibration;

/// The `format` value of every calibration file.
pub const FORMAT: &str = "spraycell-gfs-calibration";
/// The current (and newest readable) version.
pub const VERSION: u32 = 2;

/// Errors of reading or writing calibration files.
#[derive(Debug, Error)]
pub enum CalibrationFileError {
    /// The file could not be read.
    #[error("cannot read calibration file {path}: {cause}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// The JSON is malformed or misses a key.
    #[error("invalid calibration file {path}: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message (names the key).
        message: String,
    },
    /// Another format or a newer version.
    #[error("calibration file {path}: format {format:?} version {version} is not readable (expected {FORMAT:?} version <= {VERSION})")]
    Version {
        /// The file.
        path: PathBuf,
        /// Its format.
        format: String,
        /// Its version.
        version: u32,
    },
    /// A version whose layout of this kind the reader no longer accepts.
    #[error("calibration file {path}: a version-{version} {kind} file {reason}; fit it again with this gfs")]
    Outdated {
        /// The file.
        path: PathBuf,
        /// Its version.
        version: u32,
        /// Its kind.
        kind: String,
        /// What the old layout lacks.
        reason: &'static str,
    },
    /// Another kind than requested.
    #[error("calibration file {path} holds a {found} calibration, but a {expected} calibration is needed")]
    Kind {
        /// The file.
        path: PathBuf,
        /// Kind found.
        found: &'static str,
        /// Kind needed.
        expected: &'static str,
    },
    /// Writing failed.
    #[error(transparent)]
    Io(#[from] IoError),
}

/// The model a calibration file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "model", rename_all = "snake_case")]
pub enum Calibration {
    /// Depth error compensation.
    Depth(DepthCompensation),
    /// Intensity to reflectance.
    Reflectance(ReflectanceCalibration),
    /// Hand–eye transform.
    HandEye(HandEyeCalibration),
    /// Nozzle deposition relation.
    Deposition(DepositionRelation),
}

impl Calibration {
    /// The `kind` name.
    pub fn kind(&self) -> &'static str {
        match self {
            Calibration::Depth(_) => "depth",
            Calibration::Reflectance(_) => "reflectance",
            Calibration::HandEye(_) => "hand_eye",
            Calibration::Deposition(_) => "deposition",
        }
    }
}

/// A calibration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Layout version.
    pub version: u32,
    /// The camera it belongs to (`None` for the deposition relation).
    pub camera_id: Option<String>,
    /// Program that wrote it.
    pub created_by: String,
    /// The model.
    #[serde(flatten)]
    pub calibration: Calibration,
    /// The fit's report (residuals, counts).
    #[serde(default)]
    pub report: serde_json::Value,
}

impl CalibrationFile {
    /// A new file of the current version.
    pub fn new(camera_id: Option<&str>, calibration: Calibration, report: serde_json::Value) -> Self {
        CalibrationFile {
            format: FORMAT.to_string(),
            version: VERSION,
            camera_id: camera_id.map(str::to_string),
            created_by: format!("gfs {}", env!("CARGO_PKG_VERSION")),
            calibration,
            report,
        }
    }

    /// Reads and checks format and version.
    pub fn read(path: &Path) -> Result<Self, CalibrationFileError> {
        let text = std::fs::read_to_string(path)
            .map_err(|cause| CalibrationFileError::Read { path: path.to_owned(), cause })?;
        // Check the envelope first so a newer version is reported as such, not as a key error.
        #[derive(Deserialize)]
        struct Envelope {
            format: String,
            version: u32,
            kind: Option<String>,
        }
        let json = |e: serde_json::Error| CalibrationFileError::Json { path: path.to_owned(), message: e.to_string() };
        let envelope: Envelope = serde_json::from_str(&text).map_err(json)?;
        if envelope.format != FORMAT || envelope.version > VERSION || envelope.version == 0 {
            return Err(CalibrationFileError::Version { path: path.to_owned(), format: envelope.format, version: envelope.version });
        }
        if envelope.version < 2 && envelope.kind.as_deref() == Some("deposition") {
            return Err(CalibrationFileError::Outdated {
                path: path.to_owned(),
                version: envelope.version,
                kind: "deposition".to_owned(),
                reason: "does not record the test rasters' line spacing",
            });
        }
        let file: Self = serde_json::from_str(&text).map_err(json)?;
        let invalid = |message: String| CalibrationFileError::Json { path: path.to_owned(), message };
        match &file.calibration {
            Calibration::Deposition(d) => d.validate().map_err(|e| invalid(e.to_string()))?,
            Calibration::Reflectance(r) => r.validate().map_err(|e| invalid(e.to_string()))?,
            Calibration::Depth(_) | Calibration::HandEye(_) => {}
        }
        Ok(file)
    }

    /// Writes atomically (pretty-printed JSON).
    pub fn write(&self, path: &Path) -> Result<(), CalibrationFileError> {
        let text = serde_json::to_vec_pretty(self).map_err(|e| IoError::format(path, e.to_string()))?;
        io::write_atomic(path, |w| std::io::Write::write_all(w, &text))?;
        Ok(())
    }

    /// The kind-specific error for a wrong kind.
    pub fn wrong_kind(&self, path: &Path, expected: &'static str) -> CalibrationFileError {
        CalibrationFileError::Kind { path: path.to_owned(), found: self.calibration.kind(), expected }
    }
}

/// Errors of assembling a camera model from calibration files.
#[derive(Debug, Error)]
pub enum CalibrationSetError {
    /// A file could not be read.
    #[error(transparent)]
    File(#[from] CalibrationFileError),
    /// Two files of the same kind for the same camera.
    #[error("calibration files {first} and {second} are both {kind} calibrations of camera {camera_id}")]
    Duplicate {
        /// One file.
        first: PathBuf,
        /// The other.
        second: PathBuf,
        /// Kind.
        kind: &'static str,
        /// Camera.
        camera_id: String,
    },
    /// A per-camera file without a camera id.
    #[error("calibration file {path} is a {kind} calibration without a camera_id")]
    NoCamera {
        /// The file.
        path: PathBuf,
        /// Kind.
        kind: &'static str,
    },
    /// No hand–eye calibration for a camera.
    #[error("no hand-eye calibration for camera {camera_id} (give its calibration file with --calibration)")]
    MissingHandEye {
        /// Camera.
        camera_id: String,
    },
    /// The camera cannot be told from the scan.
    #[error("{context} names no camera_id and {count} cameras have hand-eye calibrations: add \"camera_id\" to its meta.json")]
    AmbiguousCamera {
        /// What lacks the id.
        context: String,
        /// Cameras with hand–eye calibrations.
        count: usize,
    },
    /// Building the camera model failed.
    #[error(transparent)]
    Camera(#[from] crate::georef::GeorefError),
}

/// The calibration files of a cell, by camera and kind.
#[derive(Debug, Clone, Default)]
pub struct CalibrationSet {
    files: Vec<(PathBuf, CalibrationFile)>,
}

impl CalibrationSet {
    /// Reads the given files; at most one file per camera and kind (one deposition file).
    pub fn read(paths: &[PathBuf]) -> Result<Self, CalibrationSetError> {
        let mut files: Vec<(PathBuf, CalibrationFile)> = Vec::new();
        for path in paths {
            let file = CalibrationFile::read(path)?;
            let kind = file.calibration.kind();
            if kind != "deposition" && file.camera_id.is_none() {
                return Err(CalibrationSetError::NoCamera { path: path.clone(), kind });
            }
            if let Some((first, _)) =
                files.iter().find(|(_, f)| f.calibration.kind() == kind && f.camera_id == file.camera_id)
            {
                return Err(CalibrationSetError::Duplicate {
                    first: first.clone(),
                    second: path.clone(),
                    kind,
                    camera_id: file.camera_id.clone().unwrap_or_default(),
                });
            }
            files.push((path.clone(), file));
        }
        Ok(CalibrationSet { files })
    }

    fn find(&self, camera_id: &str, kind: &str) -> Option<&Calibration> {
        self.files
            .iter()
            .find(|(_, f)| f.calibration.kind() == kind && f.camera_id.as_deref() == Some(camera_id))
            .map(|(_, f)| &f.calibration)
    }

    /// The deposition relation, or the documented default if no file gives one.
    pub fn deposition(&self) -> DepositionRelation {
        self.files
            .iter()
            .find_map(|(_, f)| match &f.calibration {
                Calibration::Deposition(d) => Some(*d),
                _ => None,
            })
            .unwrap_or_default()
    }

    /// The camera a scan belongs to: its own id, or the only camera with a hand–eye file.
    pub fn resolve_camera(&self, camera_id: Option<&str>, context: &str) -> Result<String, CalibrationSetError> {
        if let Some(id) = camera_id {
            return Ok(id.to_string());
        }
        let cameras: Vec<&str> = self
            .files
            .iter()
            .filter(|(_, f)| f.calibration.kind() == "hand_eye")
            .filter_map(|(_, f)| f.camera_id.as_deref())
            .collect();
        match cameras.as_slice() {
            [only] => Ok((*only).to_string()),
            _ => Err(CalibrationSetError::AmbiguousCamera { context: context.to_string(), count: cameras.len() }),
        }
    }

    /// The camera model of `camera_id` with `intrinsics`: its hand–eye transform (required)
    /// and its depth and reflectance calibrations (if present).
    pub fn camera_model(
        &self,
        camera_id: &str,
        intrinsics: crate::camera::Intrinsics,
    ) -> Result<crate::georef::CameraModel, CalibrationSetError> {
        let Some(Calibration::HandEye(hand_eye)) = self.find(camera_id, "hand_eye") else {
            return Err(CalibrationSetError::MissingHandEye { camera_id: camera_id.to_string() });
        };
        let mut model = crate::georef::CameraModel::new(camera_id, intrinsics, hand_eye.tool0_from_camera)?;
        if let Some(Calibration::Depth(depth)) = self.find(camera_id, "depth") {
            model = model.with_depth_compensation(depth.clone())?;
        }
        if let Some(Calibration::Reflectance(r)) = self.find(camera_id, "reflectance") {
            model = model.with_reflectance(r.clone());
        }
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_version_checks() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("dep.json");
        let file = CalibrationFile::new(None, Calibration::Deposition(DepositionRelation::default()), serde_json::json!({"passes": 0}));
        file.write(&path).expect("write");
        let back = CalibrationFile::read(&path).expect("read");
        assert_eq!(back, file);
        let written = std::fs::read_to_string(&path).expect("read");
        std::fs::write(&path, written.replace("\"version\": 2", "\"version\": 3")).expect("write");
        let err = CalibrationFile::read(&path).expect_err("newer version");
        assert!(err.to_string().contains("version 3"), "{err}");
        // A version-1 deposition relation lacks the line spacing; a version-1 file of another
        // kind is read as before.
        std::fs::write(&path, written.replace("\"version\": 2", "\"version\": 1")).expect("write");
        let err = CalibrationFile::read(&path).expect_err("version-1 deposition");
        assert!(err.to_string().contains("dep.json") && err.to_string().contains("line spacing"), "{err}");
        std::fs::write(&path, written.replace("\"line_spacing_m\": 0.08", "\"line_spacing_m\": 0.0")).expect("write");
        let err = CalibrationFile::read(&path).expect_err("zero line spacing");
        assert!(err.to_string().contains("dep.json") && err.to_string().contains("line_spacing_m = 0"), "{err}");
        std::fs::write(&path, "{\"format\": \"spraycell-gfs-calibration\", \"version\": 1, \"kind\": \"depth\"}").expect("write");
        let err = CalibrationFile::read(&path).expect_err("missing model");
        assert!(err.to_string().contains("dep.json"), "{err}");
    }
}
