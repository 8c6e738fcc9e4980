//! Georeferencing: every valid pixel of an averaged frame becomes an observation in the
//! robot base frame.
//!
//! `base_from_camera = base_from_tool0 (reported by the controller) * tool0_from_camera
//! (hand–eye)`. The depth is compensated, each pixel is undistorted through the camera's
//! precomputed normalised grid and scaled by its depth along the optical axis, then
//! transformed. Each observation keeps its range (distance from the optical centre), its
//! depth uncertainty, its intensity and reflectance, and the incidence angle against the
//! local surface normal estimated from its neighbours in the image (central differences
//! over `normal_stencil_px`).

use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;
use thiserror::Error;

use crate::acquisition::{self, AcquisitionConfig, AcquisitionError, AveragedFrame};
use crate::camera::{CameraError, Intrinsics, NormalisedGrid};
use crate::cloud::OrganizedCloud;
use crate::depth_compensation::{DepthCompensation, DepthCompensationError};
use crate::features::SurfaceScanBuf;
use crate::frame::RawFrame;
use crate::image::Image;
use crate::multipath::MultipathCorrection;
use crate::reflectance::ReflectanceCalibration;

/// Errors of georeferencing.
#[derive(Debug, Error)]
pub enum GeorefError {
    /// The intrinsics are unusable.
    #[error(transparent)]
    Intrinsics(#[from] CameraError),
    /// The frame does not match the intrinsics.
    #[error("camera {camera_id}: frame is {size:?} (width, height) but the intrinsics are {expected:?}")]
    SizeMismatch {
        /// Camera.
        camera_id: String,
        /// Frame size.
        size: (usize, usize),
        /// Intrinsics size.
        expected: (usize, usize),
    },
    /// The depth compensation belongs to another image size or needs a temperature.
    #[error("camera {camera_id}: {cause}")]
    DepthCompensation {
        /// Camera.
        camera_id: String,
        /// The cause.
        cause: DepthCompensationError,
    },
    /// Averaging the raw frames failed.
    #[error("camera {camera_id}: {cause}")]
    Acquisition {
        /// Camera.
        camera_id: String,
        /// The cause.
        cause: AcquisitionError,
    },
    /// The exposure is not usable for the reflectance calibration.
    #[error("camera {camera_id}: exposure {exposure_us} us is invalid (expected > 0 to compute reflectance)")]
    Exposure {
        /// Camera.
        camera_id: String,
        /// The value.
        exposure_us: f64,
    },
    /// A hand–eye transform is not finite.
    #[error("camera {camera_id}: tool0_from_camera is not a finite rigid transform")]
    HandEye {
        /// Camera.
        camera_id: String,
    },
    /// The multipath correction cannot be set up.
    #[error("camera {camera_id}: multipath correction: {reason}")]
    Multipath {
        /// Camera.
        camera_id: String,
        /// What is missing or invalid.
        reason: String,
    },
    /// The view has no camera pose (a georeferenced PLY cloud), so it cannot be put back
    /// into a camera's image.
    #[error("view of camera {camera_id} has no camera pose (a georeferenced cloud, not a camera view)")]
    NoCamera {
        /// Camera.
        camera_id: String,
    },
    /// The view's points or reflectance are not organized like its camera's image.
    #[error("view of camera {camera_id} has {points} points and {reflectance} reflectance values, not the {expected:?} (width, height) of its image")]
    NotOrganized {
        /// Camera.
        camera_id: String,
        /// Points in the view.
        points: usize,
        /// Reflectance values in the view.
        reflectance: usize,
        /// The camera's image size.
        expected: (usize, usize),
    },
    /// The view has no reflectance: its camera has no reflectance calibration.
    #[error("camera {camera_id} has no reflectance calibration: the surface check needs one")]
    NoReflectance {
        /// Camera.
        camera_id: String,
    },
}

/// Everything the GFS knows about one camera: its id, intrinsics, hand–eye transform and
/// optional depth and reflectance calibrations.
#[derive(Debug, Clone)]
pub struct CameraModel {
    /// Camera identifier (matches the calibration files).
    pub camera_id: String,
    /// Pinhole and distortion.
    pub intrinsics: Intrinsics,
    /// Hand–eye calibration: the camera optical frame in the tool0 frame.
    pub tool0_from_camera: Isometry3<f64>,
    /// Depth error compensation, if calibrated.
    pub depth_compensation: Option<DepthCompensation>,
    /// Intensity-to-reflectance calibration, if calibrated.
    pub reflectance: Option<ReflectanceCalibration>,
    /// Pixel distance for normal estimation (central differences), pixels.
    pub normal_stencil_px: usize,
    /// One-bounce multipath correction from the measured surface, if enabled (it needs
    /// the reflectance calibration).
    pub multipath: Option<MultipathCorrection>,
    grid: NormalisedGrid,
}

impl CameraModel {
    /// A camera model; validates the intrinsics and precomputes the undistortion grid.
    pub fn new(camera_id: &str, intrinsics: Intrinsics, tool0_from_camera: Isometry3<f64>) -> Result<Self, GeorefError> {
        intrinsics.validate(camera_id)?;
        let finite = tool0_from_camera.translation.vector.iter().all(|v| v.is_finite())
            && tool0_from_camera.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(GeorefError::HandEye { camera_id: camera_id.to_string() });
        }
        let grid = intrinsics.normalised_grid();
        Ok(CameraModel {
            camera_id: camera_id.to_string(),
            intrinsics,
            tool0_from_camera,
            depth_compensation: None,
            reflectance: None,
            normal_stencil_px: 2,
            multipath: None,
            grid,
        })
    }

