//! Training, persistence, determinism and post-processing on synthetic labelled scans.

use gfs::classifiers::ClassifierKind;
use gfs::features::{FeatureImage, Method, SurfaceScan, compute_features};
use gfs::image::Image;
use gfs::model_file::{ModelFileError, SurfaceModel};
use gfs::postprocess::remove_small_patches;
use gfs::quality::{QualityOptions, check_surface, held_out_confusion};
use gfs::steps::CheckedStep;
use gfs::training::{LabelledImage, TrainingOptions, train_surface_model};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::scene::{intrinsics, render};

/// A flat panel at 0.5 m: desired pixels are smooth (0.1 mm noise), undesired ones
/// carry a 1 mm bumpy texture and read a little darker. `undesired(x, y)` in metres.
pub fn labelled_scan(seed: u64, undesired: impl Fn(f64, f64) -> bool + Sync) -> (gfs::cloud::OrganizedCloud, Image<f32>, Image<u8>, gfs::camera::Intrinsics) {
    let k = intrinsics(160, 120, 500.0);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise: Vec<f64> = (0..4096).map(|_| rng.random_range(-1.0..1.0)).collect();
    let hash = |x: f64, y: f64| noise[((x * 1e4).round() as i64 * 31 + (y * 1e4).round() as i64 * 17).rem_euclid(4096) as usize];
    let cloud = render(&k, |x, y| {
        let rough = if undesired(x, y) { 1e-3 * ((x / 3e-3).sin() * (y / 4e-3).cos()) } else { 0.0 };
        0.5 + rough + 1e-4 * hash(x, y)
    });
    let mut reflectance = Vec::new();
    let mut labels = Vec::new();
    for p in &cloud.points {
        let bad = undesired(f64::from(p.x), f64::from(p.y));
        reflectance.push(if bad { 0.35 } else { 0.45 } + 0.05 * hash(f64::from(p.y), f64::from(p.x)) as f32);
        labels.push(if bad { 2 } else { 1 });
    }
    (cloud, Image::new(160, 120, reflectance).expect("size"), Image::new(160, 120, labels).expect("size"), k)
}

fn features_of(cloud: &gfs::cloud::OrganizedCloud, reflectance: &Image<f32>, k: &gfs::camera::Intrinsics) -> FeatureImage {
    let scan = SurfaceScan { cloud_in_camera: cloud, reflectance, intrinsics: k, world_from_camera: None };
    compute_features(&scan, &[0.006], Method::Fast).expect("features").remove(0)
}

fn training_set() -> Vec<(FeatureImage, Image<u8>)> {
    let layouts: [fn(f64, f64) -> bool; 2] = [|x, _| x > 0.0, |x, y| (x * x + y * y).sqrt() < 0.03];
    layouts
        .iter()
        .enumerate()
        .map(|(i, layout)| {
            let (cloud, refl, labels, k) = labelled_scan(i as u64, layout);
            (features_of(&cloud, &refl, &k), labels)
        })
        .collect()
}

fn train(set: &[(FeatureImage, Image<u8>)], seed: u64) -> gfs::training::TrainingOutcome {
    let labelled: Vec<LabelledImage> = set.iter().map(|(f, l)| LabelledImage { features: f, labels: l }).collect();
    let options = TrainingOptions { seed, search_iterations: 3, block_px: 16, ..TrainingOptions::default() };
    train_surface_model(CheckedStep::I, &labelled, &options).expect("trains")
}

#[test]
fn forest_separates_smooth_from_rough_surface_and_round_trips() {
    let set = training_set();
    let outcome = train(&set, 7);
    let report = outcome.model.validation.clone().expect("held-out report");
    eprintln!("synthetic step I: held-out accuracy {:.4}, per type {:?}", report.accuracy, report.per_type);
    assert!(report.accuracy > 0.95, "accuracy {}", report.accuracy);
    assert_eq!(report.per_type[0].0, "A");
    // A new scan with another layout, classified end to end.
    let (cloud, refl, labels, k) = labelled_scan(9, |_, y| y < -0.01);
    let scan = SurfaceScan { cloud_in_camera: &cloud, reflectance: &refl, intrinsics: &k, world_from_camera: None };
    let map = check_surface(&outcome.model, &scan, &QualityOptions { footprint_m2: 1e-4, ..QualityOptions::default() }).expect("classifies");
    let truth: Vec<u8> = labels.data.clone();
    let raw = gfs::metrics::ConfusionMatrix::new(3, &truth, &map.label.data).balanced_accuracy();
    let filtered = gfs::metrics::ConfusionMatrix::new(3, &truth, &map.label_filtered.data).balanced_accuracy();
    eprintln!("new scan: accuracy {raw:.4} before, {filtered:.4} after filtering");
    assert!(filtered > 0.95 && filtered >= raw - 0.01);
    // Persistence: saved, reloaded, identical, same bytes, same probabilities.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("model.json");
    outcome.model.save(&path).expect("saves");
    let back = SurfaceModel::load(&path, Some(CheckedStep::I)).expect("loads");
    assert!(back.to_json() == outcome.model.to_json(), "reloaded model writes other bytes");
    assert!(back == outcome.model, "reloaded model differs");
    let again = check_surface(&back, &scan, &QualityOptions { footprint_m2: 1e-4, ..QualityOptions::default() }).expect("classifies");
    assert_eq!(again.p_desired.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), map.p_desired.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
    // Another step or version is a clear error.
    let err = SurfaceModel::load(&path, Some(CheckedStep::IV)).expect_err("step I model");
    assert!(matches!(err, ModelFileError::Step { .. }) && err.to_string().contains("step I"), "{err}");
    let text = std::fs::read_to_string(&path).expect("read").replacen("\"version\":1", "\"version\":2", 1);
    std::fs::write(&path, text).expect("write");
    let err = SurfaceModel::load(&path, None).expect_err("version 2");
    assert!(matches!(err, ModelFileError::Version { found: 2, .. }), "{err}");
    // A model of another feature set is refused when it is read, not on its first image.
    outcome.model.save(&path).expect("saves");
    let text = std::fs::read_to_string(&path).expect("read").replacen("\"planarity\"", "\"planarity_v0\"", 1);
    std::fs::write(&path, text).expect("write");
    let err = SurfaceModel::load(&path, None).expect_err("renamed feature");
    assert!(matches!(err, ModelFileError::Inconsistent { .. }) && err.to_string().contains("\"planarity_v0\""), "{err}");
}

