//! Per-pixel features of an organized scan: areal, profile and reflectance features at
//! one or several search radii, by the exact or the fast neighbourhood method.
//!
//! The scan is the camera-frame organized cloud (its `z` is the depth that converts a
//! metric radius into pixels), the reflectance image aligned with it, the intrinsics and,
//! when known, `world_from_camera`: normals and verticality are then given in the world
//! frame (z up); without it they are in the camera optical frame. Normals face the camera.
//!
//! Several radii in one call share the work that does not depend on the radius: the
//! moment and reflectance tables (fast) or the kd-tree (exact).
//!
//! Fast method, profile features: the residual pass has to visit the points of a window,
//! so it is evaluated on a grid of nodes `max(1, k/3)` pixels apart (`k` the window
//! half-size at the median depth), with at most 24 × 24 samples per window (a regular
//! stride), and interpolated bilinearly between nodes. Neighbouring windows overlap by
//! more than 80 % at that spacing.

use nalgebra::Isometry3;
use rayon::prelude::*;

use super::areal::{AREAL_COUNT, AREAL_NAMES, ArealFeatures, smallest_eigenvector};
use super::integral::Window;
use super::neighbourhood::{Method, MomentTables, RadiusSearch, WindowMoments, WindowScale, moments_of};
use super::profile::{PROFILE_COUNT, PROFILE_NAMES, FormProfile};
use super::reflectance::{REFLECTANCE_COUNT, REFLECTANCE_NAMES, ReflectanceTables};
use crate::camera::Intrinsics;
use crate::cloud::OrganizedCloud;
use crate::image::Image;

/// Features per pixel and radius.
pub const FEATURE_COUNT: usize = AREAL_COUNT + PROFILE_COUNT + REFLECTANCE_COUNT;

/// Most samples per side of a fast profile window.
const MAX_SAMPLES_PER_SIDE: usize = 24;

/// The names of the per-pixel features, in channel order.
pub fn feature_names() -> Vec<String> {
    AREAL_NAMES
        .iter()
        .chain(PROFILE_NAMES.iter())
        .chain(REFLECTANCE_NAMES.iter())
        .map(|s| s.to_string())
        .collect()
}

/// What the features are computed from.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceScan<'a> {
    /// Organized cloud in the camera optical frame (NaN where invalid).
    pub cloud_in_camera: &'a OrganizedCloud,
    /// Reflectance aligned with the cloud (NaN where invalid).
    pub reflectance: &'a Image<f32>,
    /// Camera intrinsics (the focal length converts radii into pixels).
    pub intrinsics: &'a Intrinsics,
    /// Pose of the camera in the world, if known (normals and verticality in world).
    pub world_from_camera: Option<Isometry3<f64>>,
}

/// An owned [`SurfaceScan`]: what a view becomes for the surface check
/// ([`crate::georef::GeoView::surface_scan`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceScanBuf {
    /// Organized cloud in the camera optical frame (NaN where invalid).
    pub cloud_in_camera: OrganizedCloud,
    /// Reflectance aligned with the cloud (NaN where invalid).
    pub reflectance: Image<f32>,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Pose of the camera in the world, if known.
    pub world_from_camera: Option<Isometry3<f64>>,
}

impl SurfaceScanBuf {
    /// The scan as the features borrow it.
    pub fn as_scan(&self) -> SurfaceScan<'_> {
        SurfaceScan {
            cloud_in_camera: &self.cloud_in_camera,
            reflectance: &self.reflectance,
            intrinsics: &self.intrinsics,
            world_from_camera: self.world_from_camera,
        }
    }
}

/// An `(H, W, K)` feature image, K fastest, NaN where a pixel has no features (invalid
/// depth, or fewer than three neighbours).
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Search radius (m).
    pub radius_m: f64,
    /// Method used.
    pub method: Method,
    /// Channel names, K of them.
    pub names: Vec<String>,
    /// `height × width × K` values.
    pub data: Vec<f32>,
}

