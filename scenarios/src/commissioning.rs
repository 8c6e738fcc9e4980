//! Commissioning: what a cell does once before production, here in simulation.
//!
//! - **Depth error compensation** of every camera (`commissioning.depth_compensation`): a
//!   matte plane at known distances and tilts in front of each camera, as a lab does on a
//!   linear rail; each camera unit gets its own model (its own cyclic error and fixed
//!   pattern), [`calibrate_depth`].
//! - **Reflectance calibration** of the cameras from captures of a matte target of known
//!   reflectance at several distances and tilts (the surface check needs reflectance, not raw
//!   intensity), on compensated depth when the cameras have a depth compensation.
//! - **Hand–eye calibration** of every camera (`commissioning.hand_eye`): a sphere target in
//!   the cell, seen from many robot poses; the GFS fits the sphere centres in the depth
//!   images and solves for each camera's mount from the *reported* flange poses,
//!   [`calibrate_hand_eye`]. Without it the GFS knows the mounts from the drawing only.
//! - **Deposition test passes**: short rasters on a flat test mould at several nozzle speeds
//!   and stand-offs, their thickness measured as a lab would with a depth gauge (the
//!   simulator's true thickness at the patch centre), fitted into the relation the GFS uses to
//!   choose the speed and stand-off of a correction (the study determined it experimentally).
//! - **Classifier training** from the skilled professional's manual flat samples, one
//!   classifier per checked step, as in the study.
//!
//! Every calibration capture goes through [`cell_data`] and `gfs::acquisition` exactly as a
//! production frame does: only frames, reported intrinsics and reported poses reach the
//! GFS's fits. The truth (true mounts, true planes) is used only to score the results and, for
//! the plane captures, as the known plane poses a lab rail provides.

use std::path::Path;

use anyhow::{Context, Result, bail};
use gfs::acquisition::AcquisitionConfig;
use gfs::acquisition::AveragedFrame;
use gfs::camera::{Intrinsics, NormalisedGrid};
use gfs::cloud::OrganizedCloud;
use gfs::deposition::{DepositionRelation, TestPass};
use gfs::depth_compensation::{DepthCompensation, DepthFitConfig, DepthFitReport, PlaneCapture, PlaneInCamera};
use gfs::hand_eye::{HandEyeCalibration, PointObservation};
use gfs::sphere::SphereFit;
use gfs::features::{FeatureImage, Method, compute_features};
use gfs::georef::{CameraModel, georeference};
use gfs::image::Image;
use gfs::model_file::SurfaceModel;
use gfs::reflectance::{ReflectanceCalibration, ReflectanceCapture, ReflectanceFitConfig};
use gfs::steps::CheckedStep;
use gfs::training::{LabelledImage, TrainingOptions, TrainingOutcome, train_surface_model};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::manual::ManualSample;
use sim::material::{Layer, MaterialState};
use sim::professional::Step;
use sim::tof::calibration_scenes::{HandEyeViewPlan, SphereTarget, hand_eye_camera_poses, hand_eye_captures, matte_plane_captures};
use sim::tof::{Acquisition, Rig, Scene, ThermalState};
use sim::tool_path::TimedPose;

use crate::cell::Cell;
use crate::inspection::{CellData, cell_data};
use crate::report::{DepthCompensationReport, HandEyeReport};
use crate::scenario::Scenario;

/// Distances and tilts of the reflectance calibration captures (the working range at the
/// scan stand-off, and the incidence angles the rig sees).
const REFLECTANCE_DISTANCES_M: [f64; 3] = [0.3, 0.4, 0.55];
const REFLECTANCE_TILTS_DEG: [f64; 3] = [0.0, 20.0, 40.0];
/// Reflectance of the calibration target (a grey matte card; assumption).
const TARGET_REFLECTANCE: f32 = 0.5;

/// Distances of the depth-compensation plane captures along the optical axis, metres: the
/// working range around the 0.4 m scan stand-off, wider than one period of the cyclic error
/// (about 0.31 m in the 1250 mm mode) so that the fit can find it.
pub const DEPTH_DISTANCES_M: [f64; 7] = [0.26, 0.32, 0.38, 0.44, 0.50, 0.56, 0.62];
/// Tilts of the plane about the camera x axis, degrees (tilted planes spread the measured
/// depths across the image, between the distances).
pub const DEPTH_TILTS_DEG: [f64; 2] = [0.0, 25.0];

/// Distances of the cameras from the sphere in the hand–eye views, metres: around the 0.4 m
/// scan stand-off, within the depth compensation's range (0.26–0.62 m), and wide, because
/// spheres at different depths separate a rotation of the mount from a sideways shift (with
/// 0.35–0.55 m the lens-corrected rotation errors were up to 0.061° instead of 0.041°).
pub const HAND_EYE_STANDOFF_M: [f64; 2] = [0.30, 0.62];
/// Largest angle of a hand–eye view from the plate's normal.
pub const HAND_EYE_MAX_TILT_DEG: f64 = 35.0;
/// Largest angle of the sphere from a hand–eye view's optical axis: the sphere (5 to 7° in
/// radius) stays inside the 51° vertical field of view and spreads over the image.
pub const HAND_EYE_MAX_AIM_OFFSET_DEG: f64 = 15.0;
/// Points within this distance of a fitted sphere's surface are its inliers, metres.
pub const SPHERE_TOLERANCE_M: f64 = 2e-3;
/// Fewest pixels of a sphere blob worth fitting.
pub const SPHERE_MIN_PIXELS: usize = 150;
/// Sphere centres of different views closer than this (base frame, drawing mounts) are the
/// same sphere of the target, metres.
const SPHERE_MATCH_M: f64 = 0.03;

