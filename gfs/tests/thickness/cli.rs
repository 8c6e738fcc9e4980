//! The `gfs` binary on files: scans written as a real cell would, calibration files, bad
//! input that must fail cleanly and write nothing.

use std::path::{Path, PathBuf};
use std::process::Command;

use gfs::calibration_file::{Calibration, CalibrationFile};
use gfs::hand_eye::HandEyeCalibration;
use gfs::io;
use gfs::pose::ControllerPose;
use gfs::reflectance::ReflectanceCalibration;

use crate::scene::{self, Render};

fn gfs() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gfs"))
}

/// Writes a camera scan directory with raw frames in the documented layout.
fn write_scan(dir: &Path, station: &nalgebra::Isometry3<f64>, seed: u64) {
    std::fs::create_dir_all(dir).expect("mkdir");
    let k = scene::intrinsics();
    let meta = serde_json::json!({
        "width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
        "distortion": [k.distortion.k1, k.distortion.k2, k.distortion.p1, k.distortion.p2, k.distortion.k3],
        "mode": "1250mm", "modulation_mhz": [120.0], "exposure_us": 250.0, "frames": 4,
        "depth_scale_m_per_count": 0.25e-3, "depth_offset_m": 0.0, "camera_id": "cam0"
    });
    std::fs::write(dir.join("meta.json"), serde_json::to_string_pretty(&meta).expect("json")).expect("write");
    let pose = ControllerPose::from_isometry(station);
    std::fs::write(dir.join("pose.json"), serde_json::to_string(&pose).expect("json")).expect("write");
    for (i, f) in scene::render(station, Render { frames: 4, seed, ..Render::default() }).iter().enumerate() {
        io::npy::write_image(&dir.join(format!("frame_{i:02}_depth_c16.npy")), &f.depth_c16).expect("write");
        io::png16::write_u16(&dir.join(format!("frame_{i:02}_intensity.png")), &f.intensity).expect("write");
        io::npy::write_image(&dir.join(format!("frame_{i:02}_confidence.npy")), &f.confidence).expect("write");
    }
}

fn write_hand_eye(path: &Path) {
    let cal = HandEyeCalibration::from_drawing(scene::tool0_from_camera());
    CalibrationFile::new(Some("cam0"), Calibration::HandEye(cal), serde_json::Value::Null).write(path).expect("write");
}

fn write_design_obj(path: &Path) {
    let (v, t) = scene::design_arrays();
    let mut text = String::new();
    for p in &v {
        text += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for f in &t {
        text += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(path, text).expect("write");
}

struct Setup {
    _dir: tempfile::TempDir,
    root: PathBuf,
    scans: Vec<PathBuf>,
}

fn setup() -> Setup {
    let dir = tempfile::tempdir().expect("tempdir");
    let root = dir.path().to_owned();
    let scans: Vec<PathBuf> = scene::stations()
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let d = root.join(format!("scan_{k}"));
            write_scan(&d, s, 100 + k as u64);
            d
        })
        .collect();
    write_hand_eye(&root.join("hand_eye.json"));
    write_design_obj(&root.join("design.obj"));
    Setup { _dir: dir, root, scans }
}

fn thickness(s: &Setup, scans: &[PathBuf], out: &Path, design: &Path) -> std::process::Output {
    let mut cmd = gfs();
    cmd.arg("thickness").arg("--scan").args(scans).arg("--design").arg(design);
    cmd.args(["--low", "-2", "--high", "3", "--min-area-mm2", "2000", "--cell-mm", "4", "--out"]).arg(out);
    cmd.arg("--calibration").arg(s.root.join("hand_eye.json"));
    cmd.output().expect("run gfs")
}

