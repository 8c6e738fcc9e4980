//! Clearance of links and tool against obstacles.

use std::sync::Arc;

use nalgebra::{Isometry3, Vector3};
use robots::motion::SegmentRole;
use robots::{CollisionModel, Geometry, MotionLimits, Obstacles, Robot, Shape, Tool, TrajectoryBuilder};

use crate::irb4600;

#[test]
fn nozzle_to_wall_distance_is_exact() {
    let robot = irb4600();
    let model = CollisionModel::new(&robot, &Tool::spray_nozzle());
    // At zero tool0 is at (1.27, 0, 1.57) pointing along +x; the nozzle ends 0.25 m further.
    let mut obstacles = Obstacles::new();
    obstacles.add_box("wall", Isometry3::translation(1.27 + 0.25 + 0.1 + 0.5, 0.0, 1.57), Vector3::new(1.0, 1.0, 1.0));
    let clearance = model.clearance(&robot, &[0.0; 6], &obstacles).expect("query").expect("pairs");
    assert_eq!(clearance.body, "spray_nozzle");
    assert_eq!(clearance.obstacle, "wall");
    assert!((clearance.distance_m - 0.1).abs() < 1e-9, "{clearance:?}");
    // Allowing the contact leaves the next closest body (the flange disk of link_6, 0.25 m
    // behind the nozzle tip).
    let mut allowed = model.clone();
    allowed.allow_contact("spray_nozzle", "wall");
    let next = allowed.clearance(&robot, &[0.0; 6], &obstacles).expect("query").expect("pairs");
    assert_eq!(next.body, "link_6");
    assert!((next.distance_m - 0.35).abs() < 1e-9, "{next:?}");
}

#[test]
fn base_is_not_checked_and_the_column_clears_the_floor() {
    let robot = irb4600();
    let model = CollisionModel::new(&robot, &Tool::bare_flange());
    let mut obstacles = Obstacles::new();
    obstacles
        .add("floor", &Geometry::new(Isometry3::translation(0.0, 0.0, -0.05), Shape::Box { size_m: Vector3::new(10.0, 10.0, 0.1) }));
    let clearance = model.clearance(&robot, &[0.0; 6], &obstacles).expect("query").expect("pairs");
    // The link_1 column starts 0.2 m above the floor (its collision cylinder: z 0.205 m).
    assert_eq!(clearance.body, "link_1");
    assert!((clearance.distance_m - 0.205).abs() < 1e-9, "{clearance:?}");
}

