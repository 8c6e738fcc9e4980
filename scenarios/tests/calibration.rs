//! `calibration.toml`, reduced (smaller panel, fewer frames; the same 96 hand–eye views): the
//! commissioning calibrates every camera and every thickness check is scored with and
//! without the calibration.

use std::path::Path;

use scenarios::production::{RunOptions, run};
use scenarios::scenario::Scenario;

/// The robot's absolute pose error (RMS over the working volume, `robots::PoseErrorSpec`
/// default): the reported flange poses the hand–eye fit uses are off by this much, varying
/// from pose to pose, and the fit absorbs part of it into the mount.
const ROBOT_ABSOLUTE_RMS_MM: f64 = 0.5;

fn reduced() -> Scenario {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(dir.join("calibration.toml")).expect("calibration.toml");
    let mut table: toml::Table = toml::from_str(&text).expect("toml");
    let edit = |table: &mut toml::Table, section: &str, key: &str, value: toml::Value| {
        table
            .entry(section)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .expect("a table")
            .insert(key.to_owned(), value);
    };
    edit(&mut table, "mould", "size_m", toml::Value::Array(vec![0.3.into(), 0.24.into()]));
    edit(&mut table, "scan", "frames", 8.into());
    edit(&mut table, "commissioning", "calibration_frames", 4.into());
    edit(&mut table, "outputs", "maps", false.into());
    edit(&mut table, "outputs", "clouds", false.into());
    Scenario::from_table(&table, "reduced calibration.toml", dir).expect("reduced scenario")
}

/// Every camera gets a depth compensation that lowers its plane residual and a hand–eye
/// estimate from its own 96 views of the sphere on its post (the full scenario's count; the
/// panel and the frames per view are reduced). A fit with the factory intrinsics absorbs
/// the lens's own error (equivalent to a rotation of up to 0.1°), so the estimate is held
/// against the true mount turned by that rotation, the mount that suits the reported
/// intrinsics: within three of its own standard errors and within issue 5's 0.5 mm /
/// 0.05°; against the true mount itself, within the lens's rotation plus 0.05°. The
/// calibrated thickness error is at most issue 5's 1.0 mm and below the uncalibrated one in
/// every check.
#[test]
fn calibration_recovers_the_mounts_and_lowers_the_thickness_error() {
    let scenario = reduced();
    let out = tempfile::tempdir().expect("temp dir");
    let report = run(&scenario, out.path(), &RunOptions::default()).expect("run");
    println!("{}", report.summary());
    let c = &report.commissioning;
    assert_eq!(c.depth_compensation.len(), 4, "one depth compensation per camera");
    for d in &c.depth_compensation {
        assert!(d.rms_after_mm < d.rms_before_mm, "{}: {:.3} mm after vs {:.3} mm before", d.camera, d.rms_after_mm, d.rms_before_mm);
    }
    assert_eq!(c.hand_eye.len(), 4, "one hand-eye calibration per camera");
    for h in &c.hand_eye {
        println!(
            "{}: {:.2} mm / {:.3} deg from the true mount (sigma {:.2} mm / {:.3} deg), residual {:.2} mm RMS",
            h.camera, h.estimated_error_mm, h.estimated_error_deg, h.translation_sigma_mm, h.rotation_sigma_deg, h.rms_residual_mm
        );
        assert!(h.observations >= 10, "{}: {} sphere centres from {} views", h.camera, h.observations, h.poses_reached);
        assert!(h.rms_residual_mm < 1.0, "{}: residual {:.2} mm RMS", h.camera, h.rms_residual_mm);
        let (mm, deg) = (h.lens_corrected_error_mm, h.lens_corrected_error_deg);
        assert!(mm < (3.0 * h.translation_sigma_mm).max(ROBOT_ABSOLUTE_RMS_MM), "{}: {mm:.2} mm, sigma {:.2} mm", h.camera, h.translation_sigma_mm);
        assert!(deg < 3.0 * h.rotation_sigma_deg, "{}: {deg:.3} deg, sigma {:.3} deg", h.camera, h.rotation_sigma_deg);
        assert!(mm <= 0.5 && deg <= 0.05, "{}: {mm:.2} mm / {deg:.3} deg from the lens-corrected mount", h.camera);
        assert!(h.estimated_error_deg < h.lens_rotation_deg + 0.05, "{}: {:.3} deg from the true mount, lens {:.3} deg", h.camera, h.estimated_error_deg, h.lens_rotation_deg);
    }
    let checks = &report.thickness["I"].checks;
    assert!(!checks.is_empty());
    for check in checks {
        let u = check.error_uncalibrated.expect("compare_uncalibrated runs the uncalibrated fusion");
        assert!(check.error.rmse_mm <= 1.0, "check {}: calibrated {:.3} mm RMS", check.iteration, check.error.rmse_mm);
        assert!(
            check.error.rmse_mm < u.rmse_mm,
            "check {}: calibrated {:.3} mm RMS, uncalibrated {:.3} mm RMS",
            check.iteration,
            check.error.rmse_mm,
            u.rmse_mm
        );
    }
}
