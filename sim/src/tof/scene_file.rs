//! Scene files (TOML): one camera, its pose, one surface provider and extra primitives.
//!
//! ```toml
//! [camera]                      # every key optional
//! mode = "1250mm"               # 1250mm 3000mm 4000mm 5000mm 6000mm 8300mm
//! exposure_us = 1000            # 62.5 250 1000
//! sub_rays = 2                  # per axis
//! hfov_deg = 69.0
//! vfov_deg = 51.0
//! multipath = true
//! enclosure_window = true
//! sensor_temperature_c = 40.0   # default: the calibration temperature
//! ambient_irradiance_w_per_m2 = 0.1
//! confidence_threshold = 1280   # 0 disables it
//! flying_pixel_filter = true
//! flying_pixel_threshold_mm = 20.0
//!
//! [camera.pose]                 # world from camera; default 0.4 m above the origin, looking down
//! position_m = [0.0, 0.0, 0.4]
//! look_at_m = [0.0, 0.0, 0.0]   # or quaternion_wxyz = [w, x, y, z]
//! up = [0.0, 1.0, 0.0]          # world direction towards the top of the image
//!
//! [surface]                     # one provider, chosen by `kind`
//! kind = "plane"                # plane corner step heightfield sphere_target none
//! distance_m = 0.4
//! tilt_deg = 0.0
//! reflectance = 0.4
//! water_film = 0.0
//! checkerboard = { square_m = 0.016, dark_reflectance = 0.1 }   # plane only, optional
//!
//! [[objects]]                   # any number of extra primitives, world frame
//! kind = "sphere"               # sphere box rectangle capsule
//! centre_m = [0.05, 0.0, 0.02]
//! radius_m = 0.02
//! reflectance = 0.8
//! ```
//!
//! `plane`, `corner`, `step` and `sphere_target` are placed relative to the camera (on its
//! optical axis at `distance_m`), `heightfield` and `objects` in the world frame. Unknown keys,
//! kinds, modes and exposures, negative distances and reflectances outside `[0, 1]` are
//! errors that name the key and the valid values.
//!
//! A new surface provider (e.g. the process model's `panel`) is one more variant of
//! [`SurfaceSpec`] with its parameters, built into a [`SurfaceGrid`] in
//! [`SceneFile::build`].

use std::path::Path;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use super::calibration_scenes::{concave_corner, plane_facing, step_edge, SphereTarget};
use super::camera::{CameraConfig, Exposure, Intrinsics, OperatingMode};
use super::error::{check_in, check_positive};
use super::radiometry::EnclosureWindow;
use super::rig::look_at;
use super::scene::{Material, Scene, SceneObject, Shape};
use super::systematic::ThermalState;
use super::TofError;
use crate::surface::SurfaceGrid;

/// A parsed scene file, before validation.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Camera settings.
    #[serde(default)]
    pub camera: CameraSpec,
    /// The surface provider.
    pub surface: SurfaceSpec,
    /// Extra primitives, world frame.
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
}

/// `[camera]`: every key is optional (Helios2 defaults, see [`CameraConfig::default`]).
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Operating mode name.
    pub mode: Option<String>,
    /// Exposure time, µs.
    pub exposure_us: Option<f64>,
    /// Sub-rays per pixel along each axis.
    pub sub_rays: Option<u32>,
    /// Horizontal field of view, degrees.
    pub hfov_deg: Option<f64>,
    /// Vertical field of view, degrees.
    pub vfov_deg: Option<f64>,
    /// Whether multipath is rendered.
    pub multipath: Option<bool>,
    /// Whether the camera sits behind its enclosure window.
    pub enclosure_window: Option<bool>,
    /// Sensor temperature, °C.
    pub sensor_temperature_c: Option<f64>,
    /// Ambient irradiance in the optical band, W/m².
    pub ambient_irradiance_w_per_m2: Option<f64>,
    /// Confidence threshold, counts (0 disables it).
    pub confidence_threshold: Option<u16>,
    /// Whether the flying-pixel filter runs.
    pub flying_pixel_filter: Option<bool>,
    /// Flying-pixel threshold, mm.
    pub flying_pixel_threshold_mm: Option<f64>,
    /// World from camera.
    pub pose: Option<PoseSpec>,
}

