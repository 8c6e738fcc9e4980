//! Timed motions, trajectory sampling and raster paths.

use std::f64::consts::PI;
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use robots::motion::{SegmentRole, SpeedLimitCause};
use robots::{MotionError, MotionLimits, PatchRegion, RasterSpec, Robot, Tool, Trajectory, TrajectoryBuilder, plan_raster, raster};

use crate::irb4600;

const HOME: [f64; 6] = [0.0, 0.0, 0.0, 0.0, PI / 6.0, 0.0];

fn builder(robot: &Arc<Robot>, tool: Tool) -> TrajectoryBuilder {
    TrajectoryBuilder::new(robot.clone(), tool, HOME, MotionLimits::default()).expect("builder")
}

/// The demo panel: 1 m x 1 m centred at (1.3, 0, 0.5), surface facing up, passes along y.
fn panel() -> RasterSpec {
    RasterSpec {
        base_from_patch: Isometry3::from_parts(
            Translation3::new(1.3, 0.0, 0.5),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI / 2.0),
        ),
        size_x_m: 1.0,
        size_y_m: 1.0,
        standoff_m: 0.3,
        line_spacing_m: 0.1,
        run_up_m: 0.05,
    }
}

/// Largest joint speed as a fraction of its limit and largest joint step between samples.
fn sampled_speed_use(trajectory: &Trajectory, dt: f64) -> [f64; 6] {
    trajectory.joint_speed_usage(dt).expect("sampling")
}

#[test]
fn joint_move_is_a_synchronised_trapezoid_within_the_limits() {
    let robot = Arc::new(irb4600());
    let mut plan = builder(&robot, Tool::bare_flange());
    let target = [1.0, 0.2, -0.1, 0.5, 0.8, -0.3];
    plan.joint_move(target, SegmentRole::Transit).expect("move");
    let trajectory = plan.build();
    // Joint 1 moves 1 rad at 175 deg/s with a 0.25 s ramp: 1 / 3.054 + 0.25 s.
    let expected = 1.0 / 175f64.to_radians() + 0.25;
    assert!((trajectory.duration_s() - expected).abs() < 1e-9, "{}", trajectory.duration_s());
    let usage = sampled_speed_use(&trajectory, 1e-3);
    assert!(usage.iter().all(|&u| u <= 1.0 + 1e-9), "{usage:?}");
    assert!(usage[0] > 0.999, "joint 1 reaches its limit: {usage:?}");
    assert_eq!(trajectory.final_joints(), target);
    let end = trajectory.sample(trajectory.duration_s() + 5.0).expect("after the end");
    assert_eq!(end.joints, target);
    assert!(matches!(trajectory.sample(f64::NAN), Err(MotionError::NonFiniteTime { .. })));
}

#[test]
fn linear_move_is_straight_at_the_requested_speed() {
    let robot = Arc::new(irb4600());
    let mut plan = builder(&robot, Tool::spray_nozzle());
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI);
    let start = Isometry3::from_parts(Translation3::new(1.2, -0.4, 0.8), down);
    let end = Isometry3::from_parts(Translation3::new(1.2, 0.4, 0.8), down);
    plan.joint_move_to_pose(&start, SegmentRole::Approach).expect("approach");
    plan.linear_move(&end, 0.5, SegmentRole::Pass(0)).expect("pass");
    let trajectory = plan.build();
    assert!(trajectory.warnings().is_empty(), "{:?}", trajectory.warnings());
    let pass = trajectory.segments()[1];
    assert!(pass.linear && pass.role == SegmentRole::Pass(0));
    // 0.8 m at 0.5 m/s with the TCP acceleration of 4 m/s²: 1.6 s + 0.125 s.
    assert!((pass.duration_s - (1.6 + 0.5 / 4.0)).abs() < 1e-9, "{}", pass.duration_s);
    let dt = 1e-3;
    let mut previous = trajectory.tcp_pose_at(pass.start_s).expect("pose");
    let mut peak: f64 = 0.0;
    let mut t = pass.start_s + dt;
    while t <= pass.start_s + pass.duration_s {
        let sample = trajectory.sample(t).expect("sample");
        let tcp = trajectory.tcp_pose_at(t).expect("pose");
        // The sampled joints reproduce the interpolated TCP exactly.
        assert!((sample.base_from_tcp.translation.vector - tcp.translation.vector).norm() < 1e-9);
        assert!(sample.base_from_tcp.rotation.angle_to(&tcp.rotation) < 1e-9);
        let p = tcp.translation.vector;
        assert!((p.x - 1.2).abs() < 1e-12 && (p.z - 0.8).abs() < 1e-12, "off the line: {p:?}");
        assert!(tcp.rotation.angle_to(&down) < 1e-12);
        peak = peak.max((p - previous.translation.vector).norm() / dt);
        previous = tcp;
        t += dt;
    }
    assert!((peak - 0.5).abs() < 1e-6, "peak speed {peak}");
    let usage = sampled_speed_use(&trajectory, 1e-3);
    assert!(usage.iter().all(|&u| u <= 1.0 + 1e-9), "{usage:?}");
}

