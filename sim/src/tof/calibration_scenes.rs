//! Lab scenes and the calibration captures a GFS needs, as a real lab would make them:
//!
//! * targets placed relative to a camera ([`plane_facing`], [`concave_corner`],
//!   [`step_edge`]) and a [`SphereTarget`] with known geometry (one sphere on a post, or four
//!   on a plate);
//! * [`matte_plane_captures`]: a matte plane at a range of distances, tilts and reflectances
//!   (for depth-error compensation and intensity-to-reflectance calibration), with the true
//!   plane in the camera frame;
//! * [`hand_eye_camera_poses`] (spread by a [`HandEyeViewPlan`]) and [`hand_eye_captures`]:
//!   the sphere target seen from many flange poses (for hand–eye calibration: the sphere
//!   centres can be fitted per view).

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;

use super::acquisition::Acquisition;
use super::camera::Camera;
use super::error::{check_in, check_positive};
use super::noise::stream_rng;
use super::rig::{look_at, RigCamera};
use super::scene::{Material, Scene, SceneObject, Shape};
use super::systematic::ThermalState;
use super::TofError;

/// A rectangle facing the camera: its centre on the optical axis at `distance_m`, its normal
/// tilted by `tilt_rad` about the camera's x axis (positive tilt turns the top of the plane
/// away from the camera), `half_size_m` in both directions.
pub fn plane_facing(
    world_from_camera: &Isometry3<f64>,
    distance_m: f64,
    tilt_rad: f64,
    half_size_m: f64,
    material: Material,
) -> Result<SceneObject, TofError> {
    check_positive("distance_m", distance_m)?;
    check_in("tilt_deg", tilt_rad.to_degrees(), -85.0, 85.0)?;
    check_positive("size_m", half_size_m)?;
    let camera_from_local = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, distance_m),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI - tilt_rad),
    );
    Ok(SceneObject {
        shape: Shape::Rectangle {
            world_from_local: world_from_camera * camera_from_local,
            half_extents_m: [half_size_m, half_size_m],
        },
        material,
    })
}

/// A concave corner of two planes whose crease runs along the camera's y axis through the
/// point at `distance_m` on the optical axis; the planes open towards the camera with the
/// angle `opening_rad` between them (π/2 for a right-angle corner), symmetric about the axis.
pub fn concave_corner(
    world_from_camera: &Isometry3<f64>,
    distance_m: f64,
    opening_rad: f64,
    half_size_m: f64,
    material: Material,
) -> Result<[SceneObject; 2], TofError> {
    check_positive("distance_m", distance_m)?;
    check_in("opening_deg", opening_rad.to_degrees(), 30.0, 170.0)?;
    check_positive("size_m", half_size_m)?;
    let crease = Vector3::new(0.0, 0.0, distance_m);
    let half = opening_rad / 2.0;
    let wing = |side: f64| {
        // Direction from the crease along the wing, towards the camera.
        let along = Vector3::new(side * half.sin(), 0.0, -half.cos());
        let y = Vector3::y() * -side;
        let z = along.cross(&y);
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[along, y, z]));
        let centre = crease + along * half_size_m;
        SceneObject {
            shape: Shape::Rectangle {
                world_from_local: world_from_camera * Isometry3::from_parts(Translation3::from(centre), rotation),
                half_extents_m: [half_size_m, half_size_m],
            },
            material,
        }
    };
    Ok([wing(-1.0), wing(1.0)])
}

/// A step edge: a plane at `distance_m` and a box whose front face is `step_m` nearer on
/// the right half of the image (camera x > 0); the edge runs through the optical axis along
/// the camera's y axis turned by `edge_angle_rad` about the optical axis. An edge along a
/// pixel column (angle 0) falls at one sub-pixel position in every row, so whether its
/// pixels mix the two depths depends on where the lens puts it; a few degrees make it
/// cross the pixels at every sub-pixel position.
pub fn step_edge(
    world_from_camera: &Isometry3<f64>,
    distance_m: f64,
    step_m: f64,
    half_size_m: f64,
    edge_angle_rad: f64,
    material: Material,
) -> Result<[SceneObject; 2], TofError> {
    check_positive("distance_m", distance_m)?;
    check_positive("step_m", step_m)?;
    check_positive("size_m", half_size_m)?;
    if step_m >= distance_m {
        return Err(TofError::range("step_m", step_m, format!("(0, distance_m = {distance_m})")));
    }
    check_in("edge_angle_deg", edge_angle_rad.to_degrees(), -45.0, 45.0)?;
    let far = plane_facing(world_from_camera, distance_m, 0.0, half_size_m, material)?;
    let turned = world_from_camera * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), edge_angle_rad);
    let near = SceneObject {
        shape: Shape::Cuboid {
            world_from_local: turned
                * Isometry3::translation(half_size_m / 2.0, 0.0, distance_m - step_m / 2.0),
            half_extents_m: Vector3::new(half_size_m / 2.0, half_size_m, step_m / 2.0),
        },
        material,
    };
    Ok([far, near])
}

