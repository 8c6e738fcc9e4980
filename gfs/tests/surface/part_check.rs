//! `gfs surface`: the surface check of a part from scan directories as a real cell writes
//! them (depth, intensity, meta.json, pose.json), with hand–eye and reflectance files and a
//! trained model; the labels land on the design and the undesired half becomes a region.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use gfs::calibration_file::{Calibration, CalibrationFile};
use gfs::features::{Method, SurfaceScan, compute_features};
use gfs::hand_eye::HandEyeCalibration;
use gfs::image::Image;
use gfs::pose::ControllerPose;
use gfs::reflectance::ReflectanceCalibration;
use gfs::steps::CheckedStep;
use gfs::training::{LabelledImage, TrainingOptions, train_surface_model};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::classification::labelled_scan;

/// Where the part's surface is undesired, in the base frame (metres).
fn undesired(x: f64, _y: f64) -> bool {
    x > 0.01
}

/// The camera (= tool0: the hand–eye transform is the identity) 0.5 m above the point
/// (`x`, 0, 0) of the base frame, looking down: camera x along base x, y along −y.
fn looking_down(x: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, 0.0, 0.5), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
}

/// A labelled scan from the camera over `x`, with the part's layout: the camera's
/// (x, y) is the base frame's (x_camera + x, −y).
fn scan_at(x: f64, seed: u64) -> (gfs::cloud::OrganizedCloud, Image<f32>, Image<u8>, gfs::camera::Intrinsics) {
    labelled_scan(seed, |u, v| undesired(u + x, -v))
}

/// A step I model trained on two scans of the layout, their features in the base frame
/// as the surface check computes them.
fn train_model(path: &Path) {
    let scans: Vec<_> = [(-0.02, 11), (0.02, 12)].into_iter().map(|(x, seed)| (x, scan_at(x, seed))).collect();
    let features: Vec<_> = scans
        .iter()
        .map(|(x, (cloud, reflectance, _, k))| {
            let scan = SurfaceScan { cloud_in_camera: cloud, reflectance, intrinsics: k, world_from_camera: Some(looking_down(*x)) };
            compute_features(&scan, &[0.006], Method::Fast).expect("features").remove(0)
        })
        .collect();
    let labelled: Vec<LabelledImage> = features.iter().zip(&scans).map(|(f, (_, (_, _, labels, _)))| LabelledImage { features: f, labels }).collect();
    let options = TrainingOptions { seed: 3, search_iterations: 2, block_px: 16, ..TrainingOptions::default() };
    train_surface_model(CheckedStep::I, &labelled, &options).expect("trains").model.save(path).expect("saves");
}

/// A camera scan directory: the averaged depth and intensity (here the reflectance, as
/// the reflectance file below maps one to the other), meta.json, pose.json.
fn write_scan(dir: &Path, x: f64, seed: u64) {
    let (cloud, reflectance, _, k) = scan_at(x, seed);
    std::fs::create_dir_all(dir).expect("mkdir");
    let mut meta = serde_json::to_value(k).expect("json");
    meta["camera_id"] = "cam0".into();
    meta["exposure_us"] = 1000.0.into();
    std::fs::write(dir.join("meta.json"), meta.to_string()).expect("write");
    std::fs::write(dir.join("pose.json"), serde_json::to_string(&ControllerPose::from_isometry(&looking_down(x))).expect("json")).expect("write");
    let depth = Image::new(k.width, k.height, cloud.points.iter().map(|p| p.z).collect()).expect("size");
    gfs::io::npy::write_image(&dir.join("depth.npy"), &depth).expect("write");
    gfs::io::npy::write_image(&dir.join("intensity.npy"), &reflectance).expect("write");
}

/// The hand–eye file (identity) and a reflectance file that reads the intensity as the
/// reflectance (all coefficients 0).
fn write_calibrations(root: &Path) -> [PathBuf; 2] {
    let hand_eye = HandEyeCalibration::from_drawing(Isometry3::identity());
    let reflectance = ReflectanceCalibration {
        coefficients: [0.0; 6],
        exposure_exponent: 0.0,
        fitted_range_m: (0.3, 0.7),
        fitted_max_incidence_rad: 1.0,
        rms_log_residual: 0.0,
        samples: 0,
    };
    let paths = [root.join("hand_eye.json"), root.join("reflectance.json")];
    CalibrationFile::new(Some("cam0"), Calibration::HandEye(hand_eye), serde_json::Value::Null).write(&paths[0]).expect("write");
    CalibrationFile::new(Some("cam0"), Calibration::Reflectance(reflectance), serde_json::Value::Null).write(&paths[1]).expect("write");
    paths
}