    /// Adds a depth compensation (must match the image size).
    pub fn with_depth_compensation(mut self, compensation: DepthCompensation) -> Result<Self, GeorefError> {
        let expected = (self.intrinsics.width, self.intrinsics.height);
        if (compensation.width, compensation.height) != expected {
            return Err(GeorefError::DepthCompensation {
                camera_id: self.camera_id.clone(),
                cause: DepthCompensationError::SizeMismatch {
                    index: 0,
                    size: (compensation.width, compensation.height),
                    expected,
                },
            });
        }
        self.depth_compensation = Some(compensation);
        Ok(self)
    }

    /// Adds a reflectance calibration.
    #[must_use]
    pub fn with_reflectance(mut self, calibration: ReflectanceCalibration) -> Self {
        self.reflectance = Some(calibration);
        self
    }

    /// Adds the one-bounce multipath correction. The model must already have its
    /// reflectance calibration (the correction weighs each surface patch by its
    /// reflectance), and the frequencies must be one or two positive values.
    pub fn with_multipath_correction(mut self, correction: MultipathCorrection) -> Result<Self, GeorefError> {
        let fail = |reason: String| GeorefError::Multipath { camera_id: self.camera_id.clone(), reason };
        if self.reflectance.is_none() {
            return Err(fail("it needs the camera's reflectance calibration".to_owned()));
        }
        let f = &correction.modulation_hz;
        if !MultipathCorrection::valid_frequencies(f) {
            return Err(fail(format!("modulation frequencies {f:?} Hz: expected one or two positive values")));
        }
        self.multipath = Some(correction);
        Ok(self)
    }
}

/// Conditions of one acquisition that the calibrations need.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ViewConditions {
    /// Sensor temperature, degC (needed by a depth compensation with a temperature term).
    pub temperature_c: Option<f64>,
    /// Exposure time, microseconds (needed by the reflectance calibration).
    pub exposure_us: Option<f64>,
}

/// The camera of a view as the GFS knows it: its optical frame in the base frame (the
/// controller's reported pose times the hand–eye calibration) and its intrinsics.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewCamera {
    /// The camera optical frame in the base frame.
    pub base_from_camera: Isometry3<f64>,
    /// Pinhole and distortion of the image the view was taken with.
    pub intrinsics: Intrinsics,
}