/// A hand–eye calibration target: matte spheres of known radius above a dark plate, either
/// resting on it or each on a slender square post.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereTarget {
    /// Sphere centres, world frame.
    pub centres_world_m: Vec<Point3<f64>>,
    /// Sphere radius, metres.
    pub radius_m: f64,
    /// Height of the sphere centres above the plate, metres (`radius_m`: resting on it).
    pub centre_height_m: f64,
    /// Half width of the square post under each sphere, metres (`None`: no posts).
    pub post_half_width_m: Option<f64>,
    /// Material of the spheres.
    pub sphere_material: Material,
    /// World from the plate frame (plate in its local xy plane, z towards the spheres).
    pub world_from_plate: Isometry3<f64>,
    /// Half extents of the plate, metres.
    pub plate_half_extents_m: [f64; 2],
    /// Material of the plate and the posts.
    pub plate_material: Material,
}

impl SphereTarget {
    /// Four spheres of 40 mm radius, matte white (0.8), resting on a 0.4 x 0.3 m dark plate
    /// (0.2) at asymmetric positions (so that a fit cannot confuse them): `(±0.10, 0.08)`,
    /// `(-0.10, -0.08)`, `(0.14, -0.08)` m in the plate frame. Compact, but the spheres light
    /// each other and the plate lights them: the interreflections lengthen the range on the
    /// sides facing a neighbour or the plate and move fitted centres by 1 to 2 mm (see
    /// scenarios/README.md, Calibration), so hand–eye calibration uses [`Self::on_post`].
    pub fn four_on_plate(world_from_plate: Isometry3<f64>) -> Result<Self, TofError> {
        let radius_m = 0.04;
        let centres = [(0.10, 0.08), (-0.10, 0.08), (-0.10, -0.08), (0.14, -0.08)];
        Self::build(world_from_plate, radius_m, radius_m, None, &centres, [0.2, 0.15], 0.2)
    }

    /// One sphere of 40 mm radius, matte white (0.8), its centre 0.2 m above a 0.3 x 0.3 m
    /// matte black plate (0.05, black paint; assumption) on a 10 mm square post of the same
    /// black: the layout of single-sphere targets for 3D-scanner calibration, chosen here
    /// because nothing bright is near the sphere to light it (measured on renders at 0.5 m:
    /// centre bias 0.3 mm sideways and +0.3 mm along the line of sight, against 1.7 mm
    /// and +0.9 mm for [`Self::four_on_plate`]). One centre per view, so the views must
    /// place the sphere at varied image positions and distances ([`HandEyeViewPlan`]).
    pub fn on_post(world_from_plate: Isometry3<f64>) -> Result<Self, TofError> {
        Self::build(world_from_plate, 0.04, 0.2, Some(0.005), &[(0.0, 0.0)], [0.15, 0.15], 0.05)
    }

    fn build(
        world_from_plate: Isometry3<f64>,
        radius_m: f64,
        centre_height_m: f64,
        post_half_width_m: Option<f64>,
        centres_xy_m: &[(f64, f64)],
        plate_half_extents_m: [f64; 2],
        plate_albedo: f32,
    ) -> Result<Self, TofError> {
        Ok(Self {
            centres_world_m: centres_xy_m.iter().map(|&(x, y)| world_from_plate * Point3::new(x, y, centre_height_m)).collect(),
            radius_m,
            centre_height_m,
            post_half_width_m,
            sphere_material: Material::matte(0.8)?,
            world_from_plate,
            plate_half_extents_m,
            plate_material: Material::matte(plate_albedo)?,
        })
    }