/// Nozzle speeds and stand-offs of the deposition test passes.
const TEST_SPEEDS_M_PER_S: [f64; 3] = [0.15, 0.3, 0.5];
const TEST_STANDOFFS_M: [f64; 3] = [0.25, 0.35, 0.5];
/// Size of a test raster patch, metres.
const TEST_PATCH_M: f64 = 0.3;

/// The reflectance calibration of a rig camera, fitted from simulated captures of a matte
/// target. The cameras of the rig are units of one model: the calibration of the first one
/// serves all (their radiometry is identical; fixed-pattern offsets are depth errors).
///
/// With a depth compensation of that camera, the captures' depth is compensated first (a real
/// cell calibrates depth before reflectance: the reflectance function takes the distance).
pub fn calibrate_reflectance(
    rig: &Rig,
    thermal: &ThermalState,
    frames: usize,
    compensation: Option<&DepthCompensation>,
    seed: u64,
) -> Result<ReflectanceCalibration> {
    let camera = &rig.cameras[0].camera;
    let tilts: Vec<f64> = REFLECTANCE_TILTS_DEG.iter().map(|d| d.to_radians()).collect();
    let captures = sim::tof::calibration_scenes::matte_plane_captures(
        camera,
        &REFLECTANCE_DISTANCES_M,
        &tilts,
        &[TARGET_REFLECTANCE],
        frames,
        thermal,
        seed,
    )
    .context("rendering the reflectance calibration captures")?;
    let mut fit_captures = Vec::with_capacity(captures.len());
    let mut intrinsics = None;
    for capture in &captures {
        let (data, mut averaged) = calibration_frame(&capture.acquisition, "cal", Isometry3::identity(), thermal)?;
        if let Some(c) = compensation {
            c.apply(&mut averaged.depth_m, Some(data.temperature_c)).context("compensating a reflectance capture")?;
        }
        fit_captures.push(ReflectanceCapture {
            depth_m: averaged.depth_m,
            intensity: averaged.intensity,
            exposure_us: data.exposure_us,
            reflectance: f64::from(capture.reflectance),
            mask: None,
        });
        intrinsics = Some(data.intrinsics);
    }
    let intrinsics = intrinsics.context("no calibration capture")?;
    ReflectanceCalibration::fit(&fit_captures, &intrinsics, &ReflectanceFitConfig::default())
        .context("fitting the reflectance calibration")
}

/// One calibration capture as the GFS gets it (through [`cell_data`], frames and reported
/// pose only) and averaged as every production frame is.
fn calibration_frame(
    acquisition: &Acquisition,
    camera_id: &str,
    reported_base_from_tool0: Isometry3<f64>,
    thermal: &ThermalState,
) -> Result<(CellData, AveragedFrame)> {
    let shot = crate::cell::Shot {
        camera: 0,
        acquisition: acquisition.clone(),
        reported_base_from_tool0,
        sensor_temperature_c: thermal.sensor_temperature_c,
    };
    let data = cell_data(shot, camera_id)?;
    let averaged = gfs::acquisition::acquire(&data.frames, &data.intrinsics, &AcquisitionConfig::default())
        .context("averaging a calibration capture")?;
    Ok((data, averaged))
}

/// The depth compensation of one camera and its fit's residuals.
#[derive(Debug, Clone)]
pub struct DepthCalibration {
    /// The fitted model.
    pub compensation: DepthCompensation,
    /// Residuals before and after, per capture.
    pub fit: DepthFitReport,
    /// Its summary for the report.
    pub report: DepthCompensationReport,
}

/// Depth error compensation of every rig camera, as a lab does it: a matte plane (1 m x
/// 1 m, reflectance 0.5) on a rail in front of the camera at known distances and tilts
/// ([`DEPTH_DISTANCES_M`], [`DEPTH_TILTS_DEG`]), `frames` frames each, at the sensor
/// temperature of `thermal`. The rail gives the plane's pose in the camera frame; the GFS
/// fits its error model (distance polynomial, cyclic error, per-pixel offsets) to the
/// averaged depth against it. Each camera unit has its own cyclic phase and fixed pattern,
/// so each gets its own model, in the rig's order.
pub fn calibrate_depth(rig: &Rig, thermal: &ThermalState, frames: usize, seed: u64) -> Result<Vec<DepthCalibration>> {
    let tilts: Vec<f64> = DEPTH_TILTS_DEG.iter().map(|d| d.to_radians()).collect();
    rig.cameras
        .iter()
        .map(|rig_camera| {
            let captures = matte_plane_captures(
                &rig_camera.camera,
                &DEPTH_DISTANCES_M,
                &tilts,
                &[TARGET_REFLECTANCE],
                frames,
                thermal,
                sim::rng::sub_seed(seed, &format!("depth-{}", rig_camera.name)),
            )
            .with_context(|| format!("rendering the depth calibration captures of {}", rig_camera.name))?;
            let mut planes = Vec::with_capacity(captures.len());
            let mut intrinsics = None;
            for capture in &captures {
                let (data, averaged) = calibration_frame(&capture.acquisition, &rig_camera.name, Isometry3::identity(), thermal)?;
                planes.push(PlaneCapture {
                    depth_m: averaged.depth_m,
                    plane: gfs_plane(&capture.normal_in_camera, capture.offset_m),
                    temperature_c: Some(data.temperature_c),
                });
                intrinsics = Some(data.intrinsics);
            }
            let intrinsics = intrinsics.context("no depth calibration capture")?;
            let (compensation, fit) = DepthCompensation::fit(&planes, &intrinsics, &DepthFitConfig::default())
                .with_context(|| format!("fitting the depth compensation of {}", rig_camera.name))?;
            let report = DepthCompensationReport {
                camera: rig_camera.name.clone(),
                captures: planes.len(),
                rms_before_mm: fit.rms_before_m * 1e3,
                rms_after_mm: fit.rms_after_m * 1e3,
                cycle_period_mm: compensation.cycle_period_m * 1e3,
            };
            Ok(DepthCalibration { compensation, fit, report })
        })
        .collect()
}

