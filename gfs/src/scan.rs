//! Scans on disk: what `gfs thickness --scan` reads.
//!
//! A scan is either a **camera scan directory**, one acquisition of one camera at one
//! robot pose:
//!
//! ```text
//! scan_dir/
//!   meta.json        camera metadata (ARCHITECTURE.md): width, height, fx, fy, cx, cy,
//!                    distortion, depth_scale_m_per_count, depth_offset_m, exposure_us, ...
//!                    optional "camera_id" (matches the calibration files),
//!                    "temperature_c" (sensor temperature, for a depth compensation
//!                    with a temperature term) and "modulation_mhz" (the operating
//!                    mode's modulation frequencies, for the multipath correction)
//!   pose.json        reported base_from_tool0: {"position_mm": [..], "quaternion_wxyz": [..]}
//!   and one of, in this order of precedence:
//!   frame_00_depth_c16.npy|png, frame_00_intensity.npy|png, frame_00_confidence.npy|png,
//!   frame_01_... (consecutive from 00)   raw Coord3D_C16 frames (u16 NPY or 16-bit PNG),
//!                                        averaged here
//!   depth.npy        averaged depth, f32 metres along the optical axis, NaN invalid
//!                    (optional intensity.npy f32, depth_sigma.npy f32 metres)
//!   depth.png        16-bit depth counts scaled by meta.json's depth_scale_m_per_count and
//!                    depth_offset_m, 0 invalid (optional intensity.png)
//!   cloud.ply        organized PLY in the camera optical frame (z is the depth), optional
//!                    scalar field intensity
//! ```
//!
//! ([`write_averaged`] writes the `depth.npy` form: what the GFS holds of a view once its
//! frames are averaged; [`write_frames`] the raw frames in NPY), or a **georeferenced PLY cloud** file (points in the robot base frame, metres; optional
//! scalar fields `intensity`, `reflectance`), for which no sensor position is known.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

use crate::acquisition::{AcquisitionConfig, AveragedFrame};
use crate::calibration_file::{CalibrationSet, CalibrationSetError};
use crate::camera::{CameraError, Intrinsics};
use crate::frame::{FrameError, RawFrame};
use crate::georef::{self, CameraModel, GeoView, GeorefError, ViewConditions};
use crate::image::Image;
use crate::io::{self, IoError};
use crate::multipath::MultipathCorrection;
use crate::pose::{ControllerPose, PoseError};

/// Uncertainty assumed for a depth image without one, metres: the single-frame noise of a
/// Helios-class camera at 40 cm is about 1 mm; a stored average of 30 frames is better, so
/// this is conservative (assumption; write depth_sigma.npy to give the real one).
pub const DEFAULT_DEPTH_SIGMA_M: f32 = 0.5e-3;