    /// The target as scene primitives (spheres first, then the posts and the plate).
    pub fn objects(&self) -> Vec<SceneObject> {
        let spheres = self.centres_world_m.iter().map(|c| SceneObject {
            shape: Shape::Sphere {
                centre_m: *c,
                radius_m: self.radius_m,
            },
            material: self.sphere_material,
        });
        // A post runs from the plate up into the sphere (to its centre, hidden inside it).
        let posts = self.post_half_width_m.into_iter().flat_map(|w| {
            let plate_from_world = self.world_from_plate.inverse();
            self.centres_world_m.iter().map(move |c| {
                let local = plate_from_world * c;
                let half_height = 0.5 * local.z;
                SceneObject {
                    shape: Shape::Cuboid {
                        world_from_local: self.world_from_plate * Translation3::new(local.x, local.y, half_height),
                        half_extents_m: Vector3::new(w, w, half_height),
                    },
                    material: self.plate_material,
                }
            })
        });
        let plate = SceneObject {
            shape: Shape::Rectangle {
                world_from_local: self.world_from_plate,
                half_extents_m: self.plate_half_extents_m,
            },
            material: self.plate_material,
        };
        spheres.chain(posts).chain(std::iter::once(plate)).collect()
    }

    /// Mean of the sphere centres, world frame: where hand–eye views aim.
    pub fn spheres_centroid_world_m(&self) -> Point3<f64> {
        let sum = self.centres_world_m.iter().fold(Vector3::zeros(), |s, c| s + c.coords);
        Point3::from(sum / self.centres_world_m.len().max(1) as f64)
    }
}

/// One capture of the matte-plane sweep, with the true plane `n · p = offset` in the true
/// camera optical frame (`n` the unit normal towards the camera).
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneCapture {
    /// Distance of the plane along the optical axis, metres.
    pub distance_m: f64,
    /// Tilt of the plane about the camera x axis, radians.
    pub tilt_rad: f64,
    /// Reflectance of the plane.
    pub reflectance: f32,
    /// True unit normal in the camera frame.
    pub normal_in_camera: Vector3<f64>,
    /// `n · p` for points on the plane, metres (negative: the camera is on the normal side).
    pub offset_m: f64,
    /// The frames.
    pub acquisition: Acquisition,
}

/// A matte plane (1 m x 1 m, dry) in front of the camera at every combination of
/// `distances_m`, `tilts_rad` and `reflectances`, `frames` frames each. Each capture draws
/// its own noise stream from `seed` and its index.
pub fn matte_plane_captures(
    camera: &Camera,
    distances_m: &[f64],
    tilts_rad: &[f64],
    reflectances: &[f32],
    frames: usize,
    thermal: &ThermalState,
    seed: u64,
) -> Result<Vec<PlaneCapture>, TofError> {
    let world_from_camera = Isometry3::identity();
    let mut captures = Vec::new();
    for &distance_m in distances_m {
        for &tilt_rad in tilts_rad {
            for &reflectance in reflectances {
                let plane = plane_facing(&world_from_camera, distance_m, tilt_rad, 0.5, Material::matte(reflectance)?)?;
                let mut scene = Scene::new();
                scene.push(plane)?;
                let index = captures.len() as u64;
                let acquisition = camera.acquire(&scene, &world_from_camera, frames, thermal, derive(seed, "tof.calibration.plane", index))?;
                let normal_in_camera = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -tilt_rad) * -Vector3::z();
                captures.push(PlaneCapture {
                    distance_m,
                    tilt_rad,
                    reflectance,
                    normal_in_camera,
                    offset_m: normal_in_camera.dot(&Vector3::new(0.0, 0.0, distance_m)),
                    acquisition,
                });
            }
        }
    }
    Ok(captures)
}

/// How the views of a hand–eye calibration are spread: distances, directions and where in
/// the image the target lands. A rotation of the mount is only observable through targets
/// seen at different image positions and distances, so a single sphere needs aim offsets
/// and a range of stand-offs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandEyeViewPlan {
    /// Number of views.
    pub count: usize,
    /// Range of the camera's distance from the aim point, metres (`[min, max]`).
    pub standoff_m: [f64; 2],
    /// Largest angle of a view direction from the plate's normal, radians.
    pub max_tilt_rad: f64,
    /// Largest angle between the optical axis and the direction to the aim point, radians
    /// (0: the aim point is on the optical axis).
    pub max_aim_offset_rad: f64,
}