/// `[camera.pose]`: position plus either a look-at point or a quaternion.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Optical centre, world frame, metres.
    pub position_m: [f64; 3],
    /// Point the optical axis goes through.
    pub look_at_m: Option<[f64; 3]>,
    /// World direction towards the top of the image (with `look_at_m`; default world +y).
    pub up: Option<[f64; 3]>,
    /// Orientation of the optical frame, `[w, x, y, z]`.
    pub quaternion_wxyz: Option<[f64; 4]>,
}

/// `[surface]`: what the camera looks at, chosen by `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SurfaceSpec {
    /// A plane facing the camera at a distance and tilt.
    Plane(PlaneSpec),
    /// A concave corner of two planes.
    Corner(CornerSpec),
    /// A step edge.
    Step(StepSpec),
    /// A heightfield (the process model's [`SurfaceGrid`]) with a procedural relief.
    Heightfield(HeightfieldSpec),
    /// The hand–eye sphere target facing the camera.
    SphereTarget(SphereTargetSpec),
    /// No surface: only `[[objects]]`.
    None,
}

/// `kind = "plane"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSpec {
    /// Distance along the optical axis, metres.
    pub distance_m: f64,
    /// Tilt about the camera x axis, degrees (positive: top farther).
    #[serde(default)]
    pub tilt_deg: f64,
    /// Edge length of the square plane, metres.
    #[serde(default = "default_size_m")]
    pub size_m: f64,
    /// Diffuse reflectance.
    pub reflectance: f64,
    /// Water film.
    #[serde(default)]
    pub water_film: f64,
    /// A printed checkerboard: `reflectance` is then that of the bright squares.
    #[serde(default)]
    pub checkerboard: Option<CheckerboardSpec>,
}

/// `checkerboard = { ... }` of a plane: squares of `square_m` whose dark ones have
/// `dark_reflectance` (see [`Shape::Checkerboard`]); a square corner lies on the optical
/// axis.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckerboardSpec {
    /// Edge length of a square, metres.
    pub square_m: f64,
    /// Diffuse reflectance of the dark squares.
    pub dark_reflectance: f64,
}

/// `kind = "corner"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CornerSpec {
    /// Distance of the crease along the optical axis, metres.
    pub distance_m: f64,
    /// Angle between the two planes, degrees.
    #[serde(default = "default_opening_deg")]
    pub opening_deg: f64,
    /// Length of each plane from the crease, metres.
    #[serde(default = "default_size_m")]
    pub size_m: f64,
    /// Diffuse reflectance.
    pub reflectance: f64,
    /// Water film.
    #[serde(default)]
    pub water_film: f64,
}

/// `kind = "step"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepSpec {
    /// Distance of the far level along the optical axis, metres.
    pub distance_m: f64,
    /// Height of the step towards the camera, metres.
    pub step_m: f64,
    /// Angle of the edge from the camera's y axis, about the optical axis, degrees (a few
    /// degrees make the edge cross the pixels at every sub-pixel position).
    #[serde(default)]
    pub edge_angle_deg: f64,
    /// Edge length, metres.
    #[serde(default = "default_size_m")]
    pub size_m: f64,
    /// Diffuse reflectance.
    pub reflectance: f64,
    /// Water film.
    #[serde(default)]
    pub water_film: f64,
}

/// `kind = "heightfield"`: a grid in the world frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightfieldSpec {
    /// World position of cell (0, 0) at height 0.
    pub origin_m: [f64; 3],
    /// Cell size, metres.
    pub cell_m: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Diffuse reflectance of every cell.
    pub reflectance: f64,
    /// Water film of every cell.
    #[serde(default)]
    pub water_film: f64,
    /// Height pattern.
    pub relief: ReliefSpec,
}

