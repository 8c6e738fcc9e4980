//! Geometry: mixed pixels at a step edge and the flying-pixel filter, heightfield ground
//! truth, depth along the optical axis, phase unwrapping and aliasing, the hand–eye target.

use crate::common::*;
use nalgebra::{Isometry3, Vector3};
use sim::surface::SurfaceGrid;
use sim::tof::calibration_scenes::{HandEyeViewPlan, hand_eye_captures, hand_eye_camera_poses, step_edge};
use sim::tof::{Camera, Material, MountError, OperatingMode, Rig, Scene, SphereTarget, ThermalState};

/// Pixels whose frame-0 depth lies more than 20 mm from both levels of a step.
fn flying_pixels(filter: bool) -> (usize, usize) {
    let mut cfg = small_config(true);
    cfg.driver.flying_pixels_removal_enable = filter;
    let camera = Camera::new(cfg.clone(), 1).expect("camera");
    let mut scene = Scene::new();
    let m = Material::matte(0.6).expect("m");
    scene.extend(step_edge(&pose(), 0.5, 0.1, 1.0, 0.0, m).expect("step")).expect("valid");
    // Roll the camera by 7° about its axis so that the edge crosses pixels at every
    // sub-pixel position (an edge along a pixel boundary would mix nothing).
    let rolled = pose() * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 7f64.to_radians());
    let acq = camera.acquire(&scene, &rolled, 1, &ThermalState::calibrated(&cfg.systematic), 9).expect("acq");
    let (mut flying, mut valid) = (0, 0);
    for p in 0..acq.frames[0].depth_c16.len() {
        if let Some(d) = depth_m(&acq, 0, p) {
            valid += 1;
            if (d - 0.5).abs() > 0.02 && (d - 0.4).abs() > 0.02 {
                flying += 1;
            }
        }
    }
    (flying, valid)
}

#[test]
fn step_edge_mixed_pixels_are_removed_by_the_flying_pixel_filter() {
    let (raw, valid_raw) = flying_pixels(false);
    let (filtered, valid_filtered) = flying_pixels(true);
    println!("flying pixels: {raw} unfiltered, {filtered} filtered ({valid_raw} -> {valid_filtered} valid)");
    // 2 x 2 sub-rays along a 120-pixel vertical edge: mixed pixels in most rows.
    assert!(raw >= 60, "{raw}");
    assert_eq!(filtered, 0);
    // The filter removes a thin seam, not the surfaces.
    assert!(valid_raw - valid_filtered < 3 * 120);
}

#[test]
fn heightfield_truth_carries_cell_ids_and_depth_along_the_axis() {
    let cfg = small_config(true);
    let camera = Camera::new(cfg.clone(), 1).expect("camera");
    let grid = SurfaceGrid::flat(Vector3::new(-0.5, -0.5, 0.0), 0.002, 501, 501, 0.5, 0.0).expect("grid");
    let scene = Scene::with_surface(&grid);
    let world_from_camera = sim::tof::rig::look_at(
        &nalgebra::Point3::new(0.0, 0.0, 0.45),
        &nalgebra::Point3::origin(),
        &Vector3::y(),
    )
    .expect("pose");
    let acq = camera.acquire(&scene, &world_from_camera, 30, &ThermalState::calibrated(&cfg.systematic), 10).expect("acq");
    let t = &acq.truth;
    let mean = acq.mean_depth_m();
    let mut worst: f64 = 0.0;
    for (p, &m) in mean.iter().enumerate() {
        assert!(t.cell_id[p] != u32::MAX, "every pixel sees the grid");
        // Looking straight down at a flat grid: depth along the axis is the height 0.45 m.
        assert!((f64::from(t.depth_m[p]) - 0.45).abs() < 1e-6);
        let id = t.cell_id[p] as usize;
        let centre = grid.cell_centre_world(id % grid.nx, id / grid.nx);
        let point = t.point_world_m[p];
        assert!((centre.x - f64::from(point[0])).abs() <= 0.001 + 1e-6);
        if m.is_finite() {
            worst = worst.max((f64::from(m) - 0.45).abs());
        }
    }
    // An ideal camera (same true and reported lens) delivers Z, not radial range: the image
    // corners, 40° off axis, would read 0.14 m long if it were radial.
    println!("worst 30-frame depth error on the flat grid: {:.3} mm", worst * 1e3);
    assert!(worst < 1.5e-3, "{worst}");
}