#[test]
fn thickness_writes_the_map_the_heat_map_and_the_summary() {
    let s = setup();
    let out = s.root.join("out");
    let result = thickness(&s, &s.scans, &out, &s.root.join("design.obj"));
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary")).expect("json");
    assert_eq!(summary["decision"], "stop_for_human");
    let actions = summary["actions"].as_array().expect("actions");
    assert!(actions.iter().any(|a| a["action"] == "spray_more"));
    assert!(actions.iter().any(|a| a["action"] == "stop_for_human"));
    let cloud = io::ply::read(&out.join("thickness.ply")).expect("ply");
    for field in ["deviation_mm", "class", "observations", "incidence_deg", "reflectance"] {
        assert!(cloud.scalar(field).is_some(), "missing field {field}");
    }
    let deviation = cloud.scalar("deviation_mm").expect("field");
    let deficit = cloud
        .points
        .iter()
        .zip(deviation)
        .filter(|(p, d)| d.is_finite() && ((p.x - 1.2).powi(2) + (p.y - 0.1).powi(2)).sqrt() < 0.06)
        .map(|(_, d)| f64::from(*d))
        .collect::<Vec<_>>();
    let mean = deficit.iter().sum::<f64>() / deficit.len() as f64;
    assert!((mean + 4.0).abs() < 0.3, "mean deficit {mean} mm");
    let png = io::png16::read_u8(&out.join("thickness.png"));
    assert!(png.is_err(), "the heat map is RGB, not grey");
    let leftovers: Vec<_> = std::fs::read_dir(&out).expect("list").map(|e| e.expect("entry").file_name()).collect();
    assert_eq!(leftovers.len(), 3, "{leftovers:?}");
}

#[test]
fn a_scan_without_a_valid_pixel_adds_nothing_and_is_named_in_a_warning() {
    // A camera that saw nothing from one pose: every sample below the confidence
    // threshold. The check is the one without that scan, as the closed loop's would be.
    let s = setup();
    let blind = s.root.join("blind");
    write_scan(&blind, &scene::stations()[0], 7);
    for i in 0..4 {
        let path = blind.join(format!("frame_{i:02}_confidence.npy"));
        let mut confidence: gfs::image::Image<u16> = io::npy::read_image(&path).expect("read");
        confidence.data.fill(0);
        io::npy::write_image(&path, &confidence).expect("write");
    }
    let design = s.root.join("design.obj");
    let (with, without) = (s.root.join("with"), s.root.join("without"));
    let mut scans = s.scans.clone();
    scans.push(blind.clone());
    let result = thickness(&s, &scans, &with, &design);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "{stderr}");
    assert!(stderr.contains(&format!("scan {}: not a single valid pixel", blind.display())) && !stderr.contains('\u{1b}'), "{stderr:?}");
    assert!(thickness(&s, &s.scans, &without, &design).status.success());
    for file in gfs::thickness::OUTPUT_FILES {
        assert_eq!(std::fs::read(with.join(file)).expect("read"), std::fs::read(without.join(file)).expect("read"), "{file} differs");
    }
}

/// Runs `gfs thickness` expecting failure; checks the message and that nothing was written.
fn fails(s: &Setup, scans: &[PathBuf], design: &Path, needle: &str) {
    let out = s.root.join(format!("out_{}", needle.replace(|c: char| !c.is_alphanumeric(), "_")));
    let result = thickness(s, scans, &out, design);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(!result.status.success(), "expected failure for {needle}");
    assert!(stderr.contains(needle), "stderr {stderr:?} does not mention {needle:?}");
    assert!(!out.exists() || std::fs::read_dir(&out).expect("list").next().is_none(), "{} was written", out.display());
}