impl FeatureImage {
    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.names.len()
    }

    /// The K features of pixel `i` (row-major index).
    pub fn pixel(&self, i: usize) -> &[f32] {
        let k = self.channels();
        &self.data[i * k..(i + 1) * k]
    }

    /// The cosine of the incidence per pixel: of the angle between the pixel's viewing ray
    /// and its neighbourhood's normal (the `nx, ny, nz` channels, in the frame `scan`
    /// says); NaN where the pixel has no features or no point. The neighbourhood's normal,
    /// not the pixel-scale one a [`crate::georef::GeoView`] carries: the features describe
    /// the neighbourhood, and on a textured surface the pixel-scale normal scatters with the
    /// texture (fusion, for its part, uses the design's normal).
    pub fn cos_incidence(&self, scan: &SurfaceScan) -> Result<Image<f32>, FeatureError> {
        let channel = |name: &str| self.names.iter().position(|n| n == name).ok_or(FeatureError::MissingChannel(name.to_string()));
        let normal = [channel("nx")?, channel("ny")?, channel("nz")?];
        let points = &scan.cloud_in_camera.points;
        if points.len() != self.width * self.height {
            return Err(FeatureError::ScanMismatch {
                features: (self.width, self.height),
                cloud: (scan.cloud_in_camera.width, scan.cloud_in_camera.height),
            });
        }
        // Normals into the camera frame, where the viewing ray is the point itself.
        let camera_from_normals = scan.world_from_camera.map_or(nalgebra::UnitQuaternion::identity(), |t| t.rotation.inverse());
        let data = self
            .data
            .par_chunks(self.channels())
            .zip(points.par_iter())
            .map(|(f, p)| {
                let n = camera_from_normals * nalgebra::Vector3::new(f[normal[0]], f[normal[1]], f[normal[2]]).cast::<f64>();
                let ray = nalgebra::Vector3::new(p.x, p.y, p.z).cast::<f64>();
                (n.dot(&ray).abs() / (n.norm() * ray.norm())) as f32
            })
            .collect();
        Ok(Image { width: self.width, height: self.height, data })
    }

    /// Clears (sets to NaN) every pixel whose neighbourhood the camera sees within
    /// `min_incidence_rad` of orthogonal ([`Self::cos_incidence`]). Wet concrete returns
    /// specular glints there, which raise the reflectance statistics of a sound surface as
    /// a defect's texture would (DESIGN.md, "Wet concrete": drop near-orthogonal
    /// observations). Returns how many pixels were cleared.
    pub fn reject_near_orthogonal(&mut self, scan: &SurfaceScan, min_incidence_rad: f64) -> Result<usize, FeatureError> {
        let cos = self.cos_incidence(scan)?;
        let cos_limit = min_incidence_rad.cos() as f32;
        let k = self.channels();
        let mut cleared = 0;
        for (f, &c) in self.data.chunks_mut(k).zip(&cos.data) {
            // NaN (no features or no point) compares false: left alone.
            if c > cos_limit {
                f.fill(f32::NAN);
                cleared += 1;
            }
        }
        Ok(cleared)
    }
}

/// Why features cannot be computed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FeatureError {
    /// Cloud, reflectance and intrinsics disagree in size.
    #[error("cloud is {cloud:?}, reflectance {reflectance:?}, intrinsics {intrinsics:?} pixels (width, height): they must agree")]
    SizeMismatch {
        /// Cloud size.
        cloud: (usize, usize),
        /// Reflectance size.
        reflectance: (usize, usize),
        /// Intrinsics size.
        intrinsics: (usize, usize),
    },
    /// No valid point.
    #[error("the scan has no valid point")]
    NoValidPoints,
    /// A feature image and a scan of different sizes.
    #[error("the feature image is {features:?} pixels (width, height), the scan's cloud {cloud:?}")]
    ScanMismatch {
        /// The feature image's size.
        features: (usize, usize),
        /// The cloud's size.
        cloud: (usize, usize),
    },
    /// A feature image without a channel that an operation needs.
    #[error("the feature image has no channel {0:?}")]
    MissingChannel(String),
    /// A radius is not a positive finite number.
    #[error("search radius {radius_m} m is not a positive finite number")]
    BadRadius {
        /// The radius.
        radius_m: f64,
    },
    /// A radius smaller than one pixel on the surface.
    #[error("search radius {radius_m} m is below the pixel footprint {footprint_m} m at the median depth {depth_m} m")]
    RadiusBelowFootprint {
        /// The radius.
        radius_m: f64,
        /// Size of one pixel on the surface.
        footprint_m: f64,
        /// Median depth.
        depth_m: f64,
    },
    /// A radius whose window is larger than the image.
    #[error("search radius {radius_m} m needs a window of {window_px} pixels at the median depth {depth_m} m, larger than the image's {image_px} pixels")]
    RadiusAboveImage {
        /// The radius.
        radius_m: f64,
        /// Window side.
        window_px: usize,
        /// Smaller image side.
        image_px: usize,
        /// Median depth.
        depth_m: f64,
    },
}