/// Procedural height patterns.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ReliefSpec {
    /// Flat.
    Flat,
    /// `h = a · sin(2π x / λ) · sin(2π y / λ)`: alternating bumps and hollows (concave
    /// valleys for multipath).
    Waves {
        /// Amplitude, metres.
        amplitude_m: f64,
        /// Wavelength, metres.
        wavelength_m: f64,
    },
}

/// `kind = "sphere_target"`: [`SphereTarget::four_on_plate`] with its plate facing the camera.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereTargetSpec {
    /// Distance of the plate along the optical axis, metres.
    pub distance_m: f64,
}

/// `[[objects]]`: a primitive in the world frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ObjectSpec {
    /// A sphere.
    Sphere {
        /// Centre, metres.
        centre_m: [f64; 3],
        /// Radius, metres.
        radius_m: f64,
        /// Diffuse reflectance.
        reflectance: f64,
        /// Water film.
        #[serde(default)]
        water_film: f64,
    },
    /// An axis-aligned box.
    Box {
        /// Centre, metres.
        centre_m: [f64; 3],
        /// Edge lengths, metres.
        size_m: [f64; 3],
        /// Diffuse reflectance.
        reflectance: f64,
        /// Water film.
        #[serde(default)]
        water_film: f64,
    },
    /// A horizontal rectangle (normal world +z).
    Rectangle {
        /// Centre, metres.
        centre_m: [f64; 3],
        /// Edge lengths along x and y, metres.
        size_m: [f64; 2],
        /// Diffuse reflectance.
        reflectance: f64,
        /// Water film.
        #[serde(default)]
        water_film: f64,
    },
    /// A capsule (robot link).
    Capsule {
        /// One end of the axis, metres.
        a_m: [f64; 3],
        /// Other end, metres.
        b_m: [f64; 3],
        /// Radius, metres.
        radius_m: f64,
        /// Diffuse reflectance.
        reflectance: f64,
        /// Water film.
        #[serde(default)]
        water_film: f64,
    },
}

fn default_size_m() -> f64 {
    1.0
}

fn default_opening_deg() -> f64 {
    90.0
}

/// A validated scene: the camera to build, where it is, and what it sees.
#[derive(Debug, Clone)]
pub struct SceneDescription {
    /// The camera's configuration.
    pub camera: CameraConfig,
    /// Sensor temperature.
    pub thermal: ThermalState,
    /// World from camera optical frame (true pose).
    pub world_from_camera: Isometry3<f64>,
    /// The surface grid, if the provider makes one.
    pub grid: Option<SurfaceGrid>,
    /// Primitives: the provider's and the file's `[[objects]]`.
    pub objects: Vec<SceneObject>,
}

impl SceneDescription {
    /// The scene to render (borrows the grid).
    pub fn scene(&self) -> Result<Scene<'_>, TofError> {
        let mut scene = match &self.grid {
            Some(grid) => Scene::with_surface(grid),
            None => Scene::new(),
        };
        scene.extend(self.objects.iter().cloned())?;
        Ok(scene)
    }
}