#[test]
fn the_corrections_use_the_nozzle_limits_the_flags_give() {
    let s = setup();
    let setting = |extra: &[&str]| {
        let out = s.root.join(format!("out{}", extra.len()));
        let mut cmd = gfs();
        cmd.arg("thickness").arg("--scan").args(&s.scans).arg("--design").arg(s.root.join("design.obj"));
        cmd.args(["--low", "-2", "--high", "3", "--min-area-mm2", "2000", "--cell-mm", "4", "--out"]).arg(&out);
        cmd.arg("--calibration").arg(s.root.join("hand_eye.json")).args(extra);
        let result = cmd.output().expect("run gfs");
        assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary")).expect("json");
        let spray = summary["actions"].as_array().expect("actions").iter().find(|a| a["action"] == "spray_more").expect("a correction").clone();
        (spray["setting"]["standoff_m"].as_f64().expect("stand-off"), spray["setting"]["line_spacing_m"].as_f64().expect("spacing"))
    };
    // The defaults: the nominal 0.3 m, lines 80 mm apart; the flags: the cell's own.
    assert_eq!(setting(&[]), (0.3, 0.08));
    assert_eq!(setting(&["--nozzle-standoff-mm", "400", "--line-spacing-mm", "60"]), (0.4, 0.06));
    // Limits that no nozzle has are an error naming the flags.
    let out = s.root.join("refused");
    let mut cmd = gfs();
    cmd.arg("thickness").arg("--scan").args(&s.scans).arg("--design").arg(s.root.join("design.obj"));
    cmd.args(["--low", "-2", "--high", "3", "--nozzle-standoff-mm", "900", "--out"]).arg(&out).arg("--calibration").arg(s.root.join("hand_eye.json"));
    let result = cmd.output().expect("run gfs");
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(!result.status.success() && stderr.contains("--nozzle-standoff-mm 900"), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn the_multipath_correction_takes_each_scans_modulation_frequencies_and_needs_the_reflectance() {
    let s = setup();
    let reflectance = s.root.join("reflectance.json");
    // A unit calibration: the reflectance is the intensity (all coefficients 0).
    let unit = ReflectanceCalibration { coefficients: [0.0; 6], exposure_exponent: 0.0, fitted_range_m: (0.3, 0.7), fitted_max_incidence_rad: 1.0, rms_log_residual: 0.0, samples: 0 };
    CalibrationFile::new(Some("cam0"), Calibration::Reflectance(unit), serde_json::Value::Null).write(&reflectance).expect("write");
    let run = |scans: &[PathBuf], calibrations: &[PathBuf], extra: &[&str], out: &Path| {
        let mut cmd = gfs();
        cmd.arg("thickness").arg("--scan").args(scans).arg("--design").arg(s.root.join("design.obj"));
        cmd.args(["--low", "-2", "--high", "3", "--min-area-mm2", "2000", "--cell-mm", "4", "--out"]).arg(out);
        cmd.arg("--calibration").args(calibrations).args(extra);
        cmd.output().expect("run gfs")
    };
    let both = [s.root.join("hand_eye.json"), reflectance];
    let deviation = |out: &Path| io::ply::read(&out.join("thickness.ply")).expect("ply").scalar("deviation_mm").expect("field").to_vec();
    let plain = s.root.join("plain");
    let corrected = s.root.join("corrected");
    for (out, extra) in [(&plain, &[][..]), (&corrected, &["--multipath-correction"][..])] {
        let result = run(&s.scans, &both, extra, out);
        assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    }
    // The scene is a plane with a 4 mm step down into a disc and a 5 mm step up onto
    // another: the correction moves its points by hundredths of a millimetre (a few cells
    // at the steps' edges change side) and the disc keeps its deficit.
    let (a, b) = (deviation(&plain), deviation(&corrected));
    let mut moved: Vec<f32> = a.iter().zip(&b).filter(|(x, y)| x.is_finite() && y.is_finite() && x != y).map(|(x, y)| (x - y).abs()).collect();
    assert!(!moved.is_empty(), "the correction changed nothing");
    moved.sort_by(f32::total_cmp);
    let median = moved[moved.len() / 2];
    assert!(median < 0.1, "the median cell moved by {median} mm");
    let disc: Vec<f64> = io::ply::read(&corrected.join("thickness.ply"))
        .expect("ply")
        .points
        .iter()
        .zip(&b)
        .filter(|(p, d)| d.is_finite() && ((p.x - 1.2).powi(2) + (p.y - 0.1).powi(2)).sqrt() < 0.06)
        .map(|(_, d)| f64::from(*d))
        .collect();
    let mean = disc.iter().sum::<f64>() / disc.len() as f64;
    assert!((mean + 4.0).abs() < 0.3, "mean deficit {mean} mm with the correction");
    // Without the reflectance calibration, or without the scan's modulation frequencies, it
    // is refused naming the scan, and nothing is written.
    let refused = |scans: &[PathBuf], calibrations: &[PathBuf], needle: &str| {
        let out = s.root.join("refused");
        let result = run(scans, calibrations, &["--multipath-correction"], &out);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success() && stderr.contains(needle), "{stderr}");
        assert!(!out.exists(), "{} was written", out.display());
    };
    refused(&s.scans[..1], &both[..1], "needs the camera's reflectance calibration");
    let bare = s.root.join("no_modulation");
    write_scan(&bare, &scene::stations()[0], 1);
    let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(bare.join("meta.json")).expect("read")).expect("json");
    meta["modulation_mhz"] = serde_json::json!([120.0, 90.0, 0.0]);
    std::fs::write(bare.join("meta.json"), meta.to_string()).expect("write");
    refused(std::slice::from_ref(&bare), &both, "meta.json's modulation_mhz [120.0, 90.0, 0.0]: the multipath correction needs one or two positive frequencies");
    meta.as_object_mut().expect("an object").remove("modulation_mhz");
    std::fs::write(bare.join("meta.json"), meta.to_string()).expect("write");
    refused(&[bare], &both, "meta.json has no modulation_mhz");
}

