//! Benchmarks of the ToF camera model.
//!
//! * `acquisition/*`: one 30-frame 640 x 480 acquisition with 2 x 2 sub-rays of a 1 m x 1 m
//!   wavy, partly wet panel at 1 mm cells (1001 x 1001) from 0.4 m, with and without
//!   multipath (target: under 0.5 s with multipath on this two-core machine).
//! * `acquisition/640x480_2x2_4f_sphere_on_post`: one 4-frame capture of the hand–eye
//!   target (a sphere on a post above a plate, primitives only) from 0.45 m, as the
//!   commissioning takes 96 of per camera.
//! * `heightfield_raycast/*`: 100 000 camera rays against the same grid, this crate's tiled
//!   DDA against parry3d-f64's `HeightField` (the alternative the issue asked to measure).

/// The allocator of the `spraycell` binary, so that the figures are its own.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Point3, Vector3};
use sim::surface::SurfaceGrid;
use sim::tof::raycast::Ray;
use sim::tof::rig::look_at;
use sim::tof::{Camera, CameraConfig, Scene, SphereTarget, ThermalState};

fn panel() -> SurfaceGrid {
    let (n, cell) = (1001, 0.001);
    let k = std::f64::consts::TAU / 0.05;
    let heights = (0..n)
        .flat_map(|iy| (0..n).map(move |ix| (0.005 * (k * ix as f64 * cell).sin() * (k * iy as f64 * cell).sin()) as f32))
        .collect();
    SurfaceGrid::new(
        Vector3::new(-0.5, -0.5, 0.0),
        cell,
        n,
        n,
        heights,
        vec![0.4; n * n],
        (0..n * n).map(|i| if (i % n) < n / 2 { 0.0 } else { 0.6 }).collect(),
    )
    .expect("valid grid")
}

fn acquisition(c: &mut Criterion) {
    let grid = panel();
    let scene = Scene::with_surface(&grid);
    let pose = look_at(&Point3::new(0.0, 0.05, 0.4), &Point3::new(0.0, 0.0, 0.0), &Vector3::y()).expect("pose");
    let mut group = c.benchmark_group("acquisition");
    group.sample_size(10);
    for multipath in [true, false] {
        let mut config = CameraConfig::default();
        config.multipath.enabled = multipath;
        let camera = Camera::new(config.clone(), 1).expect("camera");
        let thermal = ThermalState::calibrated(&config.systematic);
        let name = if multipath { "640x480_2x2_30f_multipath" } else { "640x480_2x2_30f_no_multipath" };
        group.bench_function(name, |b| {
            b.iter(|| camera.acquire(&scene, &pose, 30, &thermal, 7).expect("acquisition"))
        });
        if multipath {
            // One frame: the rendering shared by all frames, without the per-frame noise.
            group.bench_function("640x480_2x2_1f_multipath", |b| {
                b.iter(|| camera.acquire(&scene, &pose, 1, &thermal, 7).expect("acquisition"))
            });
        }
    }
    let target = SphereTarget::on_post(Isometry3::translation(0.0, 0.0, 0.0)).expect("target");
    let mut scene = Scene::new();
    scene.extend(target.objects()).expect("valid target");
    let eye = Point3::new(0.12, -0.08, 0.2 + 0.45);
    let pose = look_at(&eye, &target.centres_world_m[0], &Vector3::y()).expect("pose");
    let config = CameraConfig::default();
    let camera = Camera::new(config.clone(), 1).expect("camera");
    let thermal = ThermalState::calibrated(&config.systematic);
    group.bench_function("640x480_2x2_4f_sphere_on_post", |b| {
        b.iter(|| camera.acquire(&scene, &pose, 4, &thermal, 7).expect("acquisition"))
    });
    group.finish();
}

fn heightfield_raycast(c: &mut Criterion) {
    let grid = panel();
    let index = grid.ray_index();
    // Off the grid lines: a ray running exactly along a cell edge is a degenerate case that
    // parry's traversal misses (this crate's does not).
    let eye = Point3::new(0.000_31, 0.050_37, 0.4);
    let rays: Vec<Ray> = (0..100_000)
        .map(|i| {
            let (u, v) = ((i % 400) as f64 / 400.0 - 0.5, (i / 400) as f64 / 250.0 - 0.5);
            Ray {
                origin: eye,
                dir: Vector3::new(1.2 * u, 0.9 * v, -1.0).normalize(),
            }
        })
        .collect();
    // parry's heightfield: local x along columns, z along rows, y up, centred on the origin.
    let (nx, ny, cell) = (grid.nx, grid.ny, grid.cell_m);
    let heights = parry3d_f64::utils::Array2::from_fn(ny, nx, |i, j| f64::from(grid.height_m[i * nx + j]));
    let scale = parry3d_f64::math::Vector::new((nx - 1) as f64 * cell, 1.0, (ny - 1) as f64 * cell);
    let parry_hf = parry3d_f64::shape::HeightField::new(heights, scale);
    let centre = grid.origin_m + Vector3::new(scale.x / 2.0, scale.z / 2.0, 0.0);
    let to_parry = |v: Vector3<f64>| parry3d_f64::math::Vector::new(v.x, v.z, v.y);
    let parry_rays: Vec<parry3d_f64::query::Ray> = rays
        .iter()
        .map(|r| parry3d_f64::query::Ray::new(to_parry(r.origin.coords - centre), to_parry(r.dir)))
        .collect();
    // Both must agree before their speeds are compared. parry splits every quad along one
    // diagonal and our grid alternates them, so on half the quads the two piecewise-planar
    // surfaces differ by up to the curvature of a cell (tens of micrometres on this panel).
    use parry3d_f64::query::RayCast;
    for (r, pr) in rays.iter().zip(&parry_rays).step_by(97) {
        let ours = index.cast(r, 10.0).map(|h| h.range_m);
        let theirs = parry_hf.cast_local_ray(pr, 10.0, true);
        match (ours, theirs) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-4, "{a} vs {b}"),
            (a, b) => assert_eq!(a.is_some(), b.is_some(), "{a:?} vs {b:?}"),
        }
    }
    let mut group = c.benchmark_group("heightfield_raycast_100k");
    group.sample_size(10);
    group.bench_function("tiled_dda", |b| {
        b.iter(|| rays.iter().filter_map(|r| index.cast(r, 10.0)).count())
    });
    group.bench_function("parry_heightfield", |b| {
        b.iter(|| parry_rays.iter().filter_map(|r| parry_hf.cast_local_ray(r, 10.0, true)).count())
    });
    group.finish();
}

criterion_group!(benches, acquisition, heightfield_raycast);
criterion_main!(benches);