/// The rail's plane `n · p = offset` (normal towards the camera, offset negative) in the
/// GFS's convention: normal along the viewing direction, positive distance.
pub fn gfs_plane(normal_towards_camera: &Vector3<f64>, offset_m: f64) -> PlaneInCamera {
    let n = -normal_towards_camera.normalize();
    PlaneInCamera { normal: [n.x, n.y, n.z], distance_m: -offset_m }
}

/// The hand–eye calibration of one camera.
#[derive(Debug, Clone)]
pub struct HandEyeOutcome {
    /// The GFS's estimate.
    pub calibration: HandEyeCalibration,
    /// Its score against the true mount.
    pub report: HandEyeReport,
}

/// Hand–eye calibration of every rig camera, as in a real cell: a [`SphereTarget::on_post`]
/// (one matte white sphere on a post over a black plate) stands at the panel centre; for
/// each camera the robot visits `poses` flange poses that put that camera (by its drawing
/// mount) [`HAND_EYE_STANDOFF_M`] from the sphere, up to [`HAND_EYE_MAX_TILT_DEG`] off the
/// plate normal, with the sphere up to [`HAND_EYE_MAX_AIM_OFFSET_DEG`] off the optical axis
/// (poses the arm cannot reach are skipped).
/// The camera images the target from the TRUE flange pose and mount; the GFS gets the frames
/// and the REPORTED flange pose, compensates the depth (when `compensations` has the camera's
/// model), finds and fits the spheres ([`find_spheres`]), matches them across views
/// ([`match_targets`]) and solves `base_from_tool0_i · X · c_ij = s_j` for the mount `X`
/// and the sphere centres `s_j` (`gfs::hand_eye::calibrate_from_points`). The arm's own
/// absolute pose error (about 0.5 mm RMS, pose-dependent) enters through the reported poses
/// and limits the result. The arm goes home afterwards; the production clock does not run.
pub fn calibrate_hand_eye(
    cell: &mut Cell,
    compensations: &[Option<&DepthCompensation>],
    thermal: &ThermalState,
    poses: usize,
    frames: usize,
    seed: u64,
) -> Result<Vec<HandEyeOutcome>> {
    // The target lies where the panel will be (on the empty mould, before production): in
    // reach, and in the working volume whose pose errors production will see.
    let centre = cell.base_from_panel.translation.vector;
    let target = SphereTarget::on_post(Isometry3::translation(centre.x, centre.y, centre.z))
        .context("building the hand-eye sphere target")?;
    let plan = HandEyeViewPlan {
        count: poses,
        standoff_m: HAND_EYE_STANDOFF_M,
        max_tilt_rad: HAND_EYE_MAX_TILT_DEG.to_radians(),
        max_aim_offset_rad: HAND_EYE_MAX_AIM_OFFSET_DEG.to_radians(),
    };
    let mut out = Vec::with_capacity(cell.rig.cameras.len());
    for index in 0..cell.rig.cameras.len() {
        let name = cell.rig.cameras[index].name.clone();
        let nominal = cell.rig.cameras[index].tool0_from_camera_nominal;
        let camera_poses = hand_eye_camera_poses(&target, &plan, sim::rng::sub_seed(seed, &format!("hand-eye-poses-{name}")))
            .context("planning the hand-eye views")?;
        // The robot moves; the controller reports where it thinks tool0 is.
        let mut flange = Vec::with_capacity(camera_poses.len());
        for world_from_camera in &camera_poses {
            let world_from_tool0 = world_from_camera * nominal.inverse();
            if let Ok(m) = cell.move_flange_to(&world_from_tool0, &robots::Tool::bare_flange()) {
                flange.push(m);
            }
        }
        let rig_camera = &cell.rig.cameras[index];
        let true_poses: Vec<Isometry3<f64>> = flange.iter().map(|m| m.true_base_from_tool0).collect();
        let captures = hand_eye_captures(
            rig_camera,
            &target,
            &true_poses,
            frames,
            thermal,
            sim::rng::sub_seed(seed, &format!("hand-eye-captures-{name}")),
        )
        .with_context(|| format!("rendering the hand-eye captures of {name}"))?;
        // The GFS's side: frames and reported poses only.
        let mut views: Vec<(Isometry3<f64>, Vec<SphereFit>)> = Vec::with_capacity(captures.len());
        // The camera's lens grid, computed again only if a capture reports other intrinsics.
        let mut lens: Option<(Intrinsics, NormalisedGrid)> = None;
        for (k, (capture, m)) in captures.iter().zip(&flange).enumerate() {
            let (data, mut averaged) = calibration_frame(&capture.acquisition, &name, m.reported_base_from_tool0, thermal)?;
            if let Some(Some(c)) = compensations.get(index) {
                c.apply(&mut averaged.depth_m, Some(data.temperature_c)).context("compensating a hand-eye capture")?;
            }
            if lens.as_ref().is_some_and(|(k, _)| *k != data.intrinsics) {
                lens = None;
            }
            let (_, grid) = lens.get_or_insert_with(|| (data.intrinsics, data.intrinsics.normalised_grid()));
            let cloud = OrganizedCloud::from_depth_on(&averaged.depth_m, grid).context("unprojecting a hand-eye capture")?;
            let reported = data.pose.base_from_tool0().context("the reported pose")?;
            let spheres = find_spheres(&cloud, target.radius_m, target.centre_height_m, sim::rng::sub_seed(seed, &format!("spheres-{name}-{k}")));
            views.push((reported, spheres));
        }
        let centres_base: Vec<Vec<Point3<f64>>> = views
            .iter()
            .map(|(reported, spheres)| spheres.iter().map(|s| reported * nominal * s.centre).collect())
            .collect();
        let labels = match_targets(&centres_base, SPHERE_MATCH_M);
        let observations: Vec<PointObservation> = views
            .iter()
            .zip(&labels)
            .flat_map(|((reported, spheres), l)| {
                spheres.iter().zip(l).map(|(s, &target)| PointObservation {
                    base_from_tool0: *reported,
                    target_in_camera: s.centre,
                    target,
                })
            })
            .collect();
        let calibration = gfs::hand_eye::calibrate_from_points(&observations)
            .with_context(|| format!("hand-eye calibration of {name} from {} sphere centres", observations.len()))?;
        let truth = rig_camera.tool0_from_camera_true;
        let (nominal_error_mm, nominal_error_deg) = mount_error(&nominal, &truth);
        let (estimated_error_mm, estimated_error_deg) = mount_error(&calibration.tool0_from_camera, &truth);
        let camera = &rig_camera.camera;
        let lens = lens_rotation(camera.reported_intrinsics(), camera.true_intrinsics(), HAND_EYE_MAX_AIM_OFFSET_DEG.to_radians());
        let (lens_corrected_error_mm, lens_corrected_error_deg) = mount_error(&calibration.tool0_from_camera, &(truth * lens));
        let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let report = HandEyeReport {
            camera: name,
            poses_planned: camera_poses.len(),
            poses_reached: flange.len(),
            observations: observations.len(),
            nominal_error_mm,
            nominal_error_deg,
            estimated_error_mm,
            estimated_error_deg,
            lens_rotation_deg: lens.angle().to_degrees(),
            lens_corrected_error_mm,
            lens_corrected_error_deg,
            rms_residual_mm: calibration.rms_residual_m * 1e3,
            max_residual_mm: calibration.max_residual_m * 1e3,
            translation_sigma_mm: norm(&calibration.translation_sigma_m) * 1e3,
            rotation_sigma_deg: norm(&calibration.rotation_sigma_rad).to_degrees(),
        };
        out.push(HandEyeOutcome { calibration, report });
    }
    cell.return_home();
    Ok(out)
}