#[test]
fn bad_input_fails_with_a_clear_message_and_writes_nothing() {
    let s = setup();
    let design = s.root.join("design.obj");
    let scan = &s.scans[0];
    // A pose without the unit in its key.
    let bad = s.root.join("bad_pose");
    write_scan(&bad, &scene::stations()[0], 1);
    std::fs::write(bad.join("pose.json"), r#"{"position": [1, 2, 3], "quaternion_wxyz": [1, 0, 0, 0]}"#).expect("write");
    fails(&s, std::slice::from_ref(&bad), &design, "position_mm");
    // A non-unit quaternion.
    std::fs::write(bad.join("pose.json"), r#"{"position_mm": [1, 2, 3], "quaternion_wxyz": [1, 0.1, 0, 0]}"#).expect("write");
    fails(&s, std::slice::from_ref(&bad), &design, "quaternion_wxyz");
    // Intrinsics that do not match the frames.
    let meta = std::fs::read_to_string(scan.join("meta.json")).expect("read").replace("\"width\": 320", "\"width\": 640");
    let wrong = s.root.join("wrong_size");
    write_scan(&wrong, &scene::stations()[0], 1);
    std::fs::write(wrong.join("meta.json"), meta).expect("write");
    fails(&s, &[wrong], &design, "meta.json says");
    // All-invalid frames: the view adds nothing (a warning names it), so a check of that
    // view alone has no observation.
    let invalid = s.root.join("invalid");
    write_scan(&invalid, &scene::stations()[0], 1);
    for i in 0..4 {
        io::npy::write_image(&invalid.join(format!("frame_{i:02}_depth_c16.npy")), &gfs::image::Image::filled(320, 240, 0u16)).expect("write");
    }
    fails(&s, std::slice::from_ref(&invalid), &design, &format!("scan {}: not a single valid pixel", invalid.display()));
    fails(&s, &[invalid], &design, "no observation of the 1 scans lies on the design surface (0 offered");
    // An empty and a degenerate mesh.
    let empty = s.root.join("empty.obj");
    std::fs::write(&empty, "# nothing\n").expect("write");
    fails(&s, &s.scans[..1], &empty, "is empty");
    let degenerate = s.root.join("degenerate.obj");
    std::fs::write(&degenerate, "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").expect("write");
    fails(&s, &s.scans[..1], &degenerate, "degenerate");
    // No calibration for the camera.
    let out = s.root.join("out_nocal");
    let result = gfs()
        .arg("thickness")
        .arg("--scan")
        .arg(scan)
        .arg("--design")
        .arg(&design)
        .args(["--low", "-2", "--high", "3", "--out"])
        .arg(&out)
        .output()
        .expect("run");
    assert!(!result.status.success());
    assert!(String::from_utf8_lossy(&result.stderr).contains("no hand-eye calibration for camera cam0"), "{}", String::from_utf8_lossy(&result.stderr));
    assert!(!out.exists());
}

#[test]
fn distance_matches_the_analytic_distance_to_a_cube() {
    let dir = tempfile::tempdir().expect("tempdir");
    // A unit cube as binary-free ASCII PLY with outward faces.
    let mesh = dir.path().join("cube.ply");
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let mut text = String::from("ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nelement face 12\nproperty list uchar int vertex_indices\nend_header\n");
    for i in 0..8 {
        text += &format!("{} {} {}\n", i & 1, (i >> 1) & 1, (i >> 2) & 1);
    }
    for q in quads {
        text += &format!("3 {} {} {}\n3 {} {} {}\n", q[0], q[1], q[2], q[0], q[2], q[3]);
    }
    std::fs::write(&mesh, text).expect("write");
    let points = vec![
        nalgebra::Point3::new(0.5, 0.5, 0.5),
        nalgebra::Point3::new(0.5, 0.5, 1.5),
        nalgebra::Point3::new(2.0, 2.0, 2.0),
        nalgebra::Point3::new(0.5, -0.25, 0.5),
    ];
    let cloud_path = dir.path().join("points.ply");
    io::ply::write_binary(&cloud_path, &io::ply::PointCloud { points, scalars: vec![], organized: None }).expect("write");
    let out = dir.path().join("dist.npy");
    let result = gfs().arg("distance").arg("--cloud").arg(&cloud_path).arg("--design").arg(&mesh).arg("--out").arg(&out).output().expect("run");
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    use ndarray_npy::ReadNpyExt;
    let d = ndarray::Array1::<f64>::read_npy(std::fs::File::open(&out).expect("open")).expect("npy");
    let want = [-0.5, 0.5, 3f64.sqrt(), 0.25];
    for (got, want) in d.iter().zip(want) {
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    }
}

#[test]
fn calibrate_deposition_writes_a_file_thickness_reads() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("passes.csv");
    let mut text = String::from("speed_m_per_s,standoff_m,line_spacing_m,thickness_m\n");
    for v in [0.1, 0.2, 0.3] {
        for s in [0.25, 0.35] {
            text += &format!("{v},{s},0.08,{}\n", 8e-5 / (v * s));
        }
    }
    std::fs::write(&csv, text).expect("write");
    let out = dir.path().join("deposition.json");
    let result = gfs().args(["calibrate", "deposition", "--passes"]).arg(&csv).arg("--out").arg(&out).output().expect("run");
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    let file = CalibrationFile::read(&out).expect("read");
    let Calibration::Deposition(d) = file.calibration else { panic!("wrong kind") };
    assert!((d.k - 8e-5).abs() < 1e-9 && (d.standoff_exponent - 1.0).abs() < 1e-6 && d.line_spacing_m == 0.08);
    std::fs::write(&csv, "speed,standoff\n0.1,0.2\n").expect("write");
    let bad = gfs().args(["calibrate", "deposition", "--passes"]).arg(&csv).arg("--out").arg(dir.path().join("x.json")).output().expect("run");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("speed_m_per_s"));
    assert!(!dir.path().join("x.json").exists());
}