/// Errors of reading a scan.
#[derive(Debug, Error)]
pub enum ScanError {
    /// The path is neither a scan directory nor a PLY file.
    #[error("scan {path}: {message}")]
    Layout {
        /// The scan.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read.
    #[error(transparent)]
    Io(#[from] IoError),
    /// `meta.json` is invalid.
    #[error(transparent)]
    Intrinsics(#[from] CameraError),
    /// `pose.json` is invalid.
    #[error(transparent)]
    Pose(#[from] PoseError),
    /// The raw frames are inconsistent.
    #[error("scan {path}: frame {index}: {cause}")]
    Frame {
        /// The scan.
        path: PathBuf,
        /// Frame index.
        index: usize,
        /// The cause.
        cause: FrameError,
    },
    /// An image does not match the intrinsics.
    #[error("scan {path}: {file} is {size:?} (width, height) but meta.json says {expected:?}")]
    Size {
        /// The scan.
        path: PathBuf,
        /// The file.
        file: String,
        /// Its size.
        size: (usize, usize),
        /// The size in meta.json.
        expected: (usize, usize),
    },
    /// The calibration files do not provide this scan's camera.
    #[error("scan {path}: {cause}")]
    Calibration {
        /// The scan.
        path: PathBuf,
        /// The cause.
        cause: CalibrationSetError,
    },
    /// Georeferencing failed.
    #[error("scan {path}: {cause}")]
    Georef {
        /// The scan.
        path: PathBuf,
        /// The cause.
        cause: GeorefError,
    },
}

/// The optional extra keys of `meta.json` that a scan uses.
#[derive(Debug, Deserialize, Default)]
struct MetaExtras {
    camera_id: Option<String>,
    temperature_c: Option<f64>,
    exposure_us: Option<f64>,
    depth_scale_m_per_count: Option<f64>,
    depth_offset_m: Option<f64>,
    modulation_mhz: Option<Vec<f64>>,
}

/// The depth data of a camera scan.
#[derive(Debug, Clone)]
pub enum ScanData {
    /// Raw frames, to be averaged.
    Frames(Vec<RawFrame>),
    /// An already averaged depth image.
    Averaged(Box<AveragedFrame>),
}

/// One acquisition of one camera at one pose, as read from disk.
#[derive(Debug, Clone)]
pub struct CameraScan {
    /// The directory.
    pub path: PathBuf,
    /// Camera id from `meta.json`, if given.
    pub camera_id: Option<String>,
    /// Intrinsics from `meta.json`.
    pub intrinsics: Intrinsics,
    /// Reported `base_from_tool0` from `pose.json` (`None` if the directory has none, as
    /// calibration captures of a plane may).
    pub pose: Option<ControllerPose>,
    /// Temperature and exposure from `meta.json`.
    pub conditions: ViewConditions,
    /// The operating mode's modulation frequencies, Hz, from `meta.json`'s
    /// `modulation_mhz`, if given (the multipath correction needs them).
    pub modulation_hz: Option<Vec<f64>>,
    /// The depth data.
    pub data: ScanData,
}

/// A scan: a camera scan directory or a georeferenced cloud.
#[derive(Debug, Clone)]
pub enum Scan {
    /// A camera scan directory.
    Camera(Box<CameraScan>),
    /// A georeferenced PLY cloud (already a view).
    Cloud(Box<GeoView>),
}

impl Scan {
    /// Reads a scan directory or a georeferenced PLY file.
    pub fn load(path: &Path) -> Result<Scan, ScanError> {
        if path.is_file() {
            if path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("ply")) {
                return load_cloud(path).map(|view| Scan::Cloud(Box::new(view)));
            }
            return Err(ScanError::Layout { path: path.to_owned(), message: "is a file but not a .ply cloud".into() });
        }
        if !path.is_dir() {
            return Err(ScanError::Layout { path: path.to_owned(), message: "does not exist".into() });
        }
        load_camera(path).map(|scan| Scan::Camera(Box::new(scan)))
    }
}

impl CameraScan {
    /// Averages (if needed) and georeferences the scan with `camera`, whose intrinsics must
    /// equal the scan's.
    pub fn georeference(&self, camera: &CameraModel, acquisition: &AcquisitionConfig) -> Result<GeoView, ScanError> {
        let wrap = |cause| ScanError::Georef { path: self.path.clone(), cause };
        if camera.intrinsics != self.intrinsics {
            return Err(ScanError::Layout {
                path: self.path.clone(),
                message: format!("intrinsics in meta.json differ from those of camera {}", camera.camera_id),
            });
        }
        let pose = self.pose.ok_or_else(|| ScanError::Layout {
            path: self.path.clone(),
            message: "has no pose.json (the reported base_from_tool0 is needed to georeference it)".into(),
        })?;
        let base_from_tool0 = pose.base_from_tool0()?;
        match &self.data {
            ScanData::Frames(frames) => {
                georef::georeference_frames(camera, frames, &base_from_tool0, &self.conditions, acquisition).map_err(wrap)
            }
            ScanData::Averaged(frame) => georef::georeference(camera, frame, &base_from_tool0, &self.conditions).map_err(wrap),
        }
    }

    /// The averaged frame: the raw frames averaged with `acquisition`, or the stored one.
    pub fn averaged(&self, acquisition: &AcquisitionConfig) -> Result<AveragedFrame, ScanError> {
        match &self.data {
            ScanData::Frames(frames) => crate::acquisition::acquire(frames, &self.intrinsics, acquisition).map_err(|source| {
                ScanError::Georef {
                    path: self.path.clone(),
                    cause: GeorefError::Acquisition { camera_id: self.camera_id.clone().unwrap_or_default(), cause: source },
                }
            }),
            ScanData::Averaged(frame) => Ok((**frame).clone()),
        }
    }
}

/// The files [`write_averaged`] writes into a camera scan directory.
pub const AVERAGED_SCAN_FILES: [&str; 5] = ["meta.json", "pose.json", "depth.npy", "intensity.npy", "depth_sigma.npy"];

/// Writes one camera's averaged acquisition at one pose as a camera scan directory that
/// [`Scan::load`] reads back as it was: `meta.json` (the intrinsics, `camera_id`, the
/// `conditions` and, unless empty, the modulation frequencies `modulation_hz` as
/// `modulation_mhz`), `pose.json` (the reported flange pose), `depth.npy`, `intensity.npy` and
/// `depth_sigma.npy`, all five together or none ([`io::write_together`]). The averaged
/// frame's per-pixel sample counts and confidences are not kept: georeferencing does not
/// read them.
pub fn write_averaged(dir: &Path, view: &ViewMeta<'_>, frame: &AveragedFrame) -> Result<(), ScanError> {
    let meta = view.meta_json(dir, None)?;
    let pose = view.pose_json(dir)?;
    let [meta_name, pose_name, depth, intensity, sigma] = AVERAGED_SCAN_FILES;
    io::write_together(dir, &AVERAGED_SCAN_FILES, |staging| {
        io::write_atomic(&staging.join(meta_name), |w| std::io::Write::write_all(w, meta.as_bytes()))?;
        io::write_atomic(&staging.join(pose_name), |w| std::io::Write::write_all(w, pose.as_bytes()))?;
        io::npy::write_image(&staging.join(depth), &frame.depth_m)?;
        io::npy::write_image(&staging.join(intensity), &frame.intensity)?;
        io::npy::write_image(&staging.join(sigma), &frame.depth_sigma_m)
    })?;
    Ok(())
}

/// Writes one camera's raw frames at one pose as a camera scan directory, as the camera
/// driver delivers them: `meta.json` (as [`write_averaged`]'s, plus the frames' depth scale
/// and offset), `pose.json` and `frame_<nn>_depth_c16.npy`, `frame_<nn>_intensity.npy`,
/// `frame_<nn>_confidence.npy` per frame, all together or none. [`Scan::load`] reads the
/// frames back as they were, and averaging them gives what the GFS averaged on arrival.
pub fn write_frames(dir: &Path, view: &ViewMeta<'_>, frames: &[RawFrame]) -> Result<(), ScanError> {
    let first = frames.first().ok_or_else(|| ScanError::Layout { path: dir.to_owned(), message: "a scan of no frames cannot be written".into() })?;
    let scale = (first.depth_scale_m_per_count, first.depth_offset_m);
    if let Some(i) = frames.iter().position(|f| (f.depth_scale_m_per_count, f.depth_offset_m) != scale) {
        return Err(ScanError::Layout { path: dir.to_owned(), message: format!("frame {i:02} has another depth scale or offset than frame 00; meta.json holds one") });
    }
    let meta = view.meta_json(dir, Some(scale))?;
    let pose = view.pose_json(dir)?;
    let channels = ["depth_c16", "intensity", "confidence"];
    let mut names = vec!["meta.json".to_owned(), "pose.json".to_owned()];
    names.extend((0..frames.len()).flat_map(|i| channels.map(|c| format!("frame_{i:02}_{c}.npy"))));
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    io::write_together(dir, &names, |staging| {
        io::write_atomic(&staging.join("meta.json"), |w| std::io::Write::write_all(w, meta.as_bytes()))?;
        io::write_atomic(&staging.join("pose.json"), |w| std::io::Write::write_all(w, pose.as_bytes()))?;
        for (i, frame) in frames.iter().enumerate() {
            for (channel, image) in channels.iter().zip([&frame.depth_c16, &frame.intensity, &frame.confidence]) {
                io::npy::write_image(&staging.join(format!("frame_{i:02}_{channel}.npy")), image)?;
            }
        }
        Ok(())
    })?;
    Ok(())
}

/// What a camera scan directory's `meta.json` and `pose.json` say about one view.
#[derive(Debug, Clone, Copy)]
pub struct ViewMeta<'a> {
    /// The camera (matches the calibration files).
    pub camera_id: &'a str,
    /// The intrinsics the camera reports.
    pub intrinsics: &'a Intrinsics,
    /// The flange pose the controller reports.
    pub pose: &'a ControllerPose,
    /// Temperature and exposure.
    pub conditions: ViewConditions,
    /// The operating mode's modulation frequencies, Hz (none: not written).
    pub modulation_hz: &'a [f64],
}

impl ViewMeta<'_> {
    /// `meta.json`'s text, with the frames' depth `scale` (m per count, offset m) if given.
    fn meta_json(&self, dir: &Path, scale: Option<(f64, f64)>) -> Result<String, ScanError> {
        let format_error = |e: serde_json::Error| ScanError::Io(IoError::format(dir.join("meta.json"), e.to_string()));
        let mut meta = serde_json::to_value(self.intrinsics).map_err(format_error)?;
        meta["camera_id"] = self.camera_id.into();
        if let Some(t) = self.conditions.temperature_c {
            meta["temperature_c"] = t.into();
        }
        if let Some(e) = self.conditions.exposure_us {
            meta["exposure_us"] = e.into();
        }
        if !self.modulation_hz.is_empty() {
            meta["modulation_mhz"] = self.modulation_hz.iter().map(|f| f / 1e6).collect::<Vec<f64>>().into();
        }
        if let Some((per_count, offset)) = scale {
            meta["depth_scale_m_per_count"] = per_count.into();
            meta["depth_offset_m"] = offset.into();
        }
        serde_json::to_string_pretty(&meta).map_err(format_error)
    }

    /// `pose.json`'s text.
    fn pose_json(&self, dir: &Path) -> Result<String, ScanError> {
        serde_json::to_string_pretty(self.pose).map_err(|e| ScanError::Io(IoError::format(dir.join("pose.json"), e.to_string())))
    }
}

/// How [`load_views`] turns scans into views.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// How raw frames are averaged.
    pub acquisition: AcquisitionConfig,
    /// Correct each camera scan's one-bounce multipath ([`crate::multipath`]) with the
    /// modulation frequencies in its `meta.json`; the scan's camera needs a reflectance
    /// calibration. A georeferenced cloud cannot be corrected and is refused.
    pub multipath_correction: bool,
}

