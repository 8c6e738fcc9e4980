//! One 640×480 scan through the surface check: features at the working radius (15 mm),
//! prediction and post-processing; the features at all 13 study radii in one call; and
//! training the forest, as commissioning does for each classifier.
//!
//! The scan is a synthetic panel at 0.4 m (Helios2-like intrinsics, fx = 466 px, so
//! 0.86 mm per pixel): half smooth with 0.1 mm noise, half with a 1 mm bumpy texture.
//! The forest is trained in the set-up on a smaller scan with the default search space's
//! largest trees (64 trees, depth 16 cap) so the prediction cost is not flattered.
//!
//! Measured twice: in **CPU time of the whole process** (all threads,
//! `cpu_time::ProcessTime`; group `surface_quality_640x480`) and in wall time (criterion's
//! default; group `surface_quality_640x480_wall`, the figure the target is set
//! in). The development machines are shared, and a busy machine inflates wall time
//! several-fold while CPU time stays about put, so compare CPU times across runs. Run it
//! twice:
//! `RAYON_NUM_THREADS=1 cargo bench -p gfs --bench surface_quality` gives the work per
//! image (1 thread: CPU time = the wall time on one idle core), and with 2 threads the
//! difference is the cost of parallelism (rayon's idle workers spin briefly before
//! sleeping, which counts as CPU time too). On 2 idle cores the wall time is about the
//! 1-thread CPU figure over 2, every stage being parallel.

use std::sync::LazyLock;
use std::time::Duration;

/// The allocator of the `gfs` and `spraycell` binaries, so that the figures are theirs.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use cpu_time::ProcessTime;
use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gfs::camera::{BrownConrady, Intrinsics};
use gfs::cloud::OrganizedCloud;
use gfs::features::radii::study_radii_m;
use gfs::features::{Method, SurfaceScan, compute_features, feature_names};
use gfs::forest::{ForestParams, MaxFeatures, RandomForest};
use gfs::image::Image;
use gfs::model_file::{MODEL_FORMAT, MODEL_VERSION, SurfaceModel};
use gfs::quality::{QualityOptions, postprocess, predict_probabilities};
use gfs::steps::CheckedStep;
use nalgebra::Point3;

fn scan(width: usize, height: usize) -> (OrganizedCloud, Image<f32>, Image<u8>, Intrinsics) {
    let k = Intrinsics {
        width,
        height,
        fx: 466.0 * width as f64 / 640.0,
        fy: 466.0 * width as f64 / 640.0,
        cx: width as f64 / 2.0,
        cy: height as f64 / 2.0,
        distortion: BrownConrady::default(),
    };
    let mut points = Vec::new();
    let mut reflectance = Vec::new();
    let mut labels = Vec::new();
    let mut state = 12345u64;
    let mut noise = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 33) as f64 / (1u64 << 31) as f64) - 1.0
    };
    for v in 0..height {
        for u in 0..width {
            let (dx, dy) = ((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy);
            let (x, y) = (0.4 * dx, 0.4 * dy);
            let bad = x > 0.02 * (y / 0.03).sin();
            let z = 0.4 + 1e-4 * noise() + if bad { 1e-3 * (x / 3e-3).sin() * (y / 4e-3).cos() } else { 0.0 };
            points.push(Point3::new((z * dx) as f32, (z * dy) as f32, z as f32));
            reflectance.push((if bad { 0.35 } else { 0.45 } + 0.05 * noise()) as f32);
            labels.push(if bad { 1u8 } else { 0u8 });
        }
    }
    (OrganizedCloud { width, height, points }, Image { width, height, data: reflectance }, Image { width, height, data: labels }, k)
}

/// The first 13 features of the smaller scan's pixels (rows × 13) and their labels: the
/// training set of the benchmark's forest.
fn training_rows(radius_m: f64) -> (Vec<f32>, Vec<u8>) {
    let (cloud, refl, labels, k) = scan(320, 240);
    let s = SurfaceScan { cloud_in_camera: &cloud, reflectance: &refl, intrinsics: &k, world_from_camera: None };
    let f = compute_features(&s, &[radius_m], Method::Fast).expect("features").remove(0);
    let rows: Vec<usize> = (0..f.width * f.height).filter(|&i| f.pixel(i).iter().all(|v| v.is_finite())).collect();
    let x: Vec<f32> = rows.iter().flat_map(|&i| (0..SELECTED).map(move |c| (i, c))).map(|(i, c)| f.pixel(i)[c]).collect();
    let y: Vec<u8> = rows.iter().map(|&i| labels.data[i]).collect();
    (x, y)
}

/// Features the benchmark's forest uses.
const SELECTED: usize = 13;