/// Checks sizes and radii; returns the window scale and the median depth.
fn validate(scan: &SurfaceScan, radii_m: &[f64]) -> Result<(WindowScale, f64), FeatureError> {
    let c = scan.cloud_in_camera;
    let k = scan.intrinsics;
    if (c.width, c.height) != (scan.reflectance.width, scan.reflectance.height)
        || (c.width, c.height) != (k.width, k.height)
    {
        return Err(FeatureError::SizeMismatch {
            cloud: (c.width, c.height),
            reflectance: (scan.reflectance.width, scan.reflectance.height),
            intrinsics: (k.width, k.height),
        });
    }
    let mut depths: Vec<f32> = c.points.iter().filter(|p| p.z.is_finite() && p.z > 0.0).map(|p| p.z).collect();
    if depths.is_empty() {
        return Err(FeatureError::NoValidPoints);
    }
    let mid = depths.len() / 2;
    let (_, median, _) = depths.select_nth_unstable_by(mid, f32::total_cmp);
    let depth_m = f64::from(*median);
    let scale = WindowScale { focal_px: (k.fx + k.fy) / 2.0 };
    for &radius_m in radii_m {
        if !(radius_m.is_finite() && radius_m > 0.0) {
            return Err(FeatureError::BadRadius { radius_m });
        }
        let footprint_m = depth_m / scale.focal_px;
        if radius_m < footprint_m {
            return Err(FeatureError::RadiusBelowFootprint { radius_m, footprint_m, depth_m });
        }
        let window_px = 2 * scale.half_size(radius_m, depth_m) + 1;
        let image_px = c.width.min(c.height);
        if window_px > image_px {
            return Err(FeatureError::RadiusAboveImage { radius_m, window_px, image_px, depth_m });
        }
    }
    Ok((scale, depth_m))
}

/// Computes the features of `scan` at every radius in `radii_m` (one [`FeatureImage`]
/// per radius, in order).
pub fn compute_features(scan: &SurfaceScan, radii_m: &[f64], method: Method) -> Result<Vec<FeatureImage>, FeatureError> {
    let (scale, median_depth_m) = validate(scan, radii_m)?;
    let cloud = scan.cloud_in_camera;
    let (width, height) = (cloud.width, cloud.height);
    let points32: Vec<[f32; 3]> = cloud.points.par_iter().map(|p| [p.x, p.y, p.z]).collect();
    let points: Vec<[f64; 3]> = points32.par_iter().map(|p| p.map(f64::from)).collect();
    let max_window = radii_m
        .iter()
        .map(|&r| 2 * scale.half_size(r, median_depth_m) + 1)
        .max()
        .unwrap_or(1);
    let reflectance = ReflectanceTables::new(width, height, &scan.reflectance.data, max_window);
    let rotation = scan.world_from_camera.map(|t| t.rotation);
    let context = Context { width, height, points: &points, scale, rotation, reflectance: &reflectance };
    let mut out = Vec::with_capacity(radii_m.len());
    match method {
        Method::Fast => {
            let moments = MomentTables::new(width, height, &points32);
            for &radius_m in radii_m {
                out.push(context.fast(&moments, radius_m, median_depth_m));
            }
        }
        Method::Exact => {
            let search = RadiusSearch::new(
                points.iter().enumerate().filter(|(_, p)| p[0].is_finite()).map(|(i, p)| (i, *p)),
            );
            for &radius_m in radii_m {
                out.push(context.exact(&search, radius_m));
            }
        }
    }
    Ok(out)
}

/// A neighbourhood plane: unit normal and centroid (camera frame).
type Plane = ([f64; 3], [f64; 3]);

struct Context<'a> {
    width: usize,
    height: usize,
    points: &'a [[f64; 3]],
    scale: WindowScale,
    rotation: Option<nalgebra::UnitQuaternion<f64>>,
    reflectance: &'a ReflectanceTables,
}