/// The part: 0.14 m × 0.10 m at z = 0 of the base frame, normal up.
fn write_design(path: &Path) {
    let text = "v -0.07 -0.05 0\nv 0.07 -0.05 0\nv 0.07 0.05 0\nv -0.07 0.05 0\nf 1 2 3\nf 1 3 4\n";
    std::fs::write(path, text).expect("write");
}

fn surface(scans: &[PathBuf], model: &Path, calibrations: &[PathBuf], design: &Path, out: &Path) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gfs"));
    cmd.arg("surface").arg("--scan").args(scans).arg("--model").arg(model).arg("--design").arg(design);
    cmd.arg("--calibration").args(calibrations).args(["--cell-mm", "2", "--footprint-mm2", "100", "--out"]).arg(out);
    cmd.output().expect("runs gfs")
}

#[test]
fn gfs_surface_maps_the_scans_labels_onto_the_design_and_finds_the_undesired_part_and_refuses_what_it_cannot_classify() {
    let dir = tempfile::tempdir().expect("tempdir");
    let root = dir.path();
    let model = root.join("model.json");
    train_model(&model);
    let scans: Vec<PathBuf> = [(-0.02, 21), (0.02, 22)]
        .into_iter()
        .map(|(x, seed)| {
            let path = root.join(format!("scan_{seed}"));
            write_scan(&path, x, seed);
            path
        })
        .collect();
    let calibrations = write_calibrations(root);
    let design = root.join("design.obj");
    write_design(&design);

    let out = root.join("out");
    let result = surface(&scans, &model, &calibrations, &design, &out);
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    eprintln!("{}", String::from_utf8_lossy(&result.stdout));
    let mut written: Vec<String> = std::fs::read_dir(&out).expect("list").map(|e| e.expect("entry").file_name().to_string_lossy().into_owned()).collect();
    written.sort();
    assert_eq!(written, ["quality.ply", "quality.png", "summary.json"]);

    // Every judged cell's label against the layout at its design point.
    let cloud = gfs::io::ply::read(&out.join("quality.ply")).expect("ply");
    let labels = cloud.scalar("label").expect("label field");
    let (mut judged, mut right) = (0, 0);
    for (p, &l) in cloud.points.iter().zip(labels) {
        if l == 0.0 {
            continue;
        }
        judged += 1;
        right += usize::from((l == 2.0) == undesired(p.x, p.y));
    }
    let agreement = right as f64 / judged as f64;
    eprintln!("gfs surface: {judged} cells judged, {:.2} % agree with the layout", 100.0 * agreement);
    // The band of the model's radius (6 mm) along the outline is not judged.
    let interior = (0.14 - 0.012) * (0.10 - 0.012) / 4e-6;
    assert!(judged as f64 > 0.9 * interior, "{judged} of about {interior:.0} interior cells judged");
    assert!(agreement > 0.95, "{agreement}");

    // One region to work again: the undesired part, x from 0.01 m to the band.
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary")).expect("json");
    let regions: Vec<&serde_json::Value> = summary["regions"].as_array().expect("regions").iter().filter(|r| r["actionable"] == true).collect();
    assert_eq!(regions.len(), 1, "{summary:#}");
    let area = regions[0]["area_m2"].as_f64().expect("area");
    let expected = (0.064 - 0.01) * (0.10 - 0.012);
    assert!((area / expected - 1.0).abs() < 0.15, "region of {area} m² against {expected} m²");

    // A georeferenced cloud has no camera image to compute the features in; without the
    // reflectance file there is no reflectance. Both fail naming the scan and write nothing.
    let ply = root.join("cloud.ply");
    gfs::io::ply::write_binary(&ply, &gfs::io::ply::PointCloud { points: cloud.points.clone(), scalars: vec![], organized: None }).expect("write");
    for (scans, calibrations, expected) in [
        (vec![ply.clone()], calibrations.to_vec(), "has no camera pose"),
        (scans.clone(), vec![calibrations[0].clone()], "has no reflectance calibration"),
    ] {
        let out = root.join("refused");
        let result = surface(&scans, &model, &calibrations, &design, &out);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{expected}: succeeded");
        assert!(stderr.contains(expected) && stderr.contains(&scans[0].display().to_string()), "{stderr}");
        assert!(!out.exists(), "{expected}: wrote {}", out.display());
    }
}