/// How far a mount estimate is from the truth: translation (mm) and rotation angle (deg)
/// of `truth⁻¹ · estimate`.
pub fn mount_error(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let d = truth.inverse() * estimate;
    (d.translation.vector.norm() * 1e3, d.rotation.angle().to_degrees())
}

/// The rotation `R` that best maps the rays of the `reported` lens onto those of the `true`
/// one over the central field (pixels within `half_field_rad` of the optical axis): a point
/// the camera measures at `p` in the reported optical frame lies near `R · p` in the true
/// one. To first order a principal-point error is such a rotation (0.3 px at 466 px focal
/// length: 0.04°), and any mount fitted with the reported intrinsics absorbs it, so
/// `true mount · R` is the mount that is right for the intrinsics the GFS has (Kabsch over
/// a 21 x 21 grid of rays).
pub fn lens_rotation(reported: &sim::tof::Intrinsics, true_lens: &sim::tof::Intrinsics, half_field_rad: f64) -> UnitQuaternion<f64> {
    let t = half_field_rad.tan();
    let mut cross = nalgebra::Matrix3::zeros();
    for i in 0..21 {
        for j in 0..21 {
            let (x, y) = (t * (i as f64 / 10.0 - 1.0), t * (j as f64 / 10.0 - 1.0));
            // The pixel where the reported lens images the normalised point (x, y).
            let Some([u, v]) = reported.project(&Vector3::new(x, y, 1.0)) else { continue };
            cross += true_lens.ray_direction(u, v).normalize() * reported.ray_direction(u, v).normalize().transpose();
        }
    }
    let svd = cross.svd(true, true);
    let (u, v_t) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
    let d = (u * v_t).determinant().signum();
    let rotation = u * nalgebra::Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    UnitQuaternion::from_matrix(&rotation)
}

/// Finds the spheres of radius `radius_m`, centred `centre_height_m` above a plate, in an
/// organized cloud (camera frame) of a sphere target: the plate is the dominant plane
/// (RANSAC, 2 mm), points of the upper hemispheres (higher above the plate than the
/// centres, towards the camera: away from the plate's interreflections, the posts and the
/// mixed pixels at the spheres' feet) form blobs (8-connected in the image), and each blob
/// of at least [`SPHERE_MIN_PIXELS`] pixels is fitted with `gfs::sphere::fit_sphere`
/// (known radius, [`SPHERE_TOLERANCE_M`]). A fit is kept when its centre lies at the
/// expected height within a quarter radius. Seeded, so repeatable.
pub fn find_spheres(cloud: &OrganizedCloud, radius_m: f64, centre_height_m: f64, seed: u64) -> Vec<SphereFit> {
    let valid: Vec<usize> = (0..cloud.points.len()).filter(|&i| cloud.is_valid(i)).collect();
    let point = |i: usize| cloud.points[i].cast::<f64>();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let Some((normal, offset)) = dominant_plane(&valid.iter().map(|&i| point(i)).collect::<Vec<_>>(), 2e-3, &mut rng) else {
        return Vec::new();
    };
    let height = |p: &Point3<f64>| normal.dot(&p.coords) - offset;
    let candidate: Vec<bool> = (0..cloud.points.len())
        .map(|i| cloud.is_valid(i) && { let h = height(&point(i)); h > centre_height_m && h < centre_height_m + 1.5 * radius_m })
        .collect();
    let mut fits = Vec::new();
    for (k, blob) in blobs(&candidate, cloud.width, cloud.height).into_iter().enumerate() {
        if blob.len() < SPHERE_MIN_PIXELS {
            continue;
        }
        let points: Vec<Point3<f64>> = blob.iter().map(|&i| point(i)).collect();
        let min_inliers = (points.len() / 3).max(SPHERE_MIN_PIXELS / 2);
        let Ok(fit) = gfs::sphere::fit_sphere(&points, radius_m, SPHERE_TOLERANCE_M, min_inliers, seed.wrapping_add(k as u64 + 1))
        else {
            continue;
        };
        if (height(&fit.centre) - centre_height_m).abs() <= 0.25 * radius_m {
            fits.push(fit);
        }
    }
    fits
}