#[test]
fn held_out_pixels_are_scored_again_after_the_bilateral_filter() {
    let set = training_set();
    let outcome = train(&set, 7);
    let labelled: Vec<LabelledImage> = set.iter().map(|(f, l)| LabelledImage { features: f, labels: l }).collect();
    let options = QualityOptions { footprint_m2: 1e-4, ..QualityOptions::default() };
    let [before, after] = held_out_confusion(&outcome.model, &labelled, &outcome.held_out, &options).expect("scores");
    // Before the filter: exactly the training's held-out report (same pixels, same forest).
    let report = outcome.model.validation.clone().expect("held-out report");
    assert_eq!(before, report.confusion);
    // The filter relabels some of the same pixels, no more and no fewer.
    assert_eq!(after.counts.iter().sum::<u64>() as usize, outcome.pixels.1);
    eprintln!("synthetic step I held out: {:.4} before, {:.4} after the bilateral filter", before.balanced_accuracy(), after.balanced_accuracy());
    assert!(after.balanced_accuracy() > 0.9, "{after:?}");
    // A mask of another size is an error naming the image.
    let short = vec![outcome.held_out[0][..10].to_vec(), outcome.held_out[1].clone()];
    let err = held_out_confusion(&outcome.model, &labelled, &short, &options).expect_err("short mask");
    assert!(err.to_string().contains("held-out mask 0"), "{err}");
}