/// One georeferenced view: per-pixel observations in the robot base frame.
///
/// All vectors are row-major over the image (or in file order for clouds read from PLY);
/// invalid entries are NaN.
#[derive(Debug, Clone)]
pub struct GeoView {
    /// Camera that took it.
    pub camera_id: String,
    /// The camera's pose and intrinsics, when known (`None` for plain PLY clouds).
    pub camera: Option<ViewCamera>,
    /// Image size, when the view is organized.
    pub organized: Option<(usize, usize)>,
    /// Points in the base frame, metres.
    pub points_base: Vec<Point3<f32>>,
    /// Range from the optical centre, metres.
    pub range_m: Vec<f32>,
    /// Depth uncertainty (standard error along the optical axis), metres.
    pub sigma_m: Vec<f32>,
    /// Cosine of the incidence angle against the measured local normal (the cosine, not
    /// the angle, because every consumer needs the cosine).
    pub cos_incidence: Vec<f32>,
    /// Averaged intensity.
    pub intensity: Vec<f32>,
    /// Reflectance, when the camera has a reflectance calibration.
    pub reflectance: Option<Vec<f32>>,
}

impl GeoView {
    /// Number of valid observations.
    pub fn valid_count(&self) -> usize {
        self.points_base.iter().filter(|p| p.x.is_finite()).count()
    }

    /// Optical centre in the base frame, when the camera is known.
    pub fn camera_origin_base(&self) -> Option<Point3<f64>> {
        self.camera.as_ref().map(|c| Point3::from(c.base_from_camera.translation.vector))
    }

    /// The view as the surface check reads it: its points back in the camera's optical
    /// frame (so that the depth corrections applied while georeferencing stay applied),
    /// its reflectance image and its camera. An error for a view without a camera or
    /// without reflectance.
    pub fn surface_scan(&self) -> Result<SurfaceScanBuf, GeorefError> {
        let camera = self.camera.as_ref().ok_or_else(|| GeorefError::NoCamera { camera_id: self.camera_id.clone() })?;
        let reflectance = self.reflectance.as_ref().ok_or_else(|| GeorefError::NoReflectance { camera_id: self.camera_id.clone() })?;
        let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
        if self.points_base.len() != w * h || reflectance.len() != w * h {
            return Err(GeorefError::NotOrganized { camera_id: self.camera_id.clone(), points: self.points_base.len(), reflectance: reflectance.len(), expected: (w, h) });
        }
        let camera_from_base = camera.base_from_camera.inverse().cast::<f32>();
        let cloud = OrganizedCloud { width: w, height: h, points: self.points_base.iter().map(|p| camera_from_base * p).collect() };
        Ok(SurfaceScanBuf {
            cloud_in_camera: cloud,
            reflectance: Image { width: w, height: h, data: reflectance.clone() },
            intrinsics: camera.intrinsics,
            world_from_camera: Some(camera.base_from_camera),
        })
    }
}

/// Averages raw frames of one pose ([`acquisition::acquire_view`]: frames without a valid
/// pixel give a view without points) and georeferences the result: the in-process entry
/// point from what a camera driver and the controller deliver.
pub fn georeference_frames(
    camera: &CameraModel,
    frames: &[RawFrame],
    base_from_tool0: &Isometry3<f64>,
    conditions: &ViewConditions,
    acquisition: &AcquisitionConfig,
) -> Result<GeoView, GeorefError> {
    let averaged = acquisition::acquire_view(frames, &camera.intrinsics, acquisition)
        .map_err(|source| GeorefError::Acquisition { camera_id: camera.camera_id.clone(), cause: source })?;
    georeference(camera, &averaged, base_from_tool0, conditions)
}