#[test]
fn unreachable_speed_is_reported_with_the_achieved_speed() {
    let robot = Arc::new(irb4600());
    // Brisk accelerations, so that the long pass is limited by joint speed, not acceleration.
    let limits = MotionLimits { joint_ramp_time_s: 0.05, tcp_acceleration_m_per_s2: 20.0, ..MotionLimits::default() };
    let mut plan = TrajectoryBuilder::new(robot.clone(), Tool::spray_nozzle(), HOME, limits).expect("builder");
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI);
    let start = Isometry3::from_parts(Translation3::new(0.9, -0.6, 0.8), down);
    let end = Isometry3::from_parts(Translation3::new(0.9, 0.6, 0.8), down);
    plan.joint_move_to_pose(&start, SegmentRole::Approach).expect("approach");
    plan.linear_move(&end, 5.0, SegmentRole::Pass(0)).expect("pass");
    // A 40 mm move cannot reach 2 m/s within 20 m/s².
    let short = plan.current_tcp() * Isometry3::translation(0.04, 0.0, 0.0);
    plan.linear_move(&short, 2.0, SegmentRole::Transit).expect("short move");
    let trajectory = plan.build();
    let warnings = trajectory.warnings();
    assert_eq!(warnings.len(), 2, "{warnings:?}");
    let fast = &warnings[0];
    assert_eq!(fast.segment, 1);
    assert!(matches!(fast.cause, SpeedLimitCause::JointVelocity { .. }), "{fast:?}");
    assert!(fast.achieved_m_per_s < 5.0 && fast.achieved_m_per_s > 0.5, "{fast:?}");
    let short = &warnings[1];
    assert_eq!(short.cause, SpeedLimitCause::Acceleration);
    assert!(short.achieved_m_per_s <= (20.0f64 * 0.04).sqrt() + 1e-9, "{short:?}");
    let usage = sampled_speed_use(&trajectory, 1e-3);
    assert!(usage.iter().all(|&u| u <= 1.0 + 1e-9), "{usage:?}");
    assert!(usage.iter().any(|&u| u > 0.95), "the limiting joint runs near its limit: {usage:?}");
    // The achieved speed is what the trajectory really does.
    let pass = trajectory.segments()[1];
    let mid = pass.start_s + pass.duration_s / 2.0;
    let a = trajectory.tcp_pose_at(mid).expect("pose").translation.vector;
    let b = trajectory.tcp_pose_at(mid + 1e-3).expect("pose").translation.vector;
    assert!(((b - a).norm() / 1e-3 - fast.achieved_m_per_s).abs() < 1e-6);
}