/// The bundled URDF with link_3's collision box (0.42 x 0.3 x 0.36 m) given as the 0.1 m
/// cube fixture scaled to the same size.
fn irb4600_with_a_mesh_link(dir: &std::path::Path) -> Robot {
    let cube = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fake_pkg/meshes/arm.stl");
    let box_ = r#"<box size="0.42 0.3 0.36"/>"#;
    assert_eq!(robots::IRB4600_60_205_URDF.matches(box_).count(), 1);
    let urdf = robots::IRB4600_60_205_URDF.replace(box_, &format!(r#"<mesh filename="{}" scale="4.2 3 3.6"/>"#, cube.display()));
    let path = dir.join("irb4600_mesh_link_3.urdf");
    std::fs::write(&path, urdf).expect("write the urdf");
    Robot::from_urdf_file(&path).expect("loads")
}

#[test]
fn a_mesh_link_is_checked_as_the_shape_it_encloses() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (primitive, meshed) = (irb4600(), irb4600_with_a_mesh_link(dir.path()));
    let mut obstacles = Obstacles::new();
    obstacles.add("floor", &Geometry::new(Isometry3::translation(0.0, 0.0, -0.05), Shape::Box { size_m: Vector3::new(10.0, 10.0, 0.1) }));
    obstacles.add_box("wall", Isometry3::translation(1.6, 0.0, 1.0), Vector3::new(0.2, 3.0, 3.0));
    let (a, b) = (CollisionModel::new(&primitive, &Tool::bare_flange()), CollisionModel::new(&meshed, &Tool::bare_flange()));
    let mut rng = crate::rng(3);
    let mut link_3_closest = 0;
    for _ in 0..40 {
        let joints = crate::random_joints(&primitive, &mut rng);
        let (ca, cb) = (a.clearance(&primitive, &joints, &obstacles).expect("query"), b.clearance(&meshed, &joints, &obstacles).expect("query"));
        let (ca, cb) = (ca.expect("pairs"), cb.expect("pairs"));
        assert_eq!(ca.body, cb.body, "{joints:?}");
        assert!((ca.distance_m - cb.distance_m).abs() < 1e-6, "{joints:?}: {ca:?} vs {cb:?}");
        link_3_closest += usize::from(ca.body == "link_3");
    }
    assert!(link_3_closest > 0, "no configuration put link_3 closest: the test compares nothing");
    // As an obstacle, a mesh is its hull too.
    let link_3 = &meshed.chain().frames()[meshed.chain().frame_index("link_3").expect("link_3")].collision[0];
    assert!(matches!(link_3.shape, Shape::Mesh { .. }), "{link_3:?}");
    let mut as_mesh = Obstacles::new();
    as_mesh.add("block", &Geometry::new(Isometry3::translation(2.0, 0.0, 0.5), link_3.shape.clone()));
    let mut as_box = Obstacles::new();
    as_box.add_box("block", Isometry3::translation(2.0, 0.0, 0.5), Vector3::new(0.42, 0.3, 0.36));
    let model = CollisionModel::new(&primitive, &Tool::spray_nozzle());
    let (m, x) = (model.clearance(&primitive, &[0.0; 6], &as_mesh).expect("query").expect("pairs"), model.clearance(&primitive, &[0.0; 6], &as_box).expect("query").expect("pairs"));
    assert!((m.distance_m - x.distance_m).abs() < 1e-6, "{m:?} vs {x:?}");
}

#[test]
fn trajectory_clearance_finds_the_closest_approach() {
    let robot = Arc::new(irb4600());
    let model = CollisionModel::new(&robot, &Tool::spray_nozzle());
    let mut obstacles = Obstacles::new();
    obstacles.add_box("wall", Isometry3::translation(2.3, 0.0, 1.57), Vector3::new(0.4, 2.0, 2.0));
    let mut plan = TrajectoryBuilder::new(robot.clone(), Tool::spray_nozzle(), [-0.6, 0.0, 0.0, 0.0, 0.0, 0.0], MotionLimits::default()).expect("builder");
    plan.joint_move([0.6, 0.0, 0.0, 0.0, 0.0, 0.0], SegmentRole::Transit).expect("move");
    let trajectory = plan.build();
    let along = model.trajectory_clearance(&trajectory, &obstacles, 0.005).expect("query").expect("pairs");
    // Swinging joint 1 through zero, the nozzle is closest to the wall at j1 = 0, mid-move:
    // wall face at x 2.1, nozzle tip at x 1.52.
    // (The end disk rim makes it 0.4 mm closer a few milliradians either side of zero.)
    assert!((along.clearance.distance_m - (2.1 - 1.52)).abs() < 1e-3, "{along:?}");
    assert!((along.time_s - trajectory.duration_s() / 2.0).abs() < 0.02, "{along:?}");
    assert!(model.trajectory_clearance(&trajectory, &obstacles, 0.0).is_err());
}

#[test]
fn the_camera_housings_are_a_body_on_tool0() {
    let robot = irb4600();
    let rig = robots::CameraRig::four_around_tool();
    // A ball of 10 mm radius on cam0's optical axis, 50 mm in front of its housing's face.
    let base_from_tool0 = robot.base_from_tool0(&[0.0; 6]);
    let centre = base_from_tool0 * rig.cameras[0].tool0_from_camera * nalgebra::Point3::new(0.0, 0.0, 0.05);
    let mut obstacles = Obstacles::new();
    obstacles.add("ball", &Geometry::new(Isometry3::translation(centre.x, centre.y, centre.z), Shape::Sphere { radius_m: 0.01 }));
    let mut model = CollisionModel::new(&robot, &Tool::bare_flange());
    let without = model.clearance(&robot, &[0.0; 6], &obstacles).expect("query").expect("pairs");
    assert_ne!(without.body, "camera_rig");
    model.attach(&robot, "camera_rig", &rig.collision());
    let with = model.clearance(&robot, &[0.0; 6], &obstacles).expect("query").expect("pairs");
    assert_eq!(with.body, "camera_rig");
    assert!((with.distance_m - 0.04).abs() < 1e-9, "{with:?}");
}