/// Loads scans and georeferences them with the cameras' calibrations: camera scans get
/// their camera model from `calibrations` (by `camera_id`, or the only hand–eye camera),
/// PLY clouds are used as they are. A camera scan without a single valid pixel (raw frames
/// as [`crate::acquisition::acquire_view`] averages them, or an averaged depth that is
/// invalid throughout) is a view without points, with a warning, as in the closed loop.
pub fn load_views(paths: &[PathBuf], calibrations: &CalibrationSet, options: &LoadOptions) -> Result<Vec<GeoView>, ScanError> {
    let mut models: Vec<(CameraModel, Option<Vec<f64>>)> = Vec::new();
    let mut views = Vec::with_capacity(paths.len());
    for path in paths {
        match Scan::load(path)? {
            Scan::Cloud(_) if options.multipath_correction => {
                return Err(ScanError::Layout {
                    path: path.clone(),
                    message: "is a georeferenced cloud: the multipath correction needs a camera scan (its image and modulation frequencies)".into(),
                });
            }
            Scan::Cloud(view) => views.push(*view),
            Scan::Camera(scan) => {
                let context = format!("scan {}", path.display());
                let calibration = |cause| ScanError::Calibration { path: path.clone(), cause };
                let id = calibrations.resolve_camera(scan.camera_id.as_deref(), &context).map_err(calibration)?;
                let modulation = match (&scan.modulation_hz, options.multipath_correction) {
                    (_, false) => None,
                    (Some(frequencies), true) if MultipathCorrection::valid_frequencies(frequencies) => Some(frequencies.clone()),
                    (Some(frequencies), true) => {
                        let mhz: Vec<f64> = frequencies.iter().map(|f| f / 1e6).collect();
                        return Err(ScanError::Layout {
                            path: path.clone(),
                            message: format!("meta.json's modulation_mhz {mhz:?}: the multipath correction needs one or two positive frequencies"),
                        });
                    }
                    (None, true) => {
                        return Err(ScanError::Layout {
                            path: path.clone(),
                            message: "meta.json has no modulation_mhz: the multipath correction needs the camera's modulation frequencies".into(),
                        });
                    }
                };
                let cached = models.iter().position(|(m, f)| m.camera_id == id && m.intrinsics == scan.intrinsics && *f == modulation);
                let index = match cached {
                    Some(i) => i,
                    None => {
                        let mut model = calibrations.camera_model(&id, scan.intrinsics).map_err(calibration)?;
                        if let Some(frequencies) = &modulation {
                            model = model
                                .with_multipath_correction(MultipathCorrection::new(frequencies.clone()))
                                .map_err(|cause| ScanError::Georef { path: path.clone(), cause })?;
                        }
                        models.push((model, modulation));
                        models.len() - 1
                    }
                };
                let view = scan.georeference(&models[index].0, &options.acquisition)?;
                if view.valid_count() == 0 {
                    tracing::warn!(
                        "scan {}: not a single valid pixel; the view adds nothing to the check",
                        path.display()
                    );
                }
                views.push(view);
            }
        }
    }
    Ok(views)
}