impl SceneFile {
    /// Reads and parses a scene file; errors name the file.
    pub fn from_path(path: &Path) -> Result<Self, TofError> {
        let text = std::fs::read_to_string(path).map_err(|e| TofError::Io {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::parse(&text, path)
    }

    /// Parses scene TOML; `file` is used in error messages.
    pub fn parse(text: &str, file: &Path) -> Result<Self, TofError> {
        toml::from_str(text).map_err(|e| TofError::Parse {
            file: file.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })
    }

    /// Validates every value and builds the camera configuration, pose, grid and objects.
    pub fn build(&self) -> Result<SceneDescription, TofError> {
        let camera = self.camera.config()?;
        let thermal = match self.camera.sensor_temperature_c {
            Some(t) => {
                check_in("camera.sensor_temperature_c", t, -40.0, 120.0)?;
                ThermalState { sensor_temperature_c: t }
            }
            None => ThermalState::calibrated(&camera.systematic),
        };
        let world_from_camera = match &self.camera.pose {
            Some(p) => p.isometry()?,
            None => look_at(&Point3::new(0.0, 0.0, 0.4), &Point3::origin(), &Vector3::y())?,
        };
        let (grid, mut objects) = self.surface.build(&world_from_camera)?;
        for (i, o) in self.objects.iter().enumerate() {
            objects.push(o.build(&format!("objects[{i}]"))?);
        }
        Ok(SceneDescription {
            camera,
            thermal,
            world_from_camera,
            grid,
            objects,
        })
    }
}

impl CameraSpec {
    /// The camera configuration these keys describe (defaults for the keys left out).
    pub fn config(&self) -> Result<CameraConfig, TofError> {
        let mut c = CameraConfig::default();
        if let Some(m) = &self.mode {
            c.mode = OperatingMode::from_name(m).map_err(|e| rename_key(e, "camera.mode"))?;
        }
        if let Some(e) = self.exposure_us {
            c.exposure = Exposure::from_micros(e).map_err(|e| rename_key(e, "camera.exposure_us"))?;
        }
        if let Some(n) = self.sub_rays {
            if !(1..=8).contains(&n) {
                return Err(TofError::range("camera.sub_rays", f64::from(n), "1 to 8"));
            }
            c.sub_rays_per_axis = n;
        }
        if self.hfov_deg.is_some() || self.vfov_deg.is_some() {
            let h = self.hfov_deg.unwrap_or(69.0);
            let v = self.vfov_deg.unwrap_or(51.0);
            check_in("camera.hfov_deg", h, 1.0, 160.0)?;
            check_in("camera.vfov_deg", v, 1.0, 160.0)?;
            let d = c.reported.distortion;
            c.reported = Intrinsics::from_fov(c.reported.width, c.reported.height, h.to_radians(), v.to_radians(), d)?;
        }
        if let Some(m) = self.multipath {
            c.multipath.enabled = m;
        }
        if let Some(w) = self.enclosure_window {
            c.window = w.then(EnclosureWindow::default);
        }
        if let Some(a) = self.ambient_irradiance_w_per_m2 {
            check_in("camera.ambient_irradiance_w_per_m2", a, 0.0, 1e4)?;
            c.radiometry.ambient_irradiance_w_per_m2 = a;
        }
        if let Some(t) = self.confidence_threshold {
            c.driver.confidence_threshold_enable = t > 0;
            c.driver.confidence_threshold = t;
        }
        if let Some(f) = self.flying_pixel_filter {
            c.driver.flying_pixels_removal_enable = f;
        }
        if let Some(t) = self.flying_pixel_threshold_mm {
            check_in("camera.flying_pixel_threshold_mm", t, 0.25, 1000.0)?;
            c.driver.flying_pixels_distance_threshold_m = t * 1e-3;
        }
        Ok(c)
    }
}

fn rename_key(e: TofError, key: &str) -> TofError {
    match e {
        TofError::UnknownValue { value, valid, .. } => TofError::UnknownValue {
            key: key.into(),
            value,
            valid,
        },
        other => other,
    }
}

impl PoseSpec {
    fn isometry(&self) -> Result<Isometry3<f64>, TofError> {
        for (i, &v) in self.position_m.iter().enumerate() {
            check_in(&format!("camera.pose.position_m[{i}]"), v, -1e3, 1e3)?;
        }
        let eye = Point3::from(self.position_m);
        match (self.look_at_m, self.quaternion_wxyz) {
            (Some(target), None) => {
                let up = Vector3::from(self.up.unwrap_or([0.0, 1.0, 0.0]));
                look_at(&eye, &Point3::from(target), &up)
            }
            (None, Some([w, x, y, z])) => {
                let q = Quaternion::new(w, x, y, z);
                let norm = q.norm();
                if !(norm.is_finite() && (norm - 1.0).abs() < 1e-3) {
                    return Err(TofError::range("camera.pose.quaternion_wxyz", norm, "a unit quaternion (norm 1 ± 0.001)"));
                }
                Ok(Isometry3::from_parts(Translation3::from(eye.coords), UnitQuaternion::from_quaternion(q)))
            }
            _ => Err(TofError::UnknownValue {
                key: "camera.pose".into(),
                value: "both or neither of look_at_m and quaternion_wxyz".into(),
                valid: "exactly one of look_at_m, quaternion_wxyz".into(),
            }),
        }
    }
}

fn material(reflectance: f64, water_film: f64, prefix: &str) -> Result<Material, TofError> {
    check_in(&format!("{prefix}.reflectance"), reflectance, 0.0, 1.0)?;
    check_in(&format!("{prefix}.water_film"), water_film, 0.0, 1.0)?;
    Ok(Material {
        albedo: reflectance as f32,
        water_film: water_film as f32,
    })
}

fn positive(key: &str, v: f64) -> Result<f64, TofError> {
    check_positive(key, v).map(|()| v)
}

impl SurfaceSpec {
    fn build(&self, world_from_camera: &Isometry3<f64>) -> Result<(Option<SurfaceGrid>, Vec<SceneObject>), TofError> {
        Ok(match self {
            Self::Plane(p) => {
                let m = material(p.reflectance, p.water_film, "surface")?;
                let d = positive("surface.distance_m", p.distance_m)?;
                let s = positive("surface.size_m", p.size_m)?;
                check_in("surface.tilt_deg", p.tilt_deg, -85.0, 85.0)?;
                let mut plane = plane_facing(world_from_camera, d, p.tilt_deg.to_radians(), s / 2.0, m)?;
                if let (Some(c), Shape::Rectangle { world_from_local, half_extents_m }) = (p.checkerboard, &plane.shape) {
                    let square_m = positive("surface.checkerboard.square_m", c.square_m)?;
                    check_in("surface.checkerboard.dark_reflectance", c.dark_reflectance, 0.0, 1.0)?;
                    plane.shape = Shape::Checkerboard {
                        world_from_local: *world_from_local,
                        half_extents_m: *half_extents_m,
                        square_m,
                        dark_albedo: c.dark_reflectance as f32,
                    };
                }
                (None, vec![plane])
            }
            Self::Corner(c) => {
                let m = material(c.reflectance, c.water_film, "surface")?;
                let d = positive("surface.distance_m", c.distance_m)?;
                let s = positive("surface.size_m", c.size_m)?;
                check_in("surface.opening_deg", c.opening_deg, 30.0, 170.0)?;
                (None, concave_corner(world_from_camera, d, c.opening_deg.to_radians(), s / 2.0, m)?.to_vec())
            }
            Self::Step(st) => {
                let m = material(st.reflectance, st.water_film, "surface")?;
                let d = positive("surface.distance_m", st.distance_m)?;
                let h = positive("surface.step_m", st.step_m)?;
                let s = positive("surface.size_m", st.size_m)?;
                if h >= d {
                    return Err(TofError::range("surface.step_m", h, format!("(0, distance_m = {d})")));
                }
                (None, step_edge(world_from_camera, d, h, s / 2.0, st.edge_angle_deg.to_radians(), m)?.to_vec())
            }
            Self::Heightfield(hf) => {
                let m = material(hf.reflectance, hf.water_film, "surface")?;
                let cell = positive("surface.cell_m", hf.cell_m)?;
                for (key, n) in [("surface.nx", hf.nx), ("surface.ny", hf.ny)] {
                    if !(2..=20_000).contains(&n) {
                        return Err(TofError::range(key, n as f64, "2 to 20000 cells"));
                    }
                }
                let heights = hf.relief.heights(hf.nx, hf.ny, cell)?;
                let n = hf.nx * hf.ny;
                let grid = SurfaceGrid::new(
                    Vector3::from(hf.origin_m),
                    cell,
                    hf.nx,
                    hf.ny,
                    heights,
                    vec![m.albedo; n],
                    vec![m.water_film; n],
                )?;
                (Some(grid), Vec::new())
            }
            Self::SphereTarget(t) => {
                let d = positive("surface.distance_m", t.distance_m)?;
                // Plate frame: z towards the camera, on the optical axis at `d`.
                let camera_from_plate = Isometry3::from_parts(
                    Translation3::new(0.0, 0.0, d),
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
                );
                (None, SphereTarget::four_on_plate(world_from_camera * camera_from_plate)?.objects())
            }
            Self::None => (None, Vec::new()),
        })
    }
}

impl ReliefSpec {
    fn heights(&self, nx: usize, ny: usize, cell_m: f64) -> Result<Vec<f32>, TofError> {
        Ok(match *self {
            Self::Flat => vec![0.0; nx * ny],
            Self::Waves { amplitude_m, wavelength_m } => {
                check_in("surface.relief.amplitude_m", amplitude_m, 0.0, 1.0)?;
                let k = std::f64::consts::TAU / positive("surface.relief.wavelength_m", wavelength_m)?;
                (0..ny)
                    .flat_map(|iy| {
                        (0..nx).map(move |ix| {
                            (amplitude_m * (k * ix as f64 * cell_m).sin() * (k * iy as f64 * cell_m).sin()) as f32
                        })
                    })
                    .collect()
            }
        })
    }
}

impl ObjectSpec {
    fn build(&self, prefix: &str) -> Result<SceneObject, TofError> {
        let point = |key: &str, p: [f64; 3]| -> Result<Point3<f64>, TofError> {
            for (i, &v) in p.iter().enumerate() {
                check_in(&format!("{prefix}.{key}[{i}]"), v, -1e3, 1e3)?;
            }
            Ok(Point3::from(p))
        };
        let key = |k: &str| format!("{prefix}.{k}");
        Ok(match *self {
            Self::Sphere { centre_m, radius_m, reflectance, water_film } => SceneObject {
                shape: Shape::Sphere {
                    centre_m: point("centre_m", centre_m)?,
                    radius_m: positive(&key("radius_m"), radius_m)?,
                },
                material: material(reflectance, water_film, prefix)?,
            },
            Self::Box { centre_m, size_m, reflectance, water_film } => SceneObject {
                shape: Shape::Cuboid {
                    world_from_local: Isometry3::translation(centre_m[0], centre_m[1], centre_m[2]),
                    half_extents_m: Vector3::new(
                        positive(&key("size_m[0]"), size_m[0])? / 2.0,
                        positive(&key("size_m[1]"), size_m[1])? / 2.0,
                        positive(&key("size_m[2]"), size_m[2])? / 2.0,
                    ),
                },
                material: material(reflectance, water_film, prefix)?,
            },
            Self::Rectangle { centre_m, size_m, reflectance, water_film } => SceneObject {
                shape: Shape::Rectangle {
                    world_from_local: Isometry3::from_parts(
                        Translation3::from(point("centre_m", centre_m)?.coords),
                        UnitQuaternion::identity(),
                    ),
                    half_extents_m: [
                        positive(&key("size_m[0]"), size_m[0])? / 2.0,
                        positive(&key("size_m[1]"), size_m[1])? / 2.0,
                    ],
                },
                material: material(reflectance, water_film, prefix)?,
            },
            Self::Capsule { a_m, b_m, radius_m, reflectance, water_film } => SceneObject {
                shape: Shape::Capsule {
                    a_m: point("a_m", a_m)?,
                    b_m: point("b_m", b_m)?,
                    radius_m: positive(&key("radius_m"), radius_m)?,
                },
                material: material(reflectance, water_film, prefix)?,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SceneDescription, TofError> {
        SceneFile::parse(text, Path::new("test.toml"))?.build()
    }

    #[test]
    fn minimal_plane_scene_builds_with_defaults() {
        let d = parse("[surface]\nkind = \"plane\"\ndistance_m = 0.4\nreflectance = 0.5\n").expect("valid");
        assert_eq!(d.camera.mode, OperatingMode::Mm1250);
        assert_eq!(d.objects.len(), 1);
        assert!((d.world_from_camera.translation.vector.z - 0.4).abs() < 1e-12);
    }

    #[test]
    fn bad_input_names_the_key_and_the_valid_values() {
        let cases = [
            ("[surface]\nkind = \"plane\"\ndistanse_m = 0.4\nreflectance = 0.5\n", "distanse_m"),
            ("[surface]\nkind = \"plan\"\ndistance_m = 0.4\nreflectance = 0.5\n", "plane"),
            ("[surface]\nkind = \"plane\"\ndistance_m = -0.4\nreflectance = 0.5\n", "surface.distance_m"),
            ("[surface]\nkind = \"plane\"\ndistance_m = 0.4\nreflectance = 1.5\n", "surface.reflectance"),
            ("[camera]\nmode = \"1300mm\"\n[surface]\nkind = \"none\"\n", "1250mm, 3000mm"),
            ("[camera]\nexposure_us = 500\n[surface]\nkind = \"none\"\n", "62.5, 250, 1000"),
            ("[camera]\ncolour = 1\n[surface]\nkind = \"none\"\n", "colour"),
            ("[surface]\nkind = \"none\"\n[[objects]]\nkind = \"sphere\"\ncentre_m = [0, 0, 0]\nradius_m = -1\nreflectance = 0.5\n", "objects[0].radius_m"),
        ];
        for (text, needle) in cases {
            let err = parse(text).expect_err(text).to_string();
            assert!(err.contains(needle), "`{err}` does not name `{needle}`");
        }
        let err = parse("[camera]\nmode = \"1300mm\"\n[surface]\nkind = \"none\"\n").expect_err("bad mode").to_string();
        assert!(err.contains("camera.mode"), "{err}");
    }

    #[test]
    fn checkerboard_plane_builds_and_checks_its_keys() {
        let text = "[surface]\nkind = \"plane\"\ndistance_m = 0.25\nsize_m = 0.24\nreflectance = 0.8\n\
                    checkerboard = { square_m = 0.016, dark_reflectance = 0.1 }\n";
        let d = parse(text).expect("valid");
        match &d.objects[0].shape {
            Shape::Checkerboard { square_m, dark_albedo, half_extents_m, .. } => {
                assert_eq!((*square_m, *dark_albedo, *half_extents_m), (0.016, 0.1, [0.12, 0.12]));
            }
            other => panic!("expected a checkerboard, got {other:?}"),
        }
        assert_eq!(d.objects[0].material.albedo, 0.8);
        let bad = text.replace("dark_reflectance = 0.1", "dark_reflectance = 1.1");
        let err = parse(&bad).expect_err("bad reflectance").to_string();
        assert!(err.contains("surface.checkerboard.dark_reflectance"), "{err}");
        let bad = text.replace("square_m = 0.016", "square = 0.016");
        assert!(parse(&bad).expect_err("unknown key").to_string().contains("square"));
    }

    #[test]
    fn heightfield_and_objects_build() {
        let d = parse(
            "[surface]\nkind = \"heightfield\"\norigin_m = [-0.2, -0.2, 0.0]\ncell_m = 0.002\nnx = 201\nny = 201\n\
             reflectance = 0.4\nwater_film = 0.5\nrelief = { kind = \"waves\", amplitude_m = 0.01, wavelength_m = 0.1 }\n\
             [[objects]]\nkind = \"capsule\"\na_m = [0, 0, 0.2]\nb_m = [0.1, 0, 0.2]\nradius_m = 0.02\nreflectance = 0.3\n",
        )
        .expect("valid");
        let grid = d.grid.as_ref().expect("grid");
        assert_eq!((grid.nx, grid.ny), (201, 201));
        assert!(grid.height_m.iter().any(|&h| h > 0.009));
        assert_eq!(d.objects.len(), 1);
        assert!(d.scene().expect("scene").surface().is_some());
    }
}