/// The default search space's largest trees.
const PARAMS: ForestParams = ForestParams { n_trees: 64, max_depth: 16, min_samples_leaf: 1, max_features: MaxFeatures::Sqrt, seed: 1 };

fn model(radius_m: f64, (x, y): &(Vec<f32>, Vec<u8>)) -> SurfaceModel {
    let selected: Vec<usize> = (0..SELECTED).collect();
    let forest = RandomForest::fit(x, SELECTED, y, 2, &PARAMS).expect("trains");
    SurfaceModel {
        format: MODEL_FORMAT.into(),
        version: MODEL_VERSION,
        step: CheckedStep::I,
        radius_m,
        method: Method::Fast,
        feature_names: feature_names(),
        selected,
        forest,
        validation: None,
    }
}

/// CPU time of the whole process (all threads).
struct ProcessCpuTime;

impl Measurement for ProcessCpuTime {
    type Intermediate = ProcessTime;
    type Value = Duration;

    fn start(&self) -> ProcessTime {
        ProcessTime::now()
    }

    fn end(&self, start: ProcessTime) -> Duration {
        start.elapsed()
    }

    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }

    fn zero(&self) -> Duration {
        Duration::ZERO
    }

    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }

    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuNanoseconds
    }
}

/// Formats nanoseconds of CPU time.
struct CpuNanoseconds;

impl ValueFormatter for CpuNanoseconds {
    fn scale_values(&self, typical_ns: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = if typical_ns < 1e6 { (1e-3, "µs (cpu)") } else { (1e-6, "ms (cpu)") };
        values.iter_mut().for_each(|v| *v *= factor);
        unit
    }

    fn scale_throughputs(&self, _typical: f64, _throughput: &Throughput, values: &mut [f64]) -> &'static str {
        // No throughput is configured; report per-call figures unchanged.
        self.scale_values(1e6, values)
    }

    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns (cpu)"
    }
}

/// The scan, its model and the options, built once for both measurements.
struct Fixture {
    cloud: OrganizedCloud,
    reflectance: Image<f32>,
    intrinsics: Intrinsics,
    training: (Vec<f32>, Vec<u8>),
    model: SurfaceModel,
}

/// The working radius of the check.
const RADIUS_M: f64 = 0.015;

static FIXTURE: LazyLock<Fixture> = LazyLock::new(|| {
    let (cloud, reflectance, _, intrinsics) = scan(640, 480);
    let training = training_rows(RADIUS_M);
    let model = model(RADIUS_M, &training);
    Fixture { cloud, reflectance, intrinsics, training, model }
});

/// The benchmarks in `group`, measured by `c`'s measurement.
fn bench_in<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let fixture = &*FIXTURE;
    let s = SurfaceScan {
        cloud_in_camera: &fixture.cloud,
        reflectance: &fixture.reflectance,
        intrinsics: &fixture.intrinsics,
        world_from_camera: None,
    };
    let (radius_m, model) = (RADIUS_M, &fixture.model);
    let options = QualityOptions::default();
    let mut group = c.benchmark_group(group);
    group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(8));
    let (x, y) = &fixture.training;
    group.bench_function("train_64_trees", |b| b.iter(|| RandomForest::fit(x, SELECTED, y, 2, &PARAMS).expect("trains")));
    group.bench_function("features_fast_15mm", |b| b.iter(|| compute_features(&s, &[radius_m], Method::Fast).expect("features")));
    let features = compute_features(&s, &[radius_m], Method::Fast).expect("features").remove(0);
    group.bench_function("predict_64_trees", |b| b.iter(|| predict_probabilities(model, &features).expect("predicts")));
    let p = predict_probabilities(model, &features).expect("predicts");
    group.bench_function("postprocess", |b| b.iter(|| postprocess(p.clone(), &s, &options).expect("filters")));
    group.bench_function("check_15mm_total", |b| {
        b.iter(|| {
            let f = compute_features(&s, &[radius_m], Method::Fast).expect("features").remove(0);
            let p = predict_probabilities(model, &f).expect("predicts");
            postprocess(p, &s, &options).expect("filters")
        })
    });
    let radii = study_radii_m();
    // The largest study radius needs a 401-pixel window at 0.4 m; it fits 480 rows.
    group.bench_function("features_fast_13_radii", |b| b.iter(|| compute_features(&s, &radii, Method::Fast).expect("features")));
    group.finish();
}

fn bench_cpu(c: &mut Criterion<ProcessCpuTime>) {
    bench_in(c, "surface_quality_640x480");
}

fn bench_wall(c: &mut Criterion) {
    bench_in(c, "surface_quality_640x480_wall");
}

criterion_group! {
    name = cpu;
    config = Criterion::default().with_measurement(ProcessCpuTime);
    targets = bench_cpu
}
criterion_group!(wall, bench_wall);
criterion_main!(cpu, wall);