/// The plane with the most points within `tolerance_m` (RANSAC on three-point planes, then a
/// least-squares refit on the inliers): `(n, d)` with `n · p = d` on the plane and `n`
/// oriented towards the origin (the camera), i.e. `n · p - d > 0` on the camera's side.
/// `None` with fewer than three points or when no plane is found.
pub fn dominant_plane(points: &[Point3<f64>], tolerance_m: f64, rng: &mut ChaCha8Rng) -> Option<(Vector3<f64>, f64)> {
    if points.len() < 3 {
        return None;
    }
    let step = (points.len() / 4000).max(1);
    let sample: Vec<&Point3<f64>> = points.iter().step_by(step).collect();
    let mut best: Option<(usize, Vector3<f64>, f64)> = None;
    for _ in 0..300 {
        let [a, b, c] = std::array::from_fn(|_| points[rng.random_range(0..points.len())]);
        let n = (b - a).cross(&(c - a));
        if n.norm() < 1e-9 {
            continue;
        }
        let n = n.normalize();
        let d = n.dot(&a.coords);
        let score = sample.iter().filter(|p| (n.dot(&p.coords) - d).abs() <= tolerance_m).count();
        if best.as_ref().is_none_or(|(s, _, _)| score > *s) {
            best = Some((score, n, d));
        }
    }
    let (_, mut n, mut d) = best?;
    // Least squares on the inliers: the normal is the smallest eigenvector of the scatter.
    for _ in 0..2 {
        let inliers: Vec<&Point3<f64>> = points.iter().filter(|p| (n.dot(&p.coords) - d).abs() <= tolerance_m).collect();
        if inliers.len() < 3 {
            break;
        }
        let mean = inliers.iter().map(|p| p.coords).sum::<Vector3<f64>>() / inliers.len() as f64;
        let scatter = inliers.iter().fold(nalgebra::Matrix3::zeros(), |m, p| {
            let q = p.coords - mean;
            m + q * q.transpose()
        });
        let eigen = scatter.symmetric_eigen();
        let (i, _) = eigen.eigenvalues.iter().enumerate().fold((0, f64::INFINITY), |b, (i, &v)| if v < b.1 { (i, v) } else { b });
        n = eigen.eigenvectors.column(i).into_owned();
        d = n.dot(&mean);
    }
    // Orient towards the origin: the origin is on the positive side.
    if -d < 0.0 {
        n = -n;
        d = -d;
    }
    Some((n, d))
}

/// The 8-connected blobs of `mask` (row-major, `width` x `height`), each as its pixel
/// indices, in scan order of their first pixel.
pub fn blobs(mask: &[bool], width: usize, height: usize) -> Vec<Vec<usize>> {
    gfs::regions::connected_components(width, height, |i| mask.get(i).copied().filter(|&m| m))
        .into_iter()
        .map(|(_, cells)| cells.into_iter().map(|c| c as usize).collect())
        .collect()
}

/// Labels the sphere centres of every view (base frame, from the reported pose and the
/// drawing mount) with the target sphere they belong to: a centre within `max_distance_m`
/// of a sphere seen before (its running mean) is that sphere, otherwise a new one. The
/// target's spheres are far apart (at least 0.16 m) against the drawing mount's error (a few
/// millimetres), so the matching is unambiguous. Returns one label per centre, per view.
pub fn match_targets(centres_base: &[Vec<Point3<f64>>], max_distance_m: f64) -> Vec<Vec<usize>> {
    let mut spheres: Vec<(Vector3<f64>, usize)> = Vec::new();
    centres_base
        .iter()
        .map(|view| {
            view.iter()
                .map(|c| {
                    let nearest = spheres
                        .iter()
                        .enumerate()
                        .map(|(j, (sum, n))| (j, (sum / *n as f64 - c.coords).norm()))
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .filter(|(_, d)| *d <= max_distance_m);
                    match nearest {
                        Some((j, _)) => {
                            spheres[j].0 += c.coords;
                            spheres[j].1 += 1;
                            j
                        }
                        None => {
                            spheres.push((c.coords, 1));
                            spheres.len() - 1
                        }
                    }
                })
                .collect()
        })
        .collect()
}

