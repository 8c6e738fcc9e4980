//! URDF loading: the bundled file, error cases (fixtures in `tests/data/`), mesh resolution.

use std::path::{Path, PathBuf};

use robots::{Chain, JointKind, MissingMeshes, Shape, UrdfError, UrdfOptions};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

/// Loads a fixture that must fail and returns the message, which must name the file.
fn error_of(name: &str) -> String {
    let path = data(name);
    let error = Chain::from_urdf_file(&path).expect_err(name);
    let message = error.to_string();
    assert!(message.starts_with(&path.display().to_string()), "message does not name the file: {message}");
    message
}

#[test]
fn bundled_file_loads_from_disk_like_the_embedded_copy() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/irb4600_60_205.urdf");
    let from_file = Chain::from_urdf_file(&path).expect("bundled urdf");
    let embedded = Chain::from_urdf_str(robots::IRB4600_60_205_URDF).expect("embedded urdf");
    assert_eq!(from_file, embedded);
    assert_eq!(from_file.dof(), 6);
    assert!(from_file.joints().iter().all(|j| j.kind == JointKind::Revolute));
    let limits = from_file.joint_limits();
    assert!((limits[1].lower.to_degrees() + 90.0).abs() < 1e-9 && (limits[1].upper.to_degrees() - 150.0).abs() < 1e-9);
    assert!((limits[5].velocity.to_degrees() - 360.0).abs() < 1e-9);
    // link_1 .. link_6 have collision geometry.
    assert!(from_file.frames()[1..7].iter().all(|f| !f.collision.is_empty()));
}

#[test]
fn branching_tree_is_refused() {
    let message = error_of("branching.urdf");
    assert!(message.contains("link 'base'") && message.contains("branches"), "{message}");
}

#[test]
fn missing_parent_is_refused() {
    let message = error_of("missing_parent.urdf");
    assert!(message.contains("joint 'j_b'") && message.contains("parent link 'ghost' is not defined"), "{message}");
}

#[test]
fn second_parent_loop_is_refused() {
    let message = error_of("loop.urdf");
    assert!(message.contains("joint 'j_loop'") && message.contains("loop"), "{message}");
}

#[test]
fn cycle_without_root_is_refused() {
    let message = error_of("cycle.urdf");
    assert!(message.contains("loop") && message.contains("no root"), "{message}");
}

#[test]
fn unsupported_and_unknown_joint_types_are_refused() {
    let message = error_of("floating_joint.urdf");
    assert!(message.contains("joint 'j_free'") && message.contains("unsupported joint type 'floating'"), "{message}");
    let message = error_of("unknown_joint_type.urdf");
    assert!(message.contains("invalid urdf") && message.contains("helical"), "{message}");
}

#[test]
fn revolute_joint_without_limit_is_refused() {
    let message = error_of("revolute_without_limit.urdf");
    assert!(message.contains("joint 'j_nolimit' <limit>") && message.contains("velocity"), "{message}");
}

#[test]
fn malformed_xml_is_refused() {
    let message = error_of("malformed.urdf");
    assert!(message.contains("invalid urdf"), "{message}");
}

#[test]
fn xacro_files_are_refused_with_the_expansion_command() {
    for name in ["arm.urdf.xacro", "xacro_in_disguise.urdf"] {
        let message = error_of(name);
        assert!(message.contains("xacro in.urdf.xacro > out.urdf") && message.contains("pip install xacro"), "{message}");
    }
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let error = Chain::from_urdf_file(data("no_such.urdf")).expect_err("missing");
    assert!(matches!(error, UrdfError::Io { .. }));
    assert!(error.to_string().contains("no_such.urdf"));
}

#[test]
fn package_and_relative_meshes_resolve_without_ros() {
    let expected = data("fake_pkg/meshes/arm.stl");
    for name in ["fake_pkg/urdf/with_mesh.urdf", "fake_pkg/urdf/relative_mesh.urdf"] {
        let options = UrdfOptions { package_dirs: Vec::new(), ..UrdfOptions::default() };
        let chain = Chain::from_urdf_file_with(data(name), &options).expect(name);
        let arm = &chain.frames()[chain.frame_index("arm").expect("arm")];
        let Shape::Mesh { path, hull, .. } = &arm.collision[0].shape else {
            panic!("first collision of {name} is not the mesh");
        };
        assert_eq!(std::fs::canonicalize(path).expect("exists"), std::fs::canonicalize(&expected).expect("fixture"));
        // The fixture is a 0.1 m cube of 12 triangles: its hull is its 8 corners.
        assert_eq!(hull.vertices().len(), 8, "{hull:?}");
        assert!(hull.vertices().iter().all(|p| p.coords.iter().all(|v| (v.abs() - 0.05).abs() < 1e-7)), "{:?}", hull.vertices());
        // The continuous joint loads as revolute without position limits.
        assert!(chain.joints()[0].limits.lower.is_infinite());
    }
}

