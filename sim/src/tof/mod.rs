//! The time-of-flight depth camera: a LUCID Helios2-class continuous-wave ToF camera
//! (Sony IMX556, 640 x 480) that renders what the cell's cameras deliver.
//!
//! * [`camera`]: modes, exposures, the Brown–Conrady lens, reported vs true intrinsics, the
//!   driver's nodes, and [`Camera`], one unit built from a [`CameraConfig`] and a seed.
//! * [`scene`] and [`raycast`]: what rays hit — the process model's
//!   [`SurfaceGrid`](crate::surface::SurfaceGrid) (two-level DDA over its heightfield) and
//!   primitives (rectangles, boxes, spheres, capsules, triangle meshes), each with albedo and
//!   water film.
//! * [`radiometry`]: Lambertian and wet specular returns, ambient light, saturation, the
//!   enclosure window, and the calibrated signal scale.
//! * [`noise`]: Büttgen et al. 2005 shot noise applied to each frame's phasor.
//! * [`systematic`]: wiggling, fixed pattern, amplitude-dependent range error, thermal drift
//!   and the sensor temperature state.
//! * [`multipath`]: one-bounce indirect light from virtual point lights.
//! * [`acquisition`]: [`Camera::acquire`] renders `N` frames ([`Frame`]: C16 depth, intensity,
//!   confidence) plus [`GroundTruth`], and [`CameraMeta`] for `meta.json`.
//! * [`rig`]: several cameras on the flange with seeded mount errors.
//! * [`calibration_scenes`]: lab targets and the captures a GFS calibrates from.
//! * [`scene_file`]: the TOML scene description behind `spraycell render`.

pub mod acquisition;
pub mod calibration_scenes;
pub mod camera;
mod demodulation;
mod error;
pub mod multipath;
pub mod noise;
pub mod radiometry;
mod raster;
pub mod raycast;
pub mod rig;
pub mod scene;
pub mod scene_file;
pub mod systematic;

pub use acquisition::{Acquisition, CameraMeta, Frame, GroundTruth, PoseMeta};
pub use calibration_scenes::{HandEyeCapture, HandEyeViewPlan, PlaneCapture, SphereTarget};
pub use camera::{
    BrownConrady, Camera, CameraConfig, DriverSettings, Exposure, Intrinsics, LensError, OperatingMode,
};
pub use error::TofError;
pub use multipath::MultipathConfig;
pub use radiometry::{EnclosureWindow, Radiometry, WaterFilm};
pub use raycast::{HeightfieldIndex, Ray};
pub use rig::{MountError, Rig, RigCamera};
pub use scene::{Hit, Material, Scene, SceneObject, Shape, TriangleMesh};
pub use scene_file::{SceneDescription, SceneFile};
pub use systematic::{SystematicErrors, ThermalModel, ThermalState};