/// Sprays the deposition test rasters and fits the relation.
pub fn deposition_test_passes(scenario: &Scenario, seed: u64) -> Result<(DepositionRelation, Vec<TestPass>)> {
    let nozzle = &scenario.process.spray.nozzle;
    let spacing = scenario.process.spray.line_spacing_m;
    let mut passes = Vec::new();
    for (i, &speed) in TEST_SPEEDS_M_PER_S.iter().enumerate() {
        for (j, &standoff) in TEST_STANDOFFS_M.iter().enumerate() {
            let grid = sim::grid::GridSpec::centred(Vector3::zeros(), [TEST_PATCH_M * 2.0; 2], 2e-3)
                .context("test mould grid")?;
            let mut state = MaterialState::new(sim::mould::Mould::flat(grid), scenario.material.clone(), 0.0, seed)
                .context("test mould material")?;
            let poses = test_raster(speed, standoff, spacing);
            let mut rng = sim::rng::component_rng(seed, &format!("deposition-test-{i}-{j}"));
            state
                .spray(Layer::Gfrc, nozzle, &poses, &mut rng)
                .context("spraying a deposition test raster")?;
            // The lab's gauge: mean thickness over the central 10 cm of the patch.
            let g = *state.grid();
            let thickness = state.thickness_m(Layer::Gfrc);
            let (mut sum, mut n) = (0.0, 0usize);
            for iy in 0..g.ny {
                for ix in 0..g.nx {
                    if g.x_m(ix).abs() <= 0.05 && g.y_m(iy).abs() <= 0.05 {
                        sum += f64::from(thickness[iy * g.nx + ix]);
                        n += 1;
                    }
                }
            }
            passes.push(TestPass { speed_m_per_s: speed, standoff_m: standoff, line_spacing_m: spacing, thickness_m: sum / n.max(1) as f64 });
        }
    }
    let relation = DepositionRelation::fit(&passes).context("fitting the deposition relation")?;
    Ok((relation, passes))
}

/// A serpentine raster over the test patch, nozzle straight down, sampled every 20 ms.
fn test_raster(speed: f64, standoff: f64, spacing: f64) -> Vec<TimedPose> {
    let lines = (TEST_PATCH_M / spacing).ceil() as usize + 1;
    let run_up = 0.15;
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let mut poses = Vec::new();
    let mut t = 0.0;
    let mut push = |x: f64, y: f64, t: f64| {
        poses.push(TimedPose {
            time_s: t,
            world_from_tcp: Isometry3::from_parts(Translation3::new(x, y, standoff), down),
        })
    };
    let half = 0.5 * TEST_PATCH_M + run_up;
    let dt = 0.02;
    for l in 0..lines {
        let y = -0.5 * TEST_PATCH_M + l as f64 * spacing;
        let (a, b) = if l % 2 == 0 { (-half, half) } else { (half, -half) };
        let steps = ((2.0 * half) / (speed * dt)).ceil() as usize;
        for k in 0..=steps {
            if l > 0 && k == 0 {
                // Step over to the next line at the same speed.
                t += spacing / speed;
            }
            let x = a + (b - a) * k as f64 / steps as f64;
            push(x, y, t);
            if k < steps {
                t += 2.0 * half / speed / steps as f64;
            }
        }
    }
    poses
}

/// One labelled image for training or evaluation: its features and the professional's
/// labels in the same view.
pub struct LabelledView {
    /// The step it belongs to.
    pub step: CheckedStep,
    /// Features at the classifier's radius.
    pub features: FeatureImage,
    /// Labels (0 ignore, 1 desired, 2 undesired).
    pub labels: Image<u8>,
}

/// The step of the GFS that matches a professional's step.
pub fn checked_step(step: Step) -> CheckedStep {
    match step {
        Step::I => CheckedStep::I,
        Step::II => CheckedStep::II,
        Step::IV => CheckedStep::IV,
    }
}

/// Renders a manual sample with one rig camera from straight above at the scan stand-off
/// and computes the GFS's features and the professional's labels in that view.
pub fn manual_view(
    sample: &ManualSample,
    rig: &Rig,
    camera: &CameraModel,
    scenario: &Scenario,
    thermal: &ThermalState,
    seed: u64,
) -> Result<LabelledView> {
    let g = sample.state.grid();
    let centre = Vector3::new(
        g.origin_m.x + 0.5 * (g.nx - 1) as f64 * g.cell_m,
        g.origin_m.y + 0.5 * (g.ny - 1) as f64 * g.cell_m,
        g.origin_m.z,
    );
    let rig_camera = &rig.cameras[0];
    let surface = sample.state.surface(sample.state.now_s());
    let mean_height = surface.height_m.iter().map(|&h| f64::from(h)).sum::<f64>() / surface.height_m.len() as f64;
    // The camera (true mount) straight above the sample centre at the scan stand-off.
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let world_from_camera = Isometry3::from_parts(
        Translation3::from(centre + Vector3::new(0.0, 0.0, mean_height + scenario.scan.standoff_m)),
        down,
    );
    let world_from_tool0 = world_from_camera * rig_camera.tool0_from_camera_true.inverse();
    let scene = Scene::with_surface(&surface);
    let acquisition = rig_camera
        .camera
        .acquire(&scene, &world_from_camera, scenario.scan.frames, thermal, seed)
        .context("rendering a manual sample")?;
    let labels = sample
        .labels
        .to_image(&acquisition.truth.cell_id)
        .context("projecting the professional's labels into the view")?;
    let (w, h) = (acquisition.meta.width as usize, acquisition.meta.height as usize);
    let labels = Image::new(w, h, labels).context("label image size")?;
    let shot = crate::cell::Shot {
        camera: 0,
        acquisition,
        reported_base_from_tool0: world_from_tool0,
        sensor_temperature_c: thermal.sensor_temperature_c,
    };
    let data = cell_data(shot, &camera.camera_id)?;
    let features = features_of(camera, &data, scenario.classifiers.radius_m, scenario.gfs.wet_min_incidence_rad())?;
    Ok(LabelledView { step: checked_step(sample.step), features, labels })
}