fn load_camera(dir: &Path) -> Result<CameraScan, ScanError> {
    let meta_path = dir.join("meta.json");
    let intrinsics = Intrinsics::from_json_file(&meta_path)?;
    let text = std::fs::read_to_string(&meta_path).map_err(|source| IoError::Read { path: meta_path.clone(), source })?;
    let extras: MetaExtras =
        serde_json::from_str(&text).map_err(|e| IoError::format(&meta_path, e.to_string()))?;
    let pose_path = dir.join("pose.json");
    let pose = if pose_path.exists() {
        let pose = ControllerPose::from_json_file(&pose_path)?;
        pose.base_from_tool0()?;
        Some(pose)
    } else {
        None
    };
    let expected = (intrinsics.width, intrinsics.height);
    let check = |file: &str, size: (usize, usize)| {
        if size == expected {
            Ok(())
        } else {
            Err(ScanError::Size { path: dir.to_owned(), file: file.to_string(), size, expected })
        }
    };
    let scale = extras.depth_scale_m_per_count.unwrap_or(crate::frame::HELIOS_DEPTH_SCALE_M_PER_COUNT);
    let offset = extras.depth_offset_m.unwrap_or(0.0);
    let data = if find_u16(dir, "frame_00_depth_c16").is_some() {
        let mut frames = Vec::new();
        for index in 0.. {
            let Some(depth_path) = find_u16(dir, &format!("frame_{index:02}_depth_c16")) else { break };
            let read = |stem: &str| -> Result<(PathBuf, Image<u16>), ScanError> {
                let path = find_u16(dir, &format!("frame_{index:02}_{stem}")).ok_or_else(|| ScanError::Layout {
                    path: dir.to_owned(),
                    message: format!("frame {index:02} has a depth image but no frame_{index:02}_{stem}.npy or .png"),
                })?;
                let image = read_u16(&path)?;
                Ok((path, image))
            };
            let depth = read_u16(&depth_path)?;
            let (_, intensity) = read("intensity")?;
            let (_, confidence) = read("confidence")?;
            check(&file_name(&depth_path), (depth.width, depth.height))?;
            let frame = RawFrame::new(depth, intensity, confidence, scale, offset)
                .map_err(|cause| ScanError::Frame { path: dir.to_owned(), index, cause })?;
            frames.push(frame);
        }
        ScanData::Frames(frames)
    } else if dir.join("depth.npy").is_file() {
        let depth = io::npy::read_image::<f32>(&dir.join("depth.npy"))?;
        check("depth.npy", (depth.width, depth.height))?;
        let intensity = read_optional_f32(dir, "intensity.npy")?;
        if let Some(i) = &intensity {
            check("intensity.npy", (i.width, i.height))?;
            // NaN marks a pixel without intensity; anything else is a measured return.
            check_values(&dir.join("intensity.npy"), i, |v| v.is_nan() || (v.is_finite() && v >= 0.0), "an intensity (NaN where there is none) must be a finite number, not negative")?;
        }
        let mut frame = AveragedFrame::from_depth(depth, DEFAULT_DEPTH_SIGMA_M, intensity);
        if let Some(sigma) = read_optional_f32(dir, "depth_sigma.npy")? {
            check("depth_sigma.npy", (sigma.width, sigma.height))?;
            // Only where the depth is valid: the fusion weighs each observation by it.
            let valid = Image { width: sigma.width, height: sigma.height, data: sigma.data.iter().zip(&frame.depth_m.data).map(|(&s, z)| if z.is_finite() { s } else { 1.0 }).collect() };
            check_values(&dir.join("depth_sigma.npy"), &valid, |v| v.is_finite() && v > 0.0, "the depth uncertainty of a valid depth pixel must be a positive finite number of metres")?;
            frame.depth_sigma_m = sigma;
        }
        ScanData::Averaged(Box::new(frame))
    } else if dir.join("depth.png").is_file() {
        let counts = io::png16::read_u16(&dir.join("depth.png"))?;
        check("depth.png", (counts.width, counts.height))?;
        let depth = counts.map(|&c| if c == 0 { f32::NAN } else { (f64::from(c) * scale + offset) as f32 });
        let intensity = if dir.join("intensity.png").is_file() {
            let i = io::png16::read_u16(&dir.join("intensity.png"))?;
            check("intensity.png", (i.width, i.height))?;
            Some(i.map(|&v| f32::from(v)))
        } else {
            None
        };
        ScanData::Averaged(Box::new(AveragedFrame::from_depth(depth, DEFAULT_DEPTH_SIGMA_M, intensity)))
    } else if dir.join("cloud.ply").is_file() {
        let path = dir.join("cloud.ply");
        let cloud = io::ply::read(&path)?;
        let Some((w, h)) = cloud.organized else {
            return Err(ScanError::Layout { path: path.clone(), message: "cloud.ply in a scan directory must be organized (obj_info num_cols/num_rows)".into() });
        };
        check("cloud.ply", (w, h))?;
        let depth = Image { width: w, height: h, data: cloud.points.iter().map(|p| p.z as f32).collect() };
        let intensity = cloud.scalar("intensity").map(|v| Image { width: w, height: h, data: v.to_vec() });
        ScanData::Averaged(Box::new(AveragedFrame::from_depth(depth, DEFAULT_DEPTH_SIGMA_M, intensity)))
    } else {
        return Err(ScanError::Layout {
            path: dir.to_owned(),
            message: "no depth data (expected frame_00_depth_c16.npy|png, depth.npy, depth.png or cloud.ply)".into(),
        });
    };
    Ok(CameraScan {
        path: dir.to_owned(),
        camera_id: extras.camera_id,
        intrinsics,
        pose,
        conditions: ViewConditions { temperature_c: extras.temperature_c, exposure_us: extras.exposure_us },
        modulation_hz: extras.modulation_mhz.map(|f| f.iter().map(|mhz| mhz * 1e6).collect()),
        data,
    })
}

fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

fn find_u16(dir: &Path, stem: &str) -> Option<PathBuf> {
    ["npy", "png"].iter().map(|e| dir.join(format!("{stem}.{e}"))).find(|p| p.is_file())
}

fn read_u16(path: &Path) -> Result<Image<u16>, IoError> {
    if path.extension().is_some_and(|e| e == "npy") { io::npy::read_image::<u16>(path) } else { io::png16::read_u16(path) }
}

/// An error naming `path` and the first pixel of `image` that `valid` refuses.
fn check_values(path: &Path, image: &Image<f32>, valid: impl Fn(f32) -> bool, rule: &str) -> Result<(), ScanError> {
    match image.data.iter().position(|&v| !valid(v)) {
        None => Ok(()),
        Some(i) => Err(ScanError::Layout {
            path: path.to_owned(),
            message: format!("pixel (x {}, y {}) is {}: {rule}", i % image.width.max(1), i / image.width.max(1), image.data[i]),
        }),
    }
}

fn read_optional_f32(dir: &Path, name: &str) -> Result<Option<Image<f32>>, IoError> {
    let path = dir.join(name);
    if path.is_file() { io::npy::read_image::<f32>(&path).map(Some) } else { Ok(None) }
}

fn load_cloud(path: &Path) -> Result<GeoView, ScanError> {
    let cloud = io::ply::read(path)?;
    if cloud.points.is_empty() {
        return Err(ScanError::Layout { path: path.to_owned(), message: "the cloud has no points".into() });
    }
    let n = cloud.points.len();
    let nan = vec![f32::NAN; n];
    Ok(GeoView {
        camera_id: file_name(path),
        camera: None,
        organized: cloud.organized,
        points_base: cloud.points.iter().map(|p| p.cast::<f32>()).collect(),
        range_m: nan.clone(),
        sigma_m: vec![DEFAULT_DEPTH_SIGMA_M; n],
        cos_incidence: nan.clone(),
        intensity: cloud.scalar("intensity").map_or(nan, <[f32]>::to_vec),
        reflectance: cloud.scalar("reflectance").map(<[f32]>::to_vec),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::BrownConrady;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    #[test]
    fn an_averaged_scan_written_reads_back_as_it_was() {
        let intrinsics = Intrinsics { width: 4, height: 3, fx: 500.0, fy: 501.0, cx: 1.5, cy: 1.0, distortion: BrownConrady { k1: 0.01, ..BrownConrady::default() } };
        let depth = Image { width: 4, height: 3, data: vec![0.4, 0.41, f32::NAN, 0.42, 0.43, 0.44, 0.45, 0.46, 0.47, 0.48, 0.49, 0.5] };
        let mut frame = AveragedFrame::from_depth(depth.clone(), 1e-4, Some(depth.map(|z| 1000.0 * z)));
        frame.depth_sigma_m.data[1] = 2e-4;
        let pose = ControllerPose::from_isometry(&Isometry3::from_parts(Translation3::new(1.2, -0.1, 0.9), UnitQuaternion::from_euler_angles(3.1, 0.1, -0.4)));
        let conditions = ViewConditions { temperature_c: Some(31.5), exposure_us: Some(250.0) };
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("scan");
        write_averaged(&path, &ViewMeta { camera_id: "cam2", intrinsics: &intrinsics, pose: &pose, conditions, modulation_hz: &[120e6, 90e6] }, &frame).expect("writes");
        let Scan::Camera(scan) = Scan::load(&path).expect("reads") else { panic!("a camera scan") };
        assert_eq!((scan.camera_id.as_deref(), scan.intrinsics, scan.pose), (Some("cam2"), intrinsics, Some(pose)));
        assert_eq!((scan.conditions.temperature_c, scan.conditions.exposure_us), (Some(31.5), Some(250.0)));
        assert_eq!(scan.modulation_hz, Some(vec![120e6, 90e6]));
        let ScanData::Averaged(back) = &scan.data else { panic!("an averaged scan") };
        let bits = |i: &Image<f32>| i.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.depth_m), bits(&frame.depth_m));
        assert_eq!(bits(&back.intensity), bits(&frame.intensity));
        assert_eq!(bits(&back.depth_sigma_m), bits(&frame.depth_sigma_m));
        // A negative intensity, or no uncertainty where the depth is valid, is refused
        // naming the file and the pixel; NaN marks a pixel without either.
        for (name, value, message) in [("intensity.npy", -2.0, "pixel (x 1, y 0) is -2"), ("depth_sigma.npy", f32::NAN, "pixel (x 1, y 0) is NaN")] {
            let mut image: Image<f32> = io::npy::read_image(&path.join(name)).expect("reads");
            image.data[1] = value;
            io::npy::write_image(&path.join(name), &image).expect("writes");
            let err = Scan::load(&path).expect_err(name).to_string();
            assert!(err.contains(name) && err.contains(message), "{err}");
            image.data[1] = 1e-4;
            io::npy::write_image(&path.join(name), &image).expect("writes");
        }
        let mut sigma: Image<f32> = io::npy::read_image(&path.join("depth_sigma.npy")).expect("reads");
        sigma.data[2] = f32::NAN;
        io::npy::write_image(&path.join("depth_sigma.npy"), &sigma).expect("writes");
        assert!(Scan::load(&path).is_ok(), "NaN uncertainty where the depth is invalid");
    }

    #[test]
    fn raw_frames_written_read_back_as_they_were_and_average_as_on_arrival() {
        let (w, h) = (8, 6);
        let intrinsics = Intrinsics { width: w, height: h, fx: 500.0, fy: 500.0, cx: 3.5, cy: 2.5, distortion: BrownConrady::default() };
        let frames: Vec<RawFrame> = (0..3u16)
            .map(|k| {
                let image = |base: u16| Image::new(w, h, (0..(w * h) as u16).map(|i| base + i + k).collect()).expect("size");
                RawFrame::new(image(1600), image(300), image(900), 0.25e-3, 0.001).expect("a frame")
            })
            .collect();
        let pose = ControllerPose::from_isometry(&Isometry3::translation(1.0, 0.0, 0.9));
        let conditions = ViewConditions { temperature_c: Some(35.0), exposure_us: Some(1000.0) };
        let view = ViewMeta { camera_id: "cam1", intrinsics: &intrinsics, pose: &pose, conditions, modulation_hz: &[120e6] };
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("view");
        write_frames(&path, &view, &frames).expect("writes");
        let Scan::Camera(scan) = Scan::load(&path).expect("reads") else { panic!("a camera scan") };
        let ScanData::Frames(back) = &scan.data else { panic!("raw frames") };
        assert_eq!(back.len(), 3);
        for (a, b) in back.iter().zip(&frames) {
            assert_eq!((&a.depth_c16, &a.intensity, &a.confidence), (&b.depth_c16, &b.intensity, &b.confidence));
            assert_eq!((a.depth_scale_m_per_count, a.depth_offset_m), (0.25e-3, 0.001));
        }
        assert_eq!((scan.camera_id.as_deref(), scan.modulation_hz.as_deref()), (Some("cam1"), Some(&[120e6][..])));
        let config = AcquisitionConfig::default();
        let on_arrival = crate::acquisition::acquire(&frames, &intrinsics, &config).expect("averages");
        let from_files = scan.averaged(&config).expect("averages");
        let bits = |i: &Image<f32>| i.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&from_files.depth_m), bits(&on_arrival.depth_m));
        assert_eq!(bits(&from_files.depth_sigma_m), bits(&on_arrival.depth_sigma_m));
        // Frames of another depth scale cannot share one meta.json; no frames, no scan.
        let mut mixed = frames.clone();
        mixed[2].depth_scale_m_per_count = 0.5e-3;
        let err = write_frames(&dir.path().join("mixed"), &view, &mixed).expect_err("mixed scales").to_string();
        assert!(err.contains("frame 02 has another depth scale"), "{err}");
        assert!(write_frames(&dir.path().join("none"), &view, &[]).is_err());
        assert!(!dir.path().join("mixed").exists() && !dir.path().join("none").exists());
    }

    #[test]
    fn raw_frames_without_a_valid_pixel_are_a_view_without_points() {
        // A camera that saw nothing from this pose: every sample below the confidence
        // threshold. The averaging alone refuses it; as a view of the part it adds nothing,
        // as the closed loop keeps it (`acquisition::acquire_view`).
        let (w, h) = (8, 6);
        let intrinsics = Intrinsics { width: w, height: h, fx: 500.0, fy: 500.0, cx: 3.5, cy: 2.5, distortion: BrownConrady::default() };
        let image = |v: u16| Image::new(w, h, vec![v; w * h]).expect("size");
        let frames: Vec<RawFrame> = (0..3).map(|_| RawFrame::new(image(1600), image(300), image(0), 0.25e-3, 0.0).expect("a frame")).collect();
        let pose = ControllerPose::from_isometry(&Isometry3::translation(1.0, 0.0, 0.9));
        let conditions = ViewConditions { temperature_c: None, exposure_us: None };
        let view = ViewMeta { camera_id: "cam0", intrinsics: &intrinsics, pose: &pose, conditions, modulation_hz: &[] };
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("view");
        write_frames(&path, &view, &frames).expect("writes");
        let Scan::Camera(scan) = Scan::load(&path).expect("reads") else { panic!("a camera scan") };
        let config = AcquisitionConfig::default();
        let err = scan.averaged(&config).expect_err("nothing to average").to_string();
        assert!(err.contains("all 48 pixels are invalid"), "{err}");
        let camera = CameraModel::new("cam0", intrinsics, Isometry3::identity()).expect("a camera");
        let geo = scan.georeference(&camera, &config).expect("an empty view");
        assert_eq!(geo.valid_count(), 0);
        assert_eq!(geo.organized, Some((w, h)));
        // Frames whose samples are all valid give a view of every pixel.
        let seen: Vec<RawFrame> = (0..3).map(|_| RawFrame::new(image(1600), image(300), image(900), 0.25e-3, 0.0).expect("a frame")).collect();
        let geo = georef::georeference_frames(&camera, &seen, &Isometry3::identity(), &conditions, &config).expect("a view");
        assert_eq!(geo.valid_count(), w * h);
    }
}