#[test]
fn linear_moves_out_of_reach_or_through_a_singularity_are_errors_naming_where() {
    let robot = Arc::new(irb4600());
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI);
    let mut plan = builder(&robot, Tool::bare_flange());
    plan.joint_move_to_pose(&Isometry3::from_parts(Translation3::new(1.2, 0.0, 1.0), down), SegmentRole::Transit).expect("start");
    let far = Isometry3::from_parts(Translation3::new(3.2, 0.0, 1.0), down);
    let error = plan.linear_move(&far, 0.5, SegmentRole::Transit).expect_err("out of reach");
    let MotionError::Unreachable { segment, percent, position_m } = error else {
        panic!("expected Unreachable, got {error}");
    };
    assert_eq!(segment, 1);
    assert!(percent > 10.0 && percent < 60.0, "{percent}");
    assert!(position_m[0] > 1.4 && position_m[0] < 2.4, "{position_m:?}");

    // Tilting the wrist from j5 = +0.3 to j5 = -0.3 passes the wrist singularity.
    let mut plan = TrajectoryBuilder::new(robot.clone(), Tool::bare_flange(), [0.0, 0.3, 0.2, 0.0, 0.3, 0.0], MotionLimits::default()).expect("builder");
    let flipped = robot.base_from_tool0(&[0.0, 0.3, 0.2, 0.0, -0.3, 0.0]);
    let error = plan.linear_move(&flipped, 0.5, SegmentRole::Transit).expect_err("branch flip");
    let MotionError::BranchFlip { percent, .. } = error else {
        panic!("expected BranchFlip, got {error}");
    };
    assert!((percent - 50.0).abs() < 5.0, "{percent}");
}