/// The GFS's features of one camera view at `radius_m`, without the pixels seen within
/// `wet_min_incidence_rad` of orthogonal when that is given (as the surface check on a
/// wet surface leaves them out).
pub fn features_of(camera: &CameraModel, data: &CellData, radius_m: f64, wet_min_incidence_rad: Option<f64>) -> Result<FeatureImage> {
    let averaged = gfs::acquisition::acquire(&data.frames, &data.intrinsics, &AcquisitionConfig::default())
        .context("averaging the frames")?;
    let base_from_tool0 = data.pose.base_from_tool0().context("the reported pose")?;
    let view = georeference(camera, &averaged, &base_from_tool0, &data.conditions()).context("georeferencing")?;
    let scan_buf = view.surface_scan().context("the view for the surface features")?;
    let scan = scan_buf.as_scan();
    let mut images = compute_features(&scan, &[radius_m], Method::Fast).context("computing features")?;
    let mut features = images.pop().context("no feature image")?;
    if let Some(incidence) = wet_min_incidence_rad {
        features.reject_near_orthogonal(&scan, incidence).context("rejecting near-orthogonal pixels")?;
    }
    Ok(features)
}

/// Writes the GFS's calibrations into `dir` as the cell's calibration files (the format `gfs
/// thickness --calibration` and `gfs surface --calibration` read): per camera
/// `hand_eye_<camera>.json` (the fitted mount, or the drawing's when the hand–eye
/// calibration is off: its report says which), `reflectance_<camera>.json` and, when
/// compensated, `depth_<camera>.json`; and `deposition.json`.
pub fn write_calibration_files(dir: &Path, cameras: &[CameraModel], hand_eye: &[HandEyeOutcome], deposition: &DepositionRelation) -> Result<()> {
    use gfs::calibration_file::{Calibration, CalibrationFile};
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let write = |name: String, camera: Option<&str>, calibration: Calibration, report: serde_json::Value| {
        let path = dir.join(name);
        CalibrationFile::new(camera, calibration, report).write(&path).with_context(|| format!("writing {}", path.display()))
    };
    for (i, camera) in cameras.iter().enumerate() {
        let id = camera.camera_id.as_str();
        let (mount, source) = match hand_eye.get(i) {
            Some(h) => (h.calibration.clone(), "fitted"),
            None => (HandEyeCalibration::from_drawing(camera.tool0_from_camera), "drawing"),
        };
        write(format!("hand_eye_{id}.json"), Some(id), Calibration::HandEye(mount), serde_json::json!({ "mount": source }))?;
        if let Some(r) = &camera.reflectance {
            write(format!("reflectance_{id}.json"), Some(id), Calibration::Reflectance(r.clone()), serde_json::Value::Null)?;
        }
        if let Some(d) = &camera.depth_compensation {
            write(format!("depth_{id}.json"), Some(id), Calibration::Depth(d.clone()), serde_json::Value::Null)?;
        }
    }
    write("deposition.json".into(), None, Calibration::Deposition(*deposition), serde_json::Value::Null)
}

/// Trains one classifier per checked step from labelled views.
pub fn train_classifiers(views: &[LabelledView], scenario: &Scenario) -> Result<Vec<(CheckedStep, TrainingOutcome)>> {
    let c = &scenario.classifiers;
    let options = TrainingOptions {
        seed: sim::rng::sub_seed(scenario.scenario.seed, "classifier"),
        search_iterations: c.search_iterations,
        max_training_samples: c.max_training_samples,
        ..TrainingOptions::default()
    };
    let mut out = Vec::new();
    for step in [CheckedStep::I, CheckedStep::II, CheckedStep::IV] {
        let images = labelled_images(views, step);
        if images.is_empty() {
            bail!("no manual sample for step {}", step.name());
        }
        let outcome = train_surface_model(step, &images, &options)
            .with_context(|| format!("training the step {} classifier", step.name()))?;
        out.push((step, outcome));
    }
    Ok(out)
}

/// The manual views of `step` as training images, in the order training takes them.
pub fn labelled_images(views: &[LabelledView], step: CheckedStep) -> Vec<LabelledImage<'_>> {
    views.iter().filter(|v| v.step == step).map(|v| LabelledImage { features: &v.features, labels: &v.labels }).collect()
}