#[test]
fn gfs_train_writes_the_model_and_reports_the_held_out_accuracy_before_and_after_the_filter_and_gfs_classify_maps_a_scan_with_it() {
    // The two synthetic scans written as `gfs train` reads them: depth, reflectance, meta, labels.
    let dir = tempfile::tempdir().expect("tempdir");
    let layouts: [fn(f64, f64) -> bool; 2] = [|x, _| x > 0.0, |x, y| (x * x + y * y).sqrt() < 0.03];
    let (mut scans, mut labels) = (Vec::new(), Vec::new());
    for (i, layout) in layouts.iter().enumerate() {
        let (cloud, reflectance, label, k) = labelled_scan(i as u64, layout);
        let scan = dir.path().join(format!("scan{i}"));
        std::fs::create_dir_all(&scan).expect("mkdir");
        let depth = Image::new(k.width, k.height, cloud.points.iter().map(|p| p.z).collect()).expect("size");
        gfs::io::npy::write_image(&scan.join("depth.npy"), &depth).expect("write");
        gfs::io::npy::write_image(&scan.join("reflectance.npy"), &reflectance).expect("write");
        std::fs::write(scan.join("meta.json"), serde_json::to_string(&k).expect("json")).expect("write");
        let label_path = dir.path().join(format!("labels{i}.npy"));
        gfs::io::npy::write_image(&label_path, &label).expect("write");
        scans.push(scan.display().to_string());
        labels.push(label_path.display().to_string());
    }
    let model = dir.path().join("model.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gfs"))
        .args(["train", "--step", "I", "--radius", "6mm", "--iterations", "2", "--images", &scans.join(","), "--labels", &labels.join(",")])
        .arg("--out")
        .arg(&model)
        .output()
        .expect("runs gfs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("a JSON report");
    let before = report["test"]["accuracy"].as_f64().expect("held-out accuracy");
    let after = report["test_accuracy_after_bilateral_filter"].as_f64().expect("accuracy after the filter");
    eprintln!("gfs train, synthetic step I: held out {before:.4} before, {after:.4} after the bilateral filter");
    assert!(before > 0.9 && after > 0.9, "{report:#}");
    assert!(SurfaceModel::load(&model, Some(CheckedStep::I)).is_ok());
    // `gfs classify` with it on the first scan writes its six files, and nothing else.
    let map_dir = dir.path().join("map");
    let scan = std::path::Path::new(&scans[0]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gfs"))
        .arg("classify")
        .arg("--model")
        .arg(&model)
        .arg("--depth")
        .arg(scan.join("depth.npy"))
        .arg("--reflectance")
        .arg(scan.join("reflectance.npy"))
        .arg("--meta")
        .arg(scan.join("meta.json"))
        .args(["--footprint-mm2", "100", "--out"])
        .arg(&map_dir)
        .output()
        .expect("runs gfs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut written: Vec<String> = std::fs::read_dir(&map_dir).expect("list").map(|e| e.expect("entry").file_name().to_string_lossy().into_owned()).collect();
    written.sort();
    assert_eq!(written, ["label.png", "label_filtered.png", "p_desired.npy", "quality.ply", "quality.png", "summary.json"]);
    let label = gfs::io::png16::read_u8(&map_dir.join("label_filtered.png")).expect("label image");
    assert!(label.data.contains(&1) && label.data.contains(&2), "both classes in the map of a half-and-half scan");
}

#[test]
fn knn_and_svm_are_scored_on_the_forests_rows() {
    let set = training_set();
    let labelled: Vec<LabelledImage> = set.iter().map(|(f, l)| LabelledImage { features: f, labels: l }).collect();
    let options = TrainingOptions { seed: 7, search_iterations: 0, block_px: 16, compare: true, ..TrainingOptions::default() };
    let outcome = train_surface_model(CheckedStep::I, &labelled, &options).expect("trains");
    let kinds: Vec<ClassifierKind> = outcome.comparison.iter().map(|e| e.spec.kind()).collect();
    assert_eq!(kinds, ClassifierKind::ALL);
    let forest_report = outcome.model.validation.clone().expect("report");
    for e in &outcome.comparison {
        eprintln!(
            "synthetic step I, {}: accuracy {:.4}, {} training rows, {} test rows, per type {:?}",
            e.spec.kind().name(),
            e.report.accuracy,
            e.training_rows,
            e.test_rows,
            e.report.per_type
        );
        assert_eq!(e.test_rows, outcome.pixels.1, "every classifier sees all test rows");
        assert_eq!(e.report.confusion.counts.iter().sum::<u64>() as usize, outcome.pixels.1);
        assert!(e.report.accuracy > 0.9, "{}: accuracy {}", e.spec.kind().name(), e.report.accuracy);
        assert_eq!(e.has_probabilities, e.spec.kind() != ClassifierKind::Svm);
    }
    // The forest of the comparison is the model's forest (same rows, same settings).
    assert_eq!(outcome.comparison[0].report, forest_report);
    assert_eq!(outcome.comparison[2].training_rows, options.svm.max_training_rows);
}

#[test]
fn training_is_deterministic_for_seed_and_thread_count() {
    let set = training_set();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool").install(|| train(&set, 3));
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool").install(|| train(&set, 3));
    assert!(one.model.to_json() == two.model.to_json(), "1 and 2 threads train different models");
}

#[test]
fn footprint_filter_removes_exactly_the_small_patches() {
    // A fronto-parallel plane at 0.5 m with 1 mm pixels (fx = 500): each pixel is 1 mm².
    let k = intrinsics(60, 40, 500.0);
    let cloud = render(&k, |_, _| 0.5);
    let areas = gfs::postprocess::pixel_areas(&cloud, &k);
    assert!(areas.data.iter().all(|a| (f64::from(*a) / 1e-6 - 1.0).abs() < 1e-3));
    // Undesired squares of 2×2, 4×4, 5×5 and 7×7 pixels in a desired field, and a 3×3
    // desired island inside the 7×7 square (so the 7×7 patch holds 40 pixels).
    let mut labels = Image::filled(60, 40, 1u8);
    let mut square = |x0: usize, y0: usize, side: usize, value: u8| {
        for y in y0..y0 + side {
            for x in x0..x0 + side {
                *labels.get_mut(x, y) = value;
            }
        }
    };
    square(2, 2, 2, 2);
    square(10, 2, 4, 2);
    square(20, 2, 5, 2);
    square(30, 2, 7, 2);
    square(32, 4, 3, 1);
    // Footprint 20 mm²: the 4 and 16 mm² patches go, the 25 and 40 mm² ones stay, and the
    // 9 mm² desired island inside the 40 mm² patch is absorbed.
    let (out, summary) = remove_small_patches(&labels, &areas, 20e-6);
    assert_eq!((summary.undesired_removed, summary.desired_removed), (2, 1));
    assert_eq!(out.data.iter().filter(|&&v| v == 2).count(), 25 + 49);
    assert_eq!(*out.get(2, 2), 1);
    assert_eq!(*out.get(11, 3), 1);
    assert_eq!(*out.get(22, 4), 2);
    assert_eq!(*out.get(33, 5), 2);
}
