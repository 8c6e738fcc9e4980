//! End-effector tools (the TCP and a collision shape) and the four-camera rig.
//!
//! Every TCP frame has its z axis along the tool's working direction (spray axis, roller and
//! trowel pressing direction), as ARCHITECTURE.md requires; camera frames are optical frames
//! (x right, y down, z forward).
//!
//! The dimensions below are **assumptions** (no tool drawings exist for this cell), sized
//! like common equipment: a shotcrete/GFRC spray nozzle of about 0.25 m on its mount, a
//! GFRC compaction roller of 60 mm diameter and 200 mm width, a 300 mm x 120 mm finishing
//! trowel, both on a 0.22 m stem.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::geometry::{Geometry, Shape};

/// A tool on the flange: its TCP and its collision geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Tool {
    /// Tool name (also the body name in collision reports).
    pub name: String,
    /// TCP pose in tool0; the TCP z axis is the working direction.
    pub tool0_from_tcp: Isometry3<f64>,
    /// Collision geometry, in tool0.
    pub collision: Vec<Geometry>,
}

/// Stem of the roller and the trowel: 25 mm radius, 0.22 m long (assumption).
fn stem() -> Geometry {
    Geometry::new(
        Isometry3::translation(0.0, 0.0, 0.11),
        Shape::Cylinder { radius_m: 0.025, length_m: 0.22 },
    )
}

impl Tool {
    /// A tool with the given TCP and collision geometry.
    #[must_use]
    pub fn new(name: impl Into<String>, tool0_from_tcp: Isometry3<f64>, collision: Vec<Geometry>) -> Self {
        Self { name: name.into(), tool0_from_tcp, collision }
    }

    /// No tool: the TCP is tool0 itself, no geometry.
    #[must_use]
    pub fn bare_flange() -> Self {
        Self::new("flange", Isometry3::identity(), Vec::new())
    }

    /// Spray nozzle: TCP at the nozzle exit 0.25 m out along tool0 z, spraying along z.
    /// Collision: a cylinder of 35 mm radius from the flange to the exit (assumption).
    #[must_use]
    pub fn spray_nozzle() -> Self {
        Self::new(
            "spray_nozzle",
            Isometry3::translation(0.0, 0.0, 0.25),
            vec![Geometry::new(
                Isometry3::translation(0.0, 0.0, 0.125),
                Shape::Cylinder { radius_m: 0.035, length_m: 0.25 },
            )],
        )
    }

    /// Compaction roller: a 60 mm diameter, 200 mm wide roller with its axis along tool0 y,
    /// centred 0.25 m out along tool0 z; TCP at the middle of its contact line (0.28 m), z
    /// pressing into the surface (assumption).
    #[must_use]
    pub fn roller() -> Self {
        let roller_axis_along_y = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2);
        Self::new(
            "roller",
            Isometry3::translation(0.0, 0.0, 0.28),
            vec![
                stem(),
                Geometry::new(
                    Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.25), roller_axis_along_y),
                    Shape::Cylinder { radius_m: 0.03, length_m: 0.2 },
                ),
            ],
        )
    }

    /// Finishing trowel: a 300 mm x 120 mm x 6 mm steel plate whose working face lies 0.25 m
    /// out along tool0 z, its long side along tool0 y, across the raster passes (which run
    /// along TCP x); TCP at the face centre (assumption).
    #[must_use]
    pub fn trowel() -> Self {
        Self::new(
            "trowel",
            Isometry3::translation(0.0, 0.0, 0.25),
            vec![
                stem(),
                Geometry::new(
                    Isometry3::translation(0.0, 0.0, 0.247),
                    Shape::Box { size_m: Vector3::new(0.12, 0.3, 0.006) },
                ),
            ],
        )
    }
}

/// One camera of the rig.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Camera name (`cam0` .. `cam3`).
    pub name: String,
    /// Pose of the camera optical frame (x right, y down, z forward) in tool0.
    pub tool0_from_camera: Isometry3<f64>,
}

/// The four ToF cameras on the end-effector.
///
/// Geometry (**assumption**, no drawing of the source study's end-effector is available):
/// cameras on a ring of radius [`CameraRig::RING_RADIUS_M`] around the tool0 z axis, at
/// [`CameraRig::MOUNT_Z_M`] along it, at azimuths 45°, 135°, 225°, 315° from tool0 x, each
/// tilted inward toward the tool axis by 10°, 15°, 10°, 15° in turn. At the working distance
/// of 0.4 m (DESIGN.md) the optical axes meet the surface within 50 mm of the tool axis, so
/// that all four see the area under the tool (Helios2 field of view 69° x 51°), and every
/// surface point is seen under four different incidence angles, as the two-view scanning of
/// wet concrete needs.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraRig {
    /// The cameras.
    pub cameras: Vec<Camera>,
}

impl CameraRig {
    /// Distance of each camera from the tool0 z axis (m).
    pub const RING_RADIUS_M: f64 = 0.12;
    /// Position of the camera ring along tool0 z (m).
    pub const MOUNT_Z_M: f64 = 0.10;
    /// Inward tilts of cam0..cam3 (degrees).
    pub const TILTS_DEG: [f64; 4] = [10.0, 15.0, 10.0, 15.0];
    /// Azimuths of cam0..cam3 about tool0 z, from tool0 x (degrees).
    pub const AZIMUTHS_DEG: [f64; 4] = [45.0, 135.0, 225.0, 315.0];

    /// Size of each camera's housing (m): x, y across the optical axis, z along it behind the
    /// front face. Assumption: a 60 mm square industrial ToF camera in its IP67 housing
    /// (Helios2 class), 80 mm deep with its connectors.
    pub const HOUSING_SIZE_M: [f64; 3] = [0.06, 0.06, 0.08];

    /// The cameras' housings as collision geometry in tool0: a box per camera behind its
    /// optical frame, whose origin is taken on the housing's front face (LUCID's Helios
    /// manuals put the depth origin's z = 0 at the front of the camera housing).
    #[must_use]
    pub fn collision(&self) -> Vec<Geometry> {
        let [x, y, z] = Self::HOUSING_SIZE_M;
        self.cameras
            .iter()
            .map(|c| Geometry::new(c.tool0_from_camera * Isometry3::translation(0.0, 0.0, -z / 2.0), Shape::Box { size_m: Vector3::new(x, y, z) }))
            .collect()
    }

    /// The default four-camera rig described above.
    #[must_use]
    pub fn four_around_tool() -> Self {
        let cameras = Self::AZIMUTHS_DEG
            .iter()
            .zip(Self::TILTS_DEG)
            .enumerate()
            .map(|(i, (&azimuth_deg, tilt_deg))| Camera {
                name: format!("cam{i}"),
                tool0_from_camera: ring_camera(Self::RING_RADIUS_M, Self::MOUNT_Z_M, azimuth_deg.to_radians(), tilt_deg.to_radians()),
            })
            .collect();
        Self { cameras }
    }
}

/// A camera on a ring around tool0 z, its optical axis tilted inward by `tilt`; its x axis is
/// tangential to the ring.
fn ring_camera(radius_m: f64, mount_z_m: f64, azimuth: f64, tilt: f64) -> Isometry3<f64> {
    let radial = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
    let tangential = Vector3::new(-azimuth.sin(), azimuth.cos(), 0.0);
    let z = tilt.cos() * Vector3::z() - tilt.sin() * radial;
    let x = tangential;
    let y = z.cross(&x);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(radius_m * radial + mount_z_m * Vector3::z()),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}