/// The trained models, without the training diagnostics.
pub fn models(outcomes: &[(CheckedStep, TrainingOutcome)]) -> Vec<(CheckedStep, SurfaceModel)> {
    outcomes.iter().map(|(s, o)| (*s, o.model.clone())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An organized cloud of a pinhole camera (f = 300 px, 200 x 160) looking at a plate
    /// facing it at `plate_z_m` with spheres of `radius_m` resting on it (towards the camera).
    fn synthetic_target(plate_z_m: f64, radius_m: f64, spheres_xy: &[(f64, f64)]) -> OrganizedCloud {
        let (w, h, f) = (200usize, 160usize, 300.0);
        let centres: Vec<Vector3<f64>> = spheres_xy.iter().map(|&(x, y)| Vector3::new(x, y, plate_z_m - radius_m)).collect();
        let points = (0..w * h)
            .map(|i| {
                let d = Vector3::new(((i % w) as f64 - 100.0) / f, ((i / w) as f64 - 80.0) / f, 1.0).normalize();
                let mut t = plate_z_m / d.z;
                for c in &centres {
                    let b = d.dot(c);
                    let disc = b * b - c.norm_squared() + radius_m * radius_m;
                    if disc >= 0.0 && b - disc.sqrt() < t {
                        t = b - disc.sqrt();
                    }
                }
                Point3::from(d * t).cast::<f32>()
            })
            .collect();
        OrganizedCloud { width: w, height: h, points }
    }

    #[test]
    fn finds_the_spheres_on_the_plate() {
        let cloud = synthetic_target(0.5, 0.04, &[(0.1, 0.06), (-0.1, 0.06), (-0.1, -0.06)]);
        let mut fits = find_spheres(&cloud, 0.04, 0.04, 3);
        assert_eq!(fits.len(), 3, "{fits:?}");
        fits.sort_by(|a, b| a.centre.x.total_cmp(&b.centre.x).then(a.centre.y.total_cmp(&b.centre.y)));
        let expected = [(-0.1, -0.06), (-0.1, 0.06), (0.1, 0.06)];
        for (fit, (x, y)) in fits.iter().zip(expected) {
            let e = (fit.centre - Point3::new(x, y, 0.46)).norm();
            assert!(e < 1e-4, "centre {} off by {e} m", fit.centre);
        }
        // A bare plate has no sphere.
        assert!(find_spheres(&synthetic_target(0.5, 0.04, &[]), 0.04, 0.04, 3).is_empty());
    }

    #[test]
    fn the_dominant_plane_faces_the_camera() {
        let mut points: Vec<Point3<f64>> = (0..400).map(|i| Point3::new(f64::from(i % 20) * 0.01, f64::from(i / 20) * 0.01, 0.7)).collect();
        points.extend((0..50).map(|i| Point3::new(0.05, 0.05, 0.6 - f64::from(i) * 1e-3)));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (n, d) = dominant_plane(&points, 1e-3, &mut rng).expect("plane");
        assert!((n - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9, "{n}");
        assert!((d + 0.7).abs() < 1e-9, "{d}");
        assert!(dominant_plane(&points[..2], 1e-3, &mut rng).is_none());
    }

    #[test]
    fn blobs_are_eight_connected() {
        #[rustfmt::skip]
        let mask = [
            true,  false, false, true,
            false, true,  false, true,
            false, false, false, false,
        ];
        assert_eq!(blobs(&mask, 4, 3), vec![vec![0, 5], vec![3, 7]]);
        assert!(blobs(&[false; 6], 3, 2).is_empty());
    }

    #[test]
    fn sphere_centres_match_across_views() {
        let a = Point3::new(1.0, 0.0, 0.5);
        let b = Point3::new(1.2, 0.1, 0.5);
        let views = vec![vec![a], vec![b + Vector3::new(0.004, 0.0, 0.0), a + Vector3::new(0.0, 0.003, 0.0)], vec![b]];
        assert_eq!(match_targets(&views, 0.03), vec![vec![0], vec![1, 0], vec![1]]);
        assert_eq!(match_targets(&views, 1e-4), vec![vec![0], vec![1, 2], vec![3]]);
    }

    #[test]
    fn a_principal_point_error_is_a_rotation_about_the_other_axis() {
        let reported = sim::tof::Intrinsics::helios2();
        assert!(lens_rotation(&reported, &reported, 0.26).angle() < 1e-12, "an exact lens turns nothing");
        let mut shifted = reported;
        shifted.cx += 0.3;
        let r = lens_rotation(&reported, &shifted, 0.26);
        let expected = (0.3 / reported.fx).atan();
        assert!((r.angle() - expected).abs() < 0.02 * expected, "{} rad against {expected} rad", r.angle());
        let axis = r.axis().expect("a rotation");
        assert!(axis.y.abs() > 0.999, "a shift along x turns about y: {axis:?}");
    }

    #[test]
    fn the_fitted_relation_predicts_the_simulated_deposit_on_half_the_line_spacing() {
        // The GFS's mass conservation against the simulator's spray: fitted on the
        // scenario's 80 mm test rasters, the relation gives the thickness of 40 mm ones.
        let mut scenario = Scenario::quickstart().expect("quickstart");
        let (relation, _) = deposition_test_passes(&scenario, 3).expect("80 mm rasters");
        scenario.process.spray.line_spacing_m = 0.04;
        let (_, narrow) = deposition_test_passes(&scenario, 3).expect("40 mm rasters");
        let ratios: Vec<f64> =
            narrow.iter().map(|p| p.thickness_m / relation.thickness_m(p.speed_m_per_s, p.standoff_m, p.line_spacing_m)).collect();
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        // Measured: 0.94-1.08 per raster (pump pulsation, lumps), 0.990 on average.
        assert!((mean - 1.0).abs() < 0.03, "{ratios:?}");
        assert!(ratios.iter().all(|r| (r - 1.0).abs() < 0.1), "{ratios:?}");
    }

    #[test]
    fn rail_planes_and_mount_errors_convert() {
        let tilt: f64 = 0.3;
        let towards = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -tilt) * -Vector3::z();
        let plane = gfs_plane(&towards, towards.dot(&Vector3::new(0.0, 0.0, 0.4)));
        assert!(plane.normal[2] > 0.0 && (plane.distance_m - 0.4 * tilt.cos()).abs() < 1e-12, "{plane:?}");
        let truth = Isometry3::translation(0.1, 0.0, 0.1);
        let estimate = truth * Isometry3::from_parts(Translation3::new(0.0, 0.003, 0.004), UnitQuaternion::from_euler_angles(0.01, 0.0, 0.0));
        let (mm, deg) = mount_error(&estimate, &truth);
        assert!((mm - 5.0).abs() < 1e-9 && (deg - 0.01f64.to_degrees()).abs() < 1e-9, "{mm} {deg}");
    }
}