/// Georeferences an averaged frame taken at the reported `base_from_tool0`.
pub fn georeference(
    camera: &CameraModel,
    frame: &AveragedFrame,
    base_from_tool0: &Isometry3<f64>,
    conditions: &ViewConditions,
) -> Result<GeoView, GeorefError> {
    let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
    let size = (frame.depth_m.width, frame.depth_m.height);
    if size != (w, h) || !frame.intensity.same_size(&frame.depth_m) || !frame.depth_sigma_m.same_size(&frame.depth_m) {
        return Err(GeorefError::SizeMismatch { camera_id: camera.camera_id.clone(), size, expected: (w, h) });
    }
    let mut depth = frame.depth_m.clone();
    if let Some(c) = &camera.depth_compensation {
        c.apply(&mut depth, conditions.temperature_c)
            .map_err(|source| GeorefError::DepthCompensation { camera_id: camera.camera_id.clone(), cause: source })?;
    }
    let mut points_camera: Vec<Vector3<f32>> = depth
        .data
        .par_iter()
        .zip(&camera.grid.coords)
        .map(|(&z, &[x, y])| if z.is_finite() { Vector3::new(x * z, y * z, z) } else { Vector3::repeat(f32::NAN) })
        .collect();
    let base_from_camera = base_from_tool0 * camera.tool0_from_camera;
    let rotation = base_from_camera.rotation.to_rotation_matrix().into_inner().cast::<f32>();
    let translation = base_from_camera.translation.vector.cast::<f32>();
    let stencil = camera.normal_stencil_px.max(1);
    // One pass per pixel: the base-frame point, the range and the measured incidence.
    let per_pixel = |points_camera: &[Vector3<f32>]| -> PerPixel {
        (0..w * h)
            .into_par_iter()
            .map(|i| {
                let p = points_camera[i];
                if !p.x.is_finite() {
                    return (Point3::new(f32::NAN, f32::NAN, f32::NAN), (f32::NAN, f32::NAN));
                }
                let range = p.norm();
                let n = local_normal(points_camera, w, h, stencil, i);
                let cos = (p.dot(&n).abs() / range).min(1.0);
                (Point3::from(rotation * p + translation), (range, cos))
            })
            .unzip()
    };
    let (mut points_base, (mut range_m, mut cos_incidence)) = per_pixel(&points_camera);
    let reflectance = match &camera.reflectance {
        Some(cal) => {
            let exposure_us = conditions.exposure_us.unwrap_or(f64::NAN);
            if !(exposure_us.is_finite() && exposure_us > 0.0) {
                return Err(GeorefError::Exposure { camera_id: camera.camera_id.clone(), exposure_us });
            }
            let image = |data: &Vec<f32>| Image { width: w, height: h, data: data.clone() };
            let incidence: Vec<f32> = cos_incidence.iter().map(|c| c.acos()).collect();
            Some(cal.reflectance_image(&frame.intensity, &image(&range_m), &image(&incidence), exposure_us).data)
        }
        None => None,
    };
    // `with_multipath_correction` ensures the reflectance is there.
    if let (Some(correction), Some(rho)) = (&camera.multipath, &reflectance) {
        // Normals at the scale of the correction's receivers: the light that bounces sees
        // the surface's form, not its pixel-scale texture.
        let normals = local_normals(&points_camera, w, h, correction.receiver_stride_px.max(1));
        let bias = correction.range_bias(&points_camera, &normals, rho, &camera.intrinsics);
        points_camera.par_iter_mut().zip(&bias).for_each(|(p, b)| {
            if b.is_finite() {
                *p *= 1.0 - b / p.norm();
            }
        });
        (points_base, (range_m, cos_incidence)) = per_pixel(&points_camera);
    }
    Ok(GeoView {
        camera_id: camera.camera_id.clone(),
        camera: Some(ViewCamera { base_from_camera, intrinsics: camera.intrinsics }),
        organized: Some((w, h)),
        points_base,
        range_m,
        sigma_m: frame.depth_sigma_m.data.clone(),
        cos_incidence,
        intensity: frame.intensity.data.clone(),
        reflectance,
    })
}