#[test]
fn raster_covers_the_panel_serpentine_at_the_standoff() {
    let spec = panel();
    let path = raster(&spec, None).expect("raster");
    assert_eq!(path.passes.len(), 10);
    let patch_from_base = spec.base_from_patch.inverse();
    for (i, pass) in path.passes.iter().enumerate() {
        let a = patch_from_base * pass.start;
        let b = patch_from_base * pass.end;
        assert!((a.translation.z - 0.3).abs() < 1e-12 && (b.translation.z - 0.3).abs() < 1e-12);
        assert!((a.translation.y - (-0.45 + 0.1 * i as f64)).abs() < 1e-12);
        let direction = if i % 2 == 0 { 1.0 } else { -1.0 };
        assert!((a.translation.x + direction * 0.55).abs() < 1e-12 && (b.translation.x - direction * 0.55).abs() < 1e-12);
        // The tool points at the surface: TCP z = -patch z, in the base frame straight down.
        assert!((pass.start.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
    }
    // A sub-region gets fewer, shorter passes inside it.
    let region = PatchRegion { min_x_m: 0.1, max_x_m: 0.4, min_y_m: -0.2, max_y_m: 0.05 };
    let sub = raster(&spec, Some(&region)).expect("region");
    assert_eq!(sub.passes.len(), 3);
    for pass in &sub.passes {
        for pose in [pass.start, pass.end] {
            let p = patch_from_base * pose;
            assert!(p.translation.y > -0.2 && p.translation.y < 0.05);
            assert!(p.translation.x >= 0.05 - 1e-12 && p.translation.x <= 0.45 + 1e-12);
        }
    }
    let outside = PatchRegion { min_x_m: 0.6, max_x_m: 0.9, min_y_m: 0.0, max_y_m: 0.1 };
    assert!(raster(&spec, Some(&outside)).is_err());
    let bad = RasterSpec { line_spacing_m: 0.0, ..spec };
    assert!(raster(&bad, None).expect_err("spacing").to_string().contains("line_spacing_m"));
}

#[test]
fn raster_trajectory_keeps_one_branch_and_the_limits() {
    let robot = Arc::new(irb4600());
    let mut plan = builder(&robot, Tool::spray_nozzle());
    let path = raster(&panel(), None).expect("raster");
    plan_raster(&mut plan, &path, 0.5, 0.1).expect("plan");
    let trajectory = plan.build();
    assert!(trajectory.warnings().is_empty(), "{:?}", trajectory.warnings());
    let segments = trajectory.segments();
    let passes = segments.iter().filter(|s| matches!(s.role, SegmentRole::Pass(_))).count();
    assert_eq!(passes, 10);
    let dt = 2e-3;
    let first_linear = segments.iter().find(|s| s.linear).expect("linear segment").start_s;
    let branch = robot.branch(&trajectory.joints_at(first_linear).expect("joints"));
    let mut previous = trajectory.joints_at(first_linear).expect("joints");
    let mut t = first_linear + dt;
    while t <= trajectory.duration_s() {
        let joints = trajectory.joints_at(t).expect("joints");
        assert_eq!(robot.branch(&joints), branch, "branch change at {t} s");
        let step = joints.iter().zip(&previous).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(step < 0.02, "jump of {step} rad at {t} s");
        previous = joints;
        t += dt;
    }
    let usage = sampled_speed_use(&trajectory, 1e-3);
    assert!(usage.iter().all(|&u| u <= 1.0 + 1e-9), "{usage:?}");
}

/// A cylinder of radius `r` along the passes' axis (base y), its top at the panel's height:
/// the surface a followed raster is bent onto.
fn cylinder(r: f64) -> impl Fn(f64, f64) -> (f64, Vector3<f64>) {
    move |x: f64, _y: f64| {
        let u = (x - 1.3) / r;
        (0.5 + r * (1.0 - u * u).sqrt() - r, Vector3::new(u, 0.0, (1.0 - u * u).sqrt()))
    }
}

#[test]
fn a_raster_bent_onto_a_surface_keeps_the_standoff_along_its_normal_and_runs_as_one_move_per_pass() {
    // Passes along base x over a convex cylinder of 2 m radius: the TCP 0.3 m out along the
    // normal above each planar point, pointing back at it.
    let spec = RasterSpec { base_from_patch: Isometry3::translation(1.3, 0.0, 0.5), size_x_m: 0.6, size_y_m: 0.4, standoff_m: 0.3, line_spacing_m: 0.1, run_up_m: 0.05 };
    let planar = raster(&spec, None).expect("raster");
    let bent = robots::follow_surface(&planar, 0.3, 0.01, cylinder(2.0)).expect("bent");
    for (flat, pass) in planar.passes.iter().zip(&bent.passes) {
        assert_eq!(pass.via.len(), 69, "0.7 m sampled every 10 mm");
        for pose in std::iter::once(&pass.start).chain(&pass.via).chain(std::iter::once(&pass.end)) {
            let axis = pose.rotation * Vector3::z();
            let hit = pose.translation.vector + axis * 0.3;
            let (z, n) = cylinder(2.0)(hit.x, hit.y);
            assert!((hit.z - z).abs() < 1e-9 && (axis + n).norm() < 1e-9, "{hit:?}");
            assert!((hit.y - flat.start.translation.y).abs() < 1e-12);
        }
    }
    // Planned as one move per pass, at rest only at its ends, the point on the surface at
    // the requested speed: the TCP, 0.3 m out on a 2 m radius, runs 2.3 / 2 times faster.
    let robot = Arc::new(irb4600());
    let mut plan = builder(&robot, Tool::spray_nozzle());
    plan_raster(&mut plan, &bent, 0.3, 0.1).expect("plan");
    let trajectory = plan.build();
    assert!(trajectory.warnings().is_empty(), "{:?}", trajectory.warnings());
    let passes: Vec<_> = trajectory.segments().into_iter().filter(|s| matches!(s.role, SegmentRole::Pass(_))).collect();
    assert_eq!(passes.len(), 4);
    let pass = passes[0];
    let tcp = |t: f64| trajectory.sample(t).expect("sample").base_from_tcp;
    let hit = |t: f64| tcp(t).translation.vector + tcp(t).rotation * Vector3::z() * 0.3;
    let mid = pass.start_s + 0.5 * pass.duration_s;
    let speed = (hit(mid + 0.005) - hit(mid - 0.005)).norm() / 0.01;
    assert!((speed - 0.3).abs() < 0.003, "on the surface {speed} m/s");
    let speed = (tcp(mid + 0.005).translation.vector - tcp(mid - 0.005).translation.vector).norm() / 0.01;
    assert!((speed - 0.3 * 2.3 / 2.0).abs() < 0.003, "TCP {speed} m/s");

    // A valley narrower than the stand-off: the poses along its normals cross and fold back.
    let concave = |x: f64, y: f64| {
        let (z, n) = cylinder(0.2)(x, y);
        (1.0 - z, Vector3::new(-n.x, -n.y, n.z))
    };
    let narrow = raster(&RasterSpec { size_x_m: 0.2, ..spec }, None).expect("raster");
    let error = robots::follow_surface(&narrow, 0.3, 0.01, concave).expect_err("folds");
    assert!(error.to_string().contains("fold back"), "{error}");
}