/// Camera poses for a hand–eye calibration: `plan.count` positions around the target's
/// sphere centroid, at a distance drawn uniformly from `plan.standoff_m` and up to
/// `plan.max_tilt_rad` from the plate's normal, each looking past the centroid by up to
/// `plan.max_aim_offset_rad` (in a random direction) with a random roll of up to ±30°.
/// Returns `world_from_camera`; a robot reaches them with
/// `world_from_tool0 = world_from_camera · tool0_from_camera⁻¹` (nominal mount).
pub fn hand_eye_camera_poses(target: &SphereTarget, plan: &HandEyeViewPlan, seed: u64) -> Result<Vec<Isometry3<f64>>, TofError> {
    let [near, far] = plan.standoff_m;
    check_positive("standoff_m", near)?;
    check_in("standoff_m (far)", far, near, f64::INFINITY)?;
    check_in("max_tilt_deg", plan.max_tilt_rad.to_degrees(), 0.0, 80.0)?;
    check_in("max_aim_offset_deg", plan.max_aim_offset_rad.to_degrees(), 0.0, 30.0)?;
    let mut rng = stream_rng(seed, "tof.calibration.hand_eye_poses", 0, 0);
    let aim = target.spheres_centroid_world_m();
    let plate = target.world_from_plate.rotation;
    (0..plan.count)
        .map(|_| {
            let tilt = plan.max_tilt_rad * rng.random::<f64>().sqrt();
            let azimuth = std::f64::consts::TAU * rng.random::<f64>();
            let roll = (rng.random::<f64>() - 0.5) * 60f64.to_radians();
            let standoff = near + (far - near) * rng.random::<f64>();
            let offset = plan.max_aim_offset_rad * rng.random::<f64>().sqrt();
            let offset_direction = std::f64::consts::TAU * rng.random::<f64>();
            let dir_local = Vector3::new(tilt.sin() * azimuth.cos(), tilt.sin() * azimuth.sin(), tilt.cos());
            let eye = aim + plate * dir_local * standoff;
            let up_local = Vector3::new(-azimuth.sin(), azimuth.cos(), 0.0);
            let looking = look_at(&eye, &aim, &(plate * up_local))?;
            // Turn the optical axis away from the aim point about an axis through the eye.
            let axis = nalgebra::Unit::new_normalize(Vector3::new(offset_direction.cos(), offset_direction.sin(), 0.0));
            let turn = UnitQuaternion::from_axis_angle(&axis, offset);
            Ok(looking * turn * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll))
        })
        .collect()
}

/// One view of the hand–eye target.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeCapture {
    /// The true flange pose.
    pub world_from_tool0_true: Isometry3<f64>,
    /// The true camera pose (`world_from_tool0_true · tool0_from_camera_true`).
    pub world_from_camera_true: Isometry3<f64>,
    /// The frames.
    pub acquisition: Acquisition,
}

/// The sphere target seen by `camera` from each true flange pose (the robots model supplies
/// the poses and their reported values), `frames` frames each.
pub fn hand_eye_captures(
    camera: &RigCamera,
    target: &SphereTarget,
    world_from_tool0_true: &[Isometry3<f64>],
    frames: usize,
    thermal: &ThermalState,
    seed: u64,
) -> Result<Vec<HandEyeCapture>, TofError> {
    let mut scene = Scene::new();
    scene.extend(target.objects())?;
    world_from_tool0_true
        .iter()
        .enumerate()
        .map(|(i, tool0)| {
            let world_from_camera = camera.world_from_camera(tool0);
            let acquisition = camera.camera.acquire(
                &scene,
                &world_from_camera,
                frames,
                thermal,
                derive(seed, "tof.calibration.hand_eye", i as u64),
            )?;
            Ok(HandEyeCapture {
                world_from_tool0_true: *tool0,
                world_from_camera_true: world_from_camera,
                acquisition,
            })
        })
        .collect()
}