#[test]
fn two_frequency_modes_unwrap_and_single_frequency_modes_alias() {
    let m = Material::matte(0.9).expect("m");
    let mut cfg = small_config(true);
    cfg.mode = OperatingMode::Mm5000;
    let (_, far) = plane_acquisition(&cfg, 2.0, 0.0, m, 5, 11);
    cfg.mode = OperatingMode::Mm1250;
    let (_, aliased) = plane_acquisition(&cfg, 2.0, 0.0, m, 5, 11);
    let pixels = centre_block(&far, 4);
    let d5000 = mean_error_m(&far, &pixels);
    assert!(d5000.abs() < 2e-3, "5000 mm mode error {d5000}");
    // In the 1250 mm mode 2.0 m wraps to 2.0 - 1.249 m.
    let d1250 = mean_error_m(&aliased, &pixels);
    let wrap = OperatingMode::Mm1250.unambiguous_range_m();
    assert!((d1250 + wrap).abs() < 3e-3, "1250 mm mode error {d1250}");
}

#[test]
fn hand_eye_captures_see_the_spheres_from_the_true_mount() {
    let mut cfg = small_config(false);
    cfg.multipath.enabled = false;
    let mount = Isometry3::translation(0.05, 0.0, 0.1);
    let rig = Rig::new(&[("cam0".into(), mount)], &cfg, &MountError::default(), 12).expect("rig");
    let target = SphereTarget::on_post(Isometry3::translation(1.3, 0.0, 0.5)).expect("target");
    let cam = &rig.cameras[0];
    let plan = HandEyeViewPlan { count: 3, standoff_m: [0.4, 0.5], max_tilt_rad: 30f64.to_radians(), max_aim_offset_rad: 10f64.to_radians() };
    let tool0: Vec<Isometry3<f64>> = hand_eye_camera_poses(&target, &plan, 13)
        .expect("poses")
        .iter()
        .map(|world_from_camera| world_from_camera * cam.tool0_from_camera_nominal.inverse())
        .collect();
    let captures = hand_eye_captures(cam, &target, &tool0, 2, &ThermalState::calibrated(&cfg.systematic), 14).expect("captures");
    for c in &captures {
        assert_eq!(c.world_from_camera_true, c.world_from_tool0_true * cam.tool0_from_camera_true);
        let t = &c.acquisition.truth;
        let on_spheres = (0..t.range_m.len())
            .filter(|&p| {
                let q = t.point_world_m[p];
                let q = nalgebra::Point3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]));
                target.centres_world_m.iter().any(|c| ((q - c).norm() - target.radius_m).abs() < 1e-5)
            })
            .count();
        assert!(on_spheres > 200, "{on_spheres} pixels on the spheres");
        let pose = c.acquisition.meta.pose.expect("sim renders carry the pose");
        let t_true = c.world_from_camera_true.translation.vector;
        assert!((pose.position_m[0] - t_true.x).abs() < 1e-12);
    }
}

#[test]
fn matte_plane_sweep_reports_the_true_plane_and_reflectance_shows_in_intensity() {
    use sim::tof::calibration_scenes::matte_plane_captures;
    let cfg = small_config(false);
    let camera = Camera::new(cfg.clone(), 5).expect("camera");
    let captures = matte_plane_captures(
        &camera,
        &[0.4, 0.8],
        &[0.0, 30f64.to_radians()],
        &[0.2, 0.8],
        2,
        &ThermalState::calibrated(&cfg.systematic),
        15,
    )
    .expect("captures");
    assert_eq!(captures.len(), 8);
    for c in &captures {
        let t = &c.acquisition.truth;
        let centre = (t.height as usize / 2) * t.width as usize + t.width as usize / 2;
        // The camera sits at the world origin: truth points are in the camera frame.
        let p = t.point_world_m[centre];
        let p = Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        assert!((c.normal_in_camera.dot(&p) - c.offset_m).abs() < 1e-6);
        // The centre pixel looks half a pixel (plus the lens residual) off the axis.
        assert!((f64::from(t.incidence_rad[centre]) - c.tilt_rad).abs() < 0.02);
    }
    // Same distance and tilt: intensity scales with reflectance (factor 4 here).
    let intensity = |c: &sim::tof::PlaneCapture| {
        let i = c.acquisition.mean_intensity();
        let px = centre_block(&c.acquisition, 10);
        px.iter().map(|&p| f64::from(i[p])).sum::<f64>() / px.len() as f64
    };
    let ratio = intensity(&captures[1]) / intensity(&captures[0]);
    assert!((ratio / 4.0 - 1.0).abs() < 0.05, "{ratio}");
}
