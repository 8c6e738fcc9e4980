//! Benchmarks of GFS part 1 (issue targets on the project's 2-core machine):
//! the thickness evaluation of one 640 x 480 view (< 50 ms), the fusion of 8 poses x 4
//! cameras plus the check (< 0.5 s), and signed distances of 1 M points to a 100 k-triangle
//! mesh (compared with Open3D by `compare_open3d.py` beside this file).

use criterion::{Criterion, criterion_group, criterion_main};
use gfs::acquisition::{AcquisitionConfig, AveragedFrame, acquire};
use gfs::camera::{BrownConrady, Intrinsics};
use gfs::deposition::{DepositionRelation, NozzleLimits};
use gfs::design::DesignMesh;
use gfs::design_grid::DesignGrid;
use gfs::frame::RawFrame;
use gfs::fusion::{FusionConfig, fuse};
use gfs::georef::{CameraModel, GeoView, ViewConditions, georeference};
use gfs::image::Image;
use gfs::thickness::{ThicknessConfig, check_deviation};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The allocator of the `gfs` and `spraycell` binaries, so that the figures are theirs.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Helios2-like intrinsics: 640 x 480, 69 deg horizontal field of view.
fn intrinsics() -> Intrinsics {
    Intrinsics {
        width: 640,
        height: 480,
        fx: 466.0,
        fy: 466.0,
        cx: 319.5,
        cy: 239.5,
        distortion: BrownConrady { k1: -0.08, k2: 0.02, p1: 0.0, p2: 0.0, k3: 0.0 },
    }
}

/// A 1 m x 1 m panel at z = 0.5 m, 41 x 41 vertices.
fn panel() -> DesignMesh {
    let n = 41;
    let v = (0..n * n)
        .map(|i| Point3::new(0.8 + (i % n) as f64 / 40.0, -0.5 + (i / n) as f64 / 40.0, 0.5))
        .collect();
    let mut t = Vec::new();
    for r in 0..n - 1 {
        for c in 0..n - 1 {
            let i = (r * n + c) as u32;
            t.push([i, i + 1, i + n as u32 + 1]);
            t.push([i, i + n as u32 + 1, i + n as u32]);
        }
    }
    DesignMesh::new(v, t, "panel").expect("panel")
}

/// A view straight down (tilted by `tilt`) at 0.4 m onto the panel with 1 mm of layer.
fn view(camera: &CameraModel, x: f64, y: f64, tilt: f64, seed: u64) -> GeoView {
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI + tilt);
    let base_from_camera = Isometry3::from_parts(
        Translation3::from(Point3::new(x, y, 0.5).coords - rotation * Vector3::z() * 0.4),
        rotation,
    );
    let base_from_tool0 = base_from_camera * camera.tool0_from_camera.inverse();
    let k = &camera.intrinsics;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let origin = base_from_camera.translation.vector;
    let depth: Vec<f32> = (0..k.width * k.height)
        .map(|i| {
            let ray_camera = k.pixel_ray((i % k.width) as f64, (i / k.width) as f64).expect("ray").into_inner();
            let ray = base_from_camera.rotation * ray_camera;
            let s = (0.501 - origin.z) / ray.z;
            (s * ray_camera.z + rng.random_range(-3e-4..3e-4)) as f32
        })
        .collect();
    let frame = AveragedFrame::from_depth(Image::new(k.width, k.height, depth).expect("size"), 0.2e-3, None);
    georeference(camera, &frame, &base_from_tool0, &ViewConditions::default()).expect("georef")
}

fn thickness_config() -> ThicknessConfig {
    ThicknessConfig { low_m: -2e-3, high_m: 3e-3, target_m: None, min_region_area_m2: 0.01, correction_reach_m: 0.0, nozzle: NozzleLimits::default() }
}