fn derive(seed: u64, component: &str, index: u64) -> u64 {
    use rand::Rng;
    stream_rng(seed, component, index, 0).next_u64()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tof::raycast::Ray;

    fn cast(objects: &[SceneObject], dir: Vector3<f64>) -> Option<f64> {
        let mut scene = Scene::new();
        scene.extend(objects.iter().cloned()).expect("valid");
        scene
            .cast(&Ray { origin: Point3::origin(), dir: dir.normalize() }, 10.0)
            .map(|h| h.point_world.z)
    }

    #[test]
    fn lab_targets_sit_where_they_are_asked_to() {
        let pose = Isometry3::identity();
        let m = Material::matte(0.5).expect("material");
        let plane = plane_facing(&pose, 0.4, 20f64.to_radians(), 0.5, m).expect("plane");
        assert!((cast(std::slice::from_ref(&plane), Vector3::z()).expect("hit") - 0.4).abs() < 1e-12);
        // Positive tilt: the upper part (camera -y) is farther.
        let up = cast(&[plane], Vector3::new(0.0, -0.2, 1.0)).expect("hit");
        assert!(up > 0.4);

        let corner = concave_corner(&pose, 0.5, std::f64::consts::FRAC_PI_2, 0.6, m).expect("corner");
        let centre = cast(&corner, Vector3::new(1e-6, 0.0, 1.0)).expect("hit");
        assert!((centre - 0.5).abs() < 1e-5);
        // Off-axis rays meet a wing nearer than the crease.
        let side = cast(&corner, Vector3::new(0.3, 0.0, 1.0)).expect("hit");
        assert!(side < 0.5 && side > 0.3);

        let step = step_edge(&pose, 0.5, 0.05, 0.5, 0.0, m).expect("step");
        assert!((cast(&step, Vector3::new(-0.1, 0.0, 1.0)).expect("hit") - 0.5).abs() < 1e-12);
        assert!((cast(&step, Vector3::new(0.1, 0.0, 1.0)).expect("hit") - 0.45).abs() < 1e-12);
        assert!(step_edge(&pose, 0.5, 0.6, 0.5, 0.0, m).is_err());
        assert!(step_edge(&pose, 0.5, 0.05, 0.5, 50f64.to_radians(), m).is_err(), "edge angle beyond 45 deg");
        // Turned by 30°: the near side is local x > 0, local x = cos 30° x + sin 30° y.
        let turned = step_edge(&pose, 0.5, 0.05, 0.5, 30f64.to_radians(), m).expect("turned step");
        assert!((cast(&turned, Vector3::new(0.05, -0.2, 1.0)).expect("hit") - 0.5).abs() < 1e-12);
        assert!((cast(&turned, Vector3::new(-0.05, 0.2, 1.0)).expect("hit") - 0.45).abs() < 1e-12);
    }

    #[test]
    fn hand_eye_poses_look_at_the_target_from_the_standoff() {
        let target = SphereTarget::on_post(Isometry3::translation(1.3, 0.0, 0.5)).expect("target");
        let aim = target.spheres_centroid_world_m();
        assert!((aim - Point3::new(1.3, 0.0, 0.7)).norm() < 1e-12, "the sphere sits 0.2 m above the plate");
        let plan = HandEyeViewPlan { count: 12, standoff_m: [0.6, 0.6], max_tilt_rad: 35f64.to_radians(), max_aim_offset_rad: 0.0 };
        let poses = hand_eye_camera_poses(&target, &plan, 9).expect("poses");
        assert_eq!(poses.len(), 12);
        for p in &poses {
            let eye = Point3::from(p.translation.vector);
            assert!(((aim - eye).norm() - 0.6).abs() < 1e-9);
            assert!((p.rotation * Vector3::z() - (aim - eye).normalize()).norm() < 1e-9);
            assert!(eye.z > 0.7 + 0.6 * 35f64.to_radians().cos() - 1e-9);
        }
        // With aim offsets and a stand-off range, the sphere lands off the optical axis, at
        // most the offset away, and the distances spread over the range.
        let plan = HandEyeViewPlan { count: 40, standoff_m: [0.35, 0.55], max_tilt_rad: 35f64.to_radians(), max_aim_offset_rad: 15f64.to_radians() };
        let poses = hand_eye_camera_poses(&target, &plan, 9).expect("poses");
        let angles: Vec<f64> = poses.iter().map(|p| (p.inverse() * aim).coords.angle(&Vector3::z())).collect();
        assert!(angles.iter().all(|a| *a <= 15f64.to_radians() + 1e-9));
        assert!(angles.iter().any(|a| *a > 10f64.to_radians()), "some views put the sphere well off-centre");
        let distances: Vec<f64> = poses.iter().map(|p| (p.inverse() * aim).coords.norm()).collect();
        assert!(distances.iter().all(|d| (0.35 - 1e-9..=0.55 + 1e-9).contains(d)));
        assert!(distances.iter().any(|d| *d < 0.4) && distances.iter().any(|d| *d > 0.5));
        assert!(hand_eye_camera_poses(&target, &HandEyeViewPlan { standoff_m: [0.5, 0.4], ..plan }, 9).is_err());
    }
}