#[test]
fn missing_mesh_is_an_error_or_a_recorded_skip() {
    let path = data("fake_pkg/urdf/missing_mesh.urdf");
    let options = UrdfOptions { package_dirs: Vec::new(), ..UrdfOptions::default() };
    let message = Chain::from_urdf_file_with(&path, &options).expect_err("missing mesh").to_string();
    assert!(message.contains("link 'arm'") && message.contains("package://absent_pkg/meshes/arm.stl") && message.contains("searched"), "{message}");
    let skip = UrdfOptions { missing_meshes: MissingMeshes::Skip, ..options };
    let chain = Chain::from_urdf_file_with(&path, &skip).expect("skip");
    assert_eq!(chain.skipped_meshes().len(), 1);
    let arm = &chain.frames()[chain.frame_index("arm").expect("arm")];
    assert_eq!(arm.collision.len(), 1, "the box stays, the mesh is skipped");
}

/// A URDF in `dir` whose one link's collision is the mesh `mesh` (written as given), with
/// `scale`; returns its path.
fn urdf_with_mesh(dir: &Path, mesh: &str, scale: &str) -> PathBuf {
    let path = dir.join("meshy.urdf");
    let urdf = format!(
        r#"<?xml version="1.0"?>
<robot name="meshy">
  <link name="base"/>
  <link name="arm"><collision><geometry><mesh filename="{mesh}" scale="{scale}"/></geometry></collision></link>
  <joint name="j1" type="continuous"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/><limit effort="0" velocity="2"/></joint>
</robot>"#
    );
    std::fs::write(&path, urdf).expect("write the urdf");
    path
}

#[test]
fn a_collision_mesh_is_read_as_its_scaled_hull() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cube = data("fake_pkg/meshes/arm.stl");
    let chain = Chain::from_urdf_file(urdf_with_mesh(dir.path(), &cube.display().to_string(), "2 1 0.5")).expect("loads");
    let arm = &chain.frames()[chain.frame_index("arm").expect("arm")];
    let Shape::Mesh { hull, scale, .. } = &arm.collision[0].shape else { panic!("not a mesh") };
    assert_eq!(scale.as_slice(), [2.0, 1.0, 0.5]);
    let extent = |axis: usize| {
        let values = hull.vertices().iter().map(|p| p[axis]);
        values.clone().fold(f64::NEG_INFINITY, f64::max) - values.fold(f64::INFINITY, f64::min)
    };
    assert!((extent(0) - 0.2).abs() < 1e-7 && (extent(1) - 0.1).abs() < 1e-7 && (extent(2) - 0.05).abs() < 1e-7);
    // The same cube as OBJ.
    let obj = dir.path().join("cube.obj");
    let mut text = String::new();
    for x in [-0.05, 0.05] {
        for y in [-0.05, 0.05] {
            for z in [-0.05, 0.05] {
                text.push_str(&format!("v {x} {y} {z}\n"));
            }
        }
    }
    text.push_str("f 1 2 4 3\nf 5 6 8 7\nf 1 2 6 5\nf 3 4 8 7\nf 1 3 7 5\nf 2 4 8 6\n");
    std::fs::write(&obj, text).expect("write the obj");
    let chain = Chain::from_urdf_file(urdf_with_mesh(dir.path(), "cube.obj", "1 1 1")).expect("obj loads");
    let arm = &chain.frames()[chain.frame_index("arm").expect("arm")];
    let Shape::Mesh { hull, .. } = &arm.collision[0].shape else { panic!("not a mesh") };
    assert_eq!(hull.vertices().len(), 8);
}

#[test]
fn an_unusable_collision_mesh_is_an_error_naming_the_link_and_the_mesh() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases = [
        ("empty.stl", "solid empty\nendsolid empty\n", "has no vertices"),
        ("broken.stl", "solid x\n facet normal 0 0 1\n outer loop\n vertex 0 0\n", "is not a valid STL file"),
        ("flat.stl", "solid f\n facet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1 0 0\n vertex 0 1 0\n endloop\n endfacet\nendsolid f\n", "span no volume"),
        ("arm.dae", "<COLLADA/>", "is not an STL or OBJ file"),
    ];
    for (name, content, expected) in cases {
        std::fs::write(dir.path().join(name), content).expect("write the mesh");
        let urdf = urdf_with_mesh(dir.path(), name, "1 1 1");
        let error = Chain::from_urdf_file(&urdf).expect_err(name);
        assert!(matches!(error, UrdfError::MeshUnusable { .. }), "{name}: {error:?}");
        let message = error.to_string();
        assert!(message.starts_with(&urdf.display().to_string()) && message.contains("link 'arm'") && message.contains(name), "{message}");
        assert!(message.contains(expected), "{name}: {message}");
    }
}