fn bench_thickness(c: &mut Criterion) {
    let grid = DesignGrid::new(&panel(), 2e-3).expect("grid");
    let camera = CameraModel::new("cam0", intrinsics(), Isometry3::translation(0.05, 0.0, 0.1)).expect("camera");
    let relation = DepositionRelation::default();
    // One view: georeference an averaged 640 x 480 frame, fuse, check.
    let k = intrinsics();
    let probe = view(&camera, 1.3, 0.0, 0.1, 1);
    let frame = AveragedFrame::from_depth(
        Image::new(k.width, k.height, vec![0.4f32; k.width * k.height]).expect("size"),
        0.2e-3,
        None,
    );
    let pose = Isometry3::from_parts(Translation3::new(1.3, 0.0, 1.001), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
    assert!(probe.valid_count() > 300_000);
    c.bench_function("thickness_one_view_640x480", |b| {
        b.iter(|| {
            let view = georeference(&camera, &frame, &pose, &ViewConditions::default()).expect("georef");
            let fused = fuse(&grid, std::slice::from_ref(&view), &FusionConfig::default()).expect("fuse");
            check_deviation(&grid, &fused, &thickness_config(), &relation).expect("check")
        })
    });
    // 8 poses x 4 cameras: fuse 32 georeferenced views and check.
    let views: Vec<GeoView> = (0..32)
        .map(|k| view(&camera, 1.05 + 0.5 * ((k % 8) % 4) as f64 / 3.0 * 0.9, -0.3 + 0.6 * ((k % 8) / 4) as f64, 0.2 * ((k / 8) as f64 - 1.5), k as u64))
        .collect();
    let mut group = c.benchmark_group("fusion");
    group.sample_size(10);
    group.bench_function("fuse_8_poses_x_4_cameras_and_check", |b| {
        b.iter(|| {
            let fused = fuse(&grid, &views, &FusionConfig { wet: true, ..FusionConfig::default() }).expect("fuse");
            check_deviation(&grid, &fused, &thickness_config(), &relation).expect("check")
        })
    });
    group.bench_function("georeference_one_view_640x480", |b| {
        b.iter(|| georeference(&camera, &frame, &pose, &ViewConditions::default()).expect("georef"))
    });
    // Averaging 30 raw frames of one camera (the study's acquisition).
    let raw: Vec<RawFrame> = (0..30)
        .map(|s| {
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            let counts = (0..k.width * k.height).map(|_| 1600 + rng.random_range(0..8u16)).collect();
            RawFrame::new(
                Image::new(k.width, k.height, counts).expect("size"),
                Image::filled(k.width, k.height, 1000),
                Image::filled(k.width, k.height, 500),
                0.25e-3,
                0.0,
            )
            .expect("frame")
        })
        .collect();
    group.bench_function("acquire_30_frames_640x480", |b| b.iter(|| acquire(&raw, &k, &AcquisitionConfig::default()).expect("acquire")));
    group.finish();
}

/// A closed bumpy sphere of about 100 k triangles: radius `0.5 (1 + 0.05 sin(5 theta)
/// cos(7 phi))` on a 159 x 318 latitude-longitude grid plus two poles (100 488 triangles).
/// `compare_open3d.py` builds the same mesh.
pub fn bumpy_sphere() -> DesignMesh {
    let (n_lat, n_lon) = (159usize, 318usize);
    let radius = |theta: f64, phi: f64| 0.5 * (1.0 + 0.05 * (5.0 * theta).sin() * (7.0 * phi).cos());
    let mut v = vec![Point3::new(0.0, 0.0, radius(0.0, 0.0))];
    for i in 1..n_lat {
        let theta = std::f64::consts::PI * i as f64 / n_lat as f64;
        for j in 0..n_lon {
            let phi = std::f64::consts::TAU * j as f64 / n_lon as f64;
            let r = radius(theta, phi);
            v.push(Point3::new(r * theta.sin() * phi.cos(), r * theta.sin() * phi.sin(), r * theta.cos()));
        }
    }
    v.push(Point3::new(0.0, 0.0, -radius(std::f64::consts::PI, 0.0)));
    let south = (v.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * n_lon + j % n_lon) as u32;
    let mut t = Vec::new();
    for j in 0..n_lon {
        t.push([0, ring(1, j), ring(1, j + 1)]);
        t.push([south, ring(n_lat - 1, j + 1), ring(n_lat - 1, j)]);
    }
    for i in 1..n_lat - 1 {
        for j in 0..n_lon {
            t.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            t.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
    }
    DesignMesh::new(v, t, "bumpy sphere").expect("valid sphere")
}

fn bench_distance(c: &mut Criterion) {
    let mesh = bumpy_sphere();
    assert!(mesh.triangles().len() > 100_000);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    // As scan points are: within 4 cm of the surface.
    let near: Vec<Point3<f64>> = (0..1_000_000)
        .map(|_| {
            let d = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)).normalize();
            Point3::from(d * (0.5 + rng.random_range(-0.04..0.04)))
        })
        .collect();
    // Anywhere in the bounding box, half of them deep inside the closed surface, where
    // every triangle is nearly equally far and no hierarchy prunes well.
    let anywhere: Vec<Point3<f64>> = (0..100_000)
        .map(|_| Point3::new(rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6)))
        .collect();
    let mut group = c.benchmark_group("signed_distance");
    group.sample_size(10);
    group.bench_function("build_bvh_100k_triangles", |b| b.iter(bumpy_sphere));
    group.bench_function("1M_points_near_surface_100k_triangles", |b| b.iter(|| mesh.signed_distances(&near)));
    group.bench_function("100k_points_in_box_100k_triangles", |b| b.iter(|| mesh.signed_distances(&anywhere)));
    group.finish();
}

criterion_group!(benches, bench_thickness, bench_distance);
criterion_main!(benches);
