//! Benchmarks of the commissioning's per-view work on a hand–eye capture (96 views per
//! camera): the sphere fit of one view's blob (RANSAC, 4000 hypotheses, then Gauss–Newton)
//! and the unprojection of one 640 x 480 depth image.

use criterion::{Criterion, criterion_group, criterion_main};
use gfs::camera::Intrinsics;
use gfs::cloud::OrganizedCloud;
use gfs::image::Image;
use gfs::sphere::fit_sphere;
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The allocator of the `gfs` and `spraycell` binaries, so that the figures are theirs.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The camera-facing cap of the 40 mm target sphere at 0.45 m as a ToF camera sees it
/// (0.3 mm noise, about the pixel count of a view), with a few pixels of the post mixed in.
fn sphere_blob() -> Vec<Point3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let noise = Normal::new(0.0, 0.3e-3).expect("normal");
    let centre = Point3::new(0.01, -0.02, 0.45);
    let mut points: Vec<Point3<f64>> = (0..6000)
        .map(|_| {
            let d = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), -rng.random_range(0.3..1.0)).normalize();
            centre + d * (0.04 + noise.sample(&mut rng))
        })
        .collect();
    points.extend((0..200).map(|_| Point3::new(0.01 + rng.random_range(-0.005..0.005), -0.02 + 0.04 + rng.random_range(0.0..0.02), 0.45)));
    points
}

fn calibration(c: &mut Criterion) {
    let mut group = c.benchmark_group("calibration");
    group.sample_size(20);
    let blob = sphere_blob();
    group.bench_function("fit_sphere_6200_points", |b| b.iter(|| fit_sphere(&blob, 0.04, 1.5e-3, 2000, 11).expect("fit")));
    // A camera's meta.json as the driver writes it (Helios2-like lens).
    let meta = r#"{"width": 640, "height": 480, "fx": 466.0, "fy": 466.0, "cx": 319.5, "cy": 239.5,
        "distortion": [-0.08, 0.02, 0.0007, -0.0004, -0.01]}"#;
    let k = Intrinsics::from_json_str(meta).expect("valid intrinsics");
    let depth = Image::filled(640, 480, 0.45f32);
    group.bench_function("unproject_640x480", |b| b.iter(|| OrganizedCloud::from_depth(&depth, &k).expect("sizes agree")));
    group.finish();
}

criterion_group!(benches, calibration);
criterion_main!(benches);