/// Base-frame points, ranges and incidence cosines of every pixel.
type PerPixel = (Vec<Point3<f32>>, (Vec<f32>, Vec<f32>));

/// Unit normals of an organized cloud by central differences `s` pixels apart (falling
/// back to one-sided differences at borders and holes), oriented towards the camera; NaN
/// where no two independent directions are available.
pub fn local_normals(points: &[Vector3<f32>], width: usize, height: usize, s: usize) -> Vec<Vector3<f32>> {
    (0..width * height).into_par_iter().map(|i| local_normal(points, width, height, s, i)).collect()
}

/// The normal of pixel `i` (see [`local_normals`]).
fn local_normal(points: &[Vector3<f32>], width: usize, height: usize, s: usize, i: usize) -> Vector3<f32> {
    let at = |x: isize, y: isize| -> Option<Vector3<f32>> {
        if x < 0 || y < 0 || x >= width as isize || y >= height as isize {
            return None;
        }
        let p = points[y as usize * width + x as usize];
        p.x.is_finite().then_some(p)
    };
    let nan = Vector3::repeat(f32::NAN);
    let (xu, yu) = (i % width, i / width);
    if xu >= s && yu >= s && xu + s < width && yu + s < height {
        // Interior: central differences when all four neighbours are valid.
        let (l, r, u, d) = (points[i - s], points[i + s], points[i - s * width], points[i + s * width]);
        if l.x.is_finite() && r.x.is_finite() && u.x.is_finite() && d.x.is_finite() {
            let n = (r - l).cross(&(d - u));
            let norm = n.norm();
            if norm.is_nan() || norm <= 0.0 {
                return nan;
            }
            let n = n / norm;
            return if n.dot(&points[i]) > 0.0 { -n } else { n };
        }
    }
    let s = s as isize;
    let (x, y) = (xu as isize, yu as isize);
    let Some(p) = at(x, y) else { return nan };
    let diff = |dx: isize, dy: isize| match (at(x + dx, y + dy), at(x - dx, y - dy)) {
        (Some(a), Some(b)) => Some(a - b),
        (Some(a), None) => Some(a - p),
        (None, Some(b)) => Some(p - b),
        (None, None) => None,
    };
    let (Some(du), Some(dv)) = (diff(s, 0), diff(0, s)) else { return nan };
    let n = du.cross(&dv);
    let norm = n.norm();
    if norm.is_nan() || norm <= 0.0 {
        return nan;
    }
    let n = n / norm;
    if n.dot(&p) > 0.0 { -n } else { n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::BrownConrady;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn a_plane_seen_through_a_distorting_lens_lands_in_the_base_frame() {
        let k = Intrinsics {
            width: 64,
            height: 48,
            fx: 55.0,
            fy: 55.0,
            cx: 31.5,
            cy: 23.5,
            distortion: BrownConrady { k1: -0.1, k2: 0.02, p1: 0.001, p2: -0.001, k3: 0.0 },
        };
        // The camera looks straight down from 0.4 m above a table at z = 0.5 m.
        let tool0_from_camera = Isometry3::from_parts(Translation3::new(0.0, 0.05, 0.1), UnitQuaternion::identity());
        let base_from_tool0 = Isometry3::from_parts(
            Translation3::new(1.3, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        let base_from_camera = base_from_tool0 * tool0_from_camera;
        let camera_z = base_from_camera.translation.vector.z;
        let depth = Image::filled(64, 48, (camera_z - 0.5) as f32);
        let frame = AveragedFrame::from_depth(depth, 0.2e-3, None);
        let camera = CameraModel::new("cam0", k, tool0_from_camera).expect("camera");
        let view = georeference(&camera, &frame, &base_from_tool0, &ViewConditions::default()).expect("georef");
        assert_eq!(view.valid_count(), 64 * 48);
        for (p, c) in view.points_base.iter().zip(&view.cos_incidence) {
            let a = c.acos();
            assert!((p.z - 0.5).abs() < 1e-5, "{p:?}");
            // Incidence equals the angle of the ray off the optical axis.
            let ray = (p.coords.cast::<f64>() - base_from_camera.translation.vector).normalize();
            assert!((f64::from(a) - ray.z.abs().acos()).abs() < 1e-3);
        }
        // The centre pixel looks along the optical axis, straight down from the camera.
        let centre = view.points_base[24 * 64 + 32];
        assert!((f64::from(centre.x) - base_from_camera.translation.vector.x).abs() < 0.01);
        let wrong = AveragedFrame::from_depth(Image::filled(32, 48, 0.4), 0.2e-3, None);
        assert!(matches!(
            georeference(&camera, &wrong, &base_from_tool0, &ViewConditions::default()),
            Err(GeorefError::SizeMismatch { .. })
        ));
    }

    #[test]
    fn the_multipath_correction_leaves_a_plane_alone_and_shortens_a_valley() {
        let (w, h) = (128, 96);
        let k = Intrinsics { width: w, height: h, fx: 110.0, fy: 110.0, cx: 63.5, cy: 47.5, distortion: BrownConrady::default() };
        // Reflectance = intensity: a calibration with every coefficient 0.
        let unit = ReflectanceCalibration {
            coefficients: [0.0; 6],
            exposure_exponent: 0.0,
            fitted_range_m: (0.2, 2.0),
            fitted_max_incidence_rad: 1.4,
            rms_log_residual: 0.0,
            samples: 0,
        };
        let camera = CameraModel::new("cam0", k, Isometry3::identity()).expect("camera").with_reflectance(unit);
        let corrected = camera.clone().with_multipath_correction(MultipathCorrection::new(vec![120e6, 90e6])).expect("valid");
        // Without a reflectance calibration, or without usable frequencies: a clear error.
        let bare = CameraModel::new("cam0", k, Isometry3::identity()).expect("camera");
        let err = bare.with_multipath_correction(MultipathCorrection::new(vec![120e6])).expect_err("no reflectance");
        assert!(err.to_string().contains("reflectance calibration"), "{err}");
        let err = camera.clone().with_multipath_correction(MultipathCorrection::new(vec![])).expect_err("no frequency");
        assert!(err.to_string().contains("modulation frequencies"), "{err}");
        let conditions = ViewConditions { temperature_c: None, exposure_us: Some(1000.0) };
        let view = |camera: &CameraModel, depth: Image<f32>| {
            let frame = AveragedFrame::from_depth(depth, 0.2e-3, Some(Image::filled(w, h, 0.5)));
            georeference(camera, &frame, &Isometry3::identity(), &conditions).expect("georef")
        };
        let plane = Image::filled(w, h, 0.4f32);
        assert_eq!(view(&camera, plane.clone()).range_m, view(&corrected, plane).range_m);
        // A V valley 0.1 m deep along the image's y axis, walls at 45 deg, wider than the
        // correction's normal stencil.
        let valley: Vec<f32> = (0..w * h)
            .map(|i| {
                let u = ((i % w) as f64 - k.cx) / k.fx;
                let mut z = 0.4;
                for _ in 0..60 {
                    z = 0.4 + (0.1 - (u * z).abs()).max(0.0);
                }
                z as f32
            })
            .collect();
        let valley = Image::new(w, h, valley).expect("size");
        let (before, after) = (view(&camera, valley.clone()), view(&corrected, valley));
        // The walls of the centre row, either side of the bottom (columns 64 +- 8..20).
        let walls: Vec<usize> = (8..20).flat_map(|d| [h / 2 * w + 64 + d, h / 2 * w + 63 - d]).collect();
        let shortened = walls.iter().filter(|&&i| after.range_m[i] < before.range_m[i] - 1e-5).count();
        assert_eq!(shortened, walls.len(), "the valley's walls read long and are corrected");
        assert!(after.range_m.iter().zip(&before.range_m).all(|(a, b)| a <= b), "the correction only shortens");
    }
}