impl Context<'_> {
    fn valid(&self, i: usize) -> bool {
        self.points[i][0].is_finite()
    }

    fn window(&self, i: usize, radius_m: f64) -> Window {
        let k = self.scale.half_size(radius_m, self.points[i][2]);
        Window::around(i % self.width, i / self.width, k, self.width, self.height)
    }

    /// Areal features from moments, normal facing the camera; written into `out`.
    /// Returns the plane (camera frame) for the profile pass.
    fn areal(&self, i: usize, moments: &WindowMoments, out: &mut [f32]) -> Option<Plane> {
        let (features, _) = ArealFeatures::from_covariance(&moments.covariance, self.points[i])?;
        let plane = (features.normal, moments.centroid);
        let mut values = features.to_array();
        if let Some(r) = self.rotation {
            let n = r * nalgebra::Vector3::from(features.normal);
            values[8] = 1.0 - n.z.abs();
            values[9] = n.x;
            values[10] = n.y;
            values[11] = n.z;
        }
        for (o, v) in out.iter_mut().zip(values) {
            *o = v as f32;
        }
        Some(plane)
    }

    fn write_reflectance(&self, i: usize, radius_m: f64, out: &mut [f32]) {
        let values = self.reflectance.features(self.window(i, radius_m));
        for (o, v) in out.iter_mut().zip(values) {
            *o = v as f32;
        }
    }

    fn empty(&self, radius_m: f64, method: Method) -> FeatureImage {
        // Filled in parallel: the first touch of 30 MB of fresh pages is a large part of
        // the cost.
        let mut data = Vec::new();
        (0..self.width * self.height * FEATURE_COUNT).into_par_iter().map(|_| f32::NAN).collect_into_vec(&mut data);
        FeatureImage { width: self.width, height: self.height, radius_m, method, names: feature_names(), data }
    }

    /// Profile features of the points of `window` within `radius_m` of `centre` above
    /// `plane`, sampling every `stride`-th pixel in both directions (each with its
    /// right-hand neighbour for the slope).
    fn window_profile(&self, centre: [f64; 3], window: Window, plane: Plane, stride: usize, radius_m: f64) -> [f64; PROFILE_COUNT] {
        let r2 = radius_m * radius_m;
        let inside = |q: [f64; 3]| (q[0] - centre[0]).powi(2) + (q[1] - centre[1]).powi(2) + (q[2] - centre[2]).powi(2) <= r2;
        let mut profile = FormProfile::new(plane.0, plane.1);
        let mut y = window.y0;
        while y < window.y1 {
            // The window's part of the row; each sample is paired with its right-hand
            // neighbour when that is still in the window.
            let row = &self.points[y * self.width + window.x0..y * self.width + window.x1];
            let mut x = 0;
            while x < row.len() {
                let q = row[x];
                if q[0].is_finite() && inside(q) {
                    profile.add_point(q);
                    if let Some(&r) = row.get(x + 1)
                        && r[0].is_finite()
                        && inside(r)
                    {
                        profile.add_pair(q, r);
                    }
                }
                x += stride;
            }
            y += stride;
        }
        profile.features(radius_m)
    }

    /// The fast method's plane of pixel `i` (camera frame) and the window holding its
    /// ball, writing its areal features into `areal_out`; `None` where the pixel has no
    /// features. The plane of the square window gives the normal, the window narrowed by
    /// the surface's tilt gives the features and the plane of the profile pass; the
    /// profile pass visits the window that holds the ball and keeps what is inside it.
    fn fast_plane(&self, moments: &MomentTables, i: usize, radius_m: f64, areal_out: &mut [f32]) -> Option<(Plane, Window)> {
        if !self.valid(i) {
            return None;
        }
        let (x, y) = (i % self.width, i / self.width);
        let depth = self.points[i][2];
        let k = self.scale.half_size_f(radius_m, depth);
        // Only the normal's direction is used here (the tilt factors ignore its sign).
        let normal = moments.blended(x, y, k, k).and_then(|m| smallest_eigenvector(&m.covariance))?;
        let (fx, fy) = WindowScale::tilt_factors(normal);
        let kx = self.scale.half_size_f(radius_m * fx, depth);
        let ky = self.scale.half_size_f(radius_m * fy, depth);
        let m = moments.blended(x, y, kx, ky)?;
        let rho = self.scale.radius_px(radius_m, depth);
        let ball = Window::around_xy(x, y, (rho * fx).ceil() as usize + 1, (rho * fy).ceil() as usize + 1, self.width, self.height);
        self.areal(i, &m, areal_out).map(|plane| (plane, ball))
    }

    fn fast(&self, moments: &MomentTables, radius_m: f64, median_depth_m: f64) -> FeatureImage {
        let mut image = self.empty(radius_m, Method::Fast);
        let (w, h) = (self.width, self.height);
        // Areal and reflectance features per pixel.
        image.data.par_chunks_mut(w * FEATURE_COUNT).enumerate().for_each(|(y, row)| {
            for (x, out) in row.chunks_mut(FEATURE_COUNT).enumerate() {
                let i = y * w + x;
                if self.fast_plane(moments, i, radius_m, &mut out[..AREAL_COUNT]).is_some() {
                    self.write_reflectance(i, radius_m, &mut out[AREAL_COUNT + PROFILE_COUNT..]);
                }
            }
        });
        // Profile features on a node grid (the plane recomputed there), interpolated.
        let k_median = self.scale.half_size(radius_m, median_depth_m);
        let spacing = (k_median / 3).max(1);
        let nodes = |n: usize| -> Vec<usize> {
            let mut v: Vec<usize> = (0..n).step_by(spacing).collect();
            if v.last() != Some(&(n - 1)) {
                v.push(n - 1);
            }
            v
        };
        let (node_x, node_y) = (nodes(w), nodes(h));
        let profile_at = |i: usize| -> Option<[f64; PROFILE_COUNT]> {
            let (plane, window) = self.fast_plane(moments, i, radius_m, &mut [0.0; AREAL_COUNT])?;
            let side = (window.x1 - window.x0).max(window.y1 - window.y0);
            let stride = side.div_ceil(MAX_SAMPLES_PER_SIDE).max(1);
            Some(self.window_profile(self.points[i], window, plane, stride, radius_m))
        };
        let node_values: Vec<Option<[f64; PROFILE_COUNT]>> = node_y
            .par_iter()
            .flat_map_iter(|&y| node_x.iter().map(move |&x| (y, x)).collect::<Vec<_>>())
            .map(|(y, x)| profile_at(y * w + x))
            .collect();
        let locate = |nodes: &[usize], v: usize| -> (usize, f64) {
            let j = (v / spacing).min(nodes.len() - 2);
            let (a, b) = (nodes[j], nodes[j + 1]);
            (j, (v - a) as f64 / (b - a) as f64)
        };
        let nx = node_x.len();
        image.data.par_chunks_mut(w * FEATURE_COUNT).enumerate().for_each(|(y, row)| {
            let (j, ty) = if node_y.len() > 1 { locate(&node_y, y) } else { (0, 0.0) };
            for (x, out) in row.chunks_mut(FEATURE_COUNT).enumerate() {
                // A pixel has features exactly where its areal features were written.
                if !out[0].is_finite() {
                    continue;
                }
                let i = y * w + x;
                let (ii, tx) = if nx > 1 { locate(&node_x, x) } else { (0, 0.0) };
                let mut acc = [0.0; PROFILE_COUNT];
                let mut weight = 0.0;
                for (dy, wy) in [(0, 1.0 - ty), (1, ty)] {
                    for (dx, wx) in [(0, 1.0 - tx), (1, tx)] {
                        let wgt = wy * wx;
                        if wgt <= 0.0 {
                            continue;
                        }
                        let (yy, xx) = ((j + dy).min(node_y.len() - 1), (ii + dx).min(nx - 1));
                        if let Some(v) = node_values[yy * nx + xx].filter(|v| v.iter().all(|f| f.is_finite())) {
                            for (a, b) in acc.iter_mut().zip(v) {
                                *a += wgt * b;
                            }
                            weight += wgt;
                        }
                    }
                }
                let values = if weight > 0.0 {
                    acc.map(|a| a / weight)
                } else {
                    profile_at(i).unwrap_or([f64::NAN; PROFILE_COUNT])
                };
                for (o, v) in out[AREAL_COUNT..AREAL_COUNT + PROFILE_COUNT].iter_mut().zip(values) {
                    *o = v as f32;
                }
            }
        });
        image
    }

    fn exact(&self, search: &RadiusSearch, radius_m: f64) -> FeatureImage {
        let mut image = self.empty(radius_m, Method::Exact);
        let w = self.width;
        let r2 = radius_m * radius_m;
        image.data.par_chunks_mut(w * FEATURE_COUNT).enumerate().for_each_init(Vec::new, |ids, (y, row)| {
            for (x, out) in row.chunks_mut(FEATURE_COUNT).enumerate() {
                let i = y * w + x;
                if !self.valid(i) {
                    continue;
                }
                let p = self.points[i];
                search.within(&p, radius_m, ids);
                let Some(moments) = moments_of(self.points, ids, p) else { continue };
                let Some(plane) = self.areal(i, &moments, &mut out[..AREAL_COUNT]) else { continue };
                let mut profile = FormProfile::new(plane.0, plane.1);
                for &j in ids.iter() {
                    let q = self.points[j];
                    profile.add_point(q);
                    if (j + 1) % w != 0 && self.valid(j + 1) {
                        let r = self.points[j + 1];
                        let d2 = (r[0] - p[0]).powi(2) + (r[1] - p[1]).powi(2) + (r[2] - p[2]).powi(2);
                        if d2 <= r2 {
                            profile.add_pair(q, r);
                        }
                    }
                }
                for (o, v) in out[AREAL_COUNT..AREAL_COUNT + PROFILE_COUNT].iter_mut().zip(profile.features(radius_m)) {
                    *o = v as f32;
                }
                self.write_reflectance(i, radius_m, &mut out[AREAL_COUNT + PROFILE_COUNT..]);
            }
        });
        image
    }
}
