//! What a run writes as a real cell's files — the scans (`outputs.scans`), the calibration
//! files, the classifier models and the design exports — hold everything the loop's checks
//! used: the GFS reading only those files fuses the same thickness and draws the same
//! surface map, to the bit, through the library and through the `gfs` commands of the
//! run's `gfs_checks.sh`.

use std::path::{Path, PathBuf};

use gfs::calibration_file::CalibrationSet;
use gfs::design::DesignMesh;
use gfs::design_grid::DesignGrid;
use gfs::fusion::{self, FusionConfig};
use gfs::model_file::SurfaceModel;
use gfs::quality::QualityOptions;
use gfs::scan::LoadOptions;
use gfs::steps::CheckedStep;
use gfs::surface_map;
use spraycell_tests::{load, small_panel};

/// The `gfs` binary of the workspace's test build, beside this test's (`target/<profile>/`):
/// the test command (`cargo nextest run --workspace`) builds it for the gfs package's own
/// command-line tests.
fn gfs_binary() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    let dir = exe.parent().and_then(Path::parent).expect("the test lies in target/<profile>/deps");
    let gfs = dir.join(format!("gfs{}", std::env::consts::EXE_SUFFIX));
    assert!(gfs.is_file(), "{} is missing: the workspace's test command builds it, or `cargo build --release --bin gfs`", gfs.display());
    gfs
}

/// The entries of `dir`, sorted, with the extension `ext` if given.
fn entries(dir: &Path, ext: Option<&str>) -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("an entry").path())
        .filter(|p| ext.is_none_or(|x| p.extension().is_some_and(|e| e == x)))
        .collect();
    paths.sort();
    paths
}

#[test]
fn the_gfs_on_a_runs_exported_files_reproduces_its_thickness_and_surface_checks() {
    reproduce_from_files(false);
}

/// The same from the raw frames (`outputs.scan_frames`: the GFS's averaging is redone from
/// files too) with the GFS's multipath correction: the scans carry the modulation
/// frequencies it needs (meta.json's `modulation_mhz`), and `--multipath-correction`
/// corrects them as the run did.
#[test]
fn the_raw_frames_of_a_run_with_the_multipath_correction_reproduce_its_checks() {
    reproduce_from_files(true);
}

/// Runs a reduced quickstart, its scans written averaged, or (`frames_and_multipath`) as
/// raw frames with the multipath correction on, then redoes its step I checks from its
/// files alone.
fn reproduce_from_files(frames_and_multipath: bool) {
    let multipath_correction = frames_and_multipath;
    let mut edits = small_panel(&["I"]);
    edits.push(("outputs.scans", toml::Value::Boolean(true)));
    edits.push(("outputs.scan_frames", toml::Value::Boolean(frames_and_multipath)));
    edits.push(("gfs.multipath_correction", toml::Value::Boolean(multipath_correction)));
    // Patches spoiled after step I, so that its map has undesired regions to reproduce.
    edits.push(("defects.steps", toml::Value::Array(vec!["I".into()])));
    let scenario = load("quickstart", &edits);
    let dir = tempfile::tempdir().expect("a temporary directory");
    let out = dir.path();
    let report = scenarios::runner::run_to_dir(&scenario, out, false, None).unwrap_or_else(|e| panic!("{e:#}"));
    assert!(report.classification["I"].contains_key("robotic_flat"), "a surface check of step I");

    // Only the files: the scan's view directories, the calibration files, the design.
    let scans = entries(&out.join("scan_I_0"), None);
    assert!(!scans.is_empty() && scans.len().is_multiple_of(4), "the four cameras' views: {scans:?}");
    let raw = scans.iter().all(|v| v.join("frame_00_depth_c16.npy").is_file() && !v.join("depth.npy").exists());
    assert_eq!(raw, frames_and_multipath, "raw frames only with outputs.scan_frames");
    let calibrations = CalibrationSet::read(&entries(&out.join("calibration"), Some("json"))).expect("calibration files");
    let views = gfs::scan::load_views(&scans, &calibrations, &LoadOptions { multipath_correction, ..LoadOptions::default() }).expect("the scans");
    let design = DesignMesh::from_file(&out.join("design_gfrc.stl")).expect("the design export");
    let grid = DesignGrid::new(&design, scenario.design.check_cell_m).expect("a grid");

    // Thickness: the fused deviation of every cell, as the run's map gives it.
    let wet = FusionConfig { wet: true, wet_min_incidence_rad: scenario.gfs.wet_min_incidence_deg.to_radians(), ..FusionConfig::default() };
    let fused = fusion::fuse(&grid, &views, &wet).expect("fuses");
    let map = gfs::io::ply::read(&out.join("thickness_I_0/thickness.ply")).expect("the run's thickness map");
    let run_mm: Vec<u32> = map.scalar("deviation_mm").expect("deviation_mm").iter().map(|v| v.to_bits()).collect();
    let files_mm: Vec<u32> = (0..grid.len()).filter(|&i| grid.is_on_design(i)).map(|i| (fused.deviation_m[i] * 1e3).to_bits()).collect();
    assert!(fused.stats.accepted > 0);
    assert!(run_mm == files_mm, "the fused deviations differ from the run's in {} of {} cells", run_mm.iter().zip(&files_mm).filter(|(a, b)| a != b).count(), run_mm.len());
    if multipath_correction {
        // Not vacuous: without the correction the same files fuse to another map.
        let uncorrected = gfs::scan::load_views(&scans, &calibrations, &LoadOptions::default()).expect("the scans");
        let plain = fusion::fuse(&grid, &uncorrected, &wet).expect("fuses");
        let differ = (0..grid.len()).filter(|&i| grid.is_on_design(i) && plain.deviation_m[i].to_bits() != fused.deviation_m[i].to_bits()).count();
        assert!(differ > 0, "the correction changed no cell");
    }

    // Surface: the run's step I model on the same views gives the run's map, file for file.
    let model = SurfaceModel::load(&out.join("models/classifier_I.json"), Some(CheckedStep::I)).expect("the run's model");
    let options = QualityOptions {
        footprint_m2: scenario.gfs.footprint_m2,
        bilateral_sigma_px: scenario.gfs.bilateral_sigma_px,
        wet_min_incidence_rad: scenario.gfs.wet_min_incidence_rad(),
        ..QualityOptions::default()
    };
    let check = surface_map::check_part(&grid, &model, &views, &options).expect("checks the surface");
    assert!(check.map.areas.undesired_m2 > 0.0, "the spoiled patches: {:?}", check.map.areas);
    let again = out.join("from_files");
    surface_map::write_outputs(&again, &grid, &check.map).expect("writes the map");
    for name in ["quality.ply", "quality.png", "summary.json"] {
        let read = |d: &Path| std::fs::read(d.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(read(&out.join("quality_I_0")) == read(&again), "{name} differs from the run's");
    }

    // The commands: the run's script redoes both checks with the `gfs` binary and compares
    // every file with the run's.
    let script = std::process::Command::new("sh").arg(scenarios::gfs_checks::SCRIPT).current_dir(out).env("GFS", gfs_binary()).output().expect("runs sh");
    let stdout = String::from_utf8_lossy(&script.stdout);
    assert!(script.status.success() && stdout.contains("all 2 checks redone: the same files"), "{stdout}{}", String::from_utf8_lossy(&script.stderr));
    let text = std::fs::read_to_string(out.join(scenarios::gfs_checks::SCRIPT)).expect("the script");
    assert_eq!(text.contains("--multipath-correction"), multipath_correction, "{text}");
}
