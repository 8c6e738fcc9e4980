//! `gfs calibrate depth|reflectance|hand-eye|deposition`: fit a calibration from capture
//! files and write a calibration file.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use gfs::acquisition::{AcquisitionConfig, AveragedFrame};
use gfs::calibration_file::{Calibration, CalibrationFile};
use gfs::cloud::OrganizedCloud;
use gfs::deposition::{DepositionRelation, TestPass};
use gfs::depth_compensation::{DepthCompensation, DepthFitConfig, PlaneCapture, PlaneInCamera};
use gfs::hand_eye::{self, PointObservation, PoseObservation};
use gfs::io;
use gfs::pose::ControllerPose;
use gfs::reflectance::{ReflectanceCalibration, ReflectanceCapture, ReflectanceFitConfig};
use gfs::scan::{CameraScan, Scan};
use gfs::sphere;
use serde::Deserialize;

/// Which calibration to fit.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Depth error compensation from captures of a plane at known poses: each capture is a
    /// scan directory with a plane.json `{"normal": [x, y, z], "distance_m": d}` (camera
    /// frame) and optionally "temperature_c" in its meta.json.
    Depth(DepthArgs),
    /// Intensity to reflectance from captures of a flat target of known reflectance: each
    /// capture is a scan directory with a target.json `{"reflectance": r}`, "exposure_us"
    /// in its meta.json and optionally a mask.png (non-zero on the target).
    Reflectance(ReflectanceArgs),
    /// Hand–eye transform from robot poses and target observations.
    HandEye(HandEyeArgs),
    /// Nozzle deposition relation from a CSV of test rasters with the header
    /// `speed_m_per_s,standoff_m,line_spacing_m,thickness_m` (the raster's mean thickness).
    Deposition(DepositionArgs),
}

/// Arguments of `gfs calibrate depth`.
#[derive(clap::Args)]
pub struct DepthArgs {
    /// Capture directories.
    #[arg(long, required = true, num_args = 1..)]
    capture: Vec<PathBuf>,
    /// Camera id written to the file (default: meta.json's camera_id).
    #[arg(long)]
    camera: Option<String>,
    /// Output calibration file.
    #[arg(long)]
    out: PathBuf,
    /// Degree of the distance polynomial.
    #[arg(long, default_value_t = 2)]
    poly_degree: usize,
    /// Harmonics of the cyclic error (0: none).
    #[arg(long, default_value_t = 2)]
    harmonics: usize,
    /// Period of the cyclic error, mm (default: searched).
    #[arg(long)]
    cycle_period_mm: Option<f64>,
    /// Fit a temperature drift term (captures need temperature_c).
    #[arg(long)]
    temperature: bool,
    /// No per-pixel offset map.
    #[arg(long)]
    no_offset_map: bool,
}

/// Arguments of `gfs calibrate reflectance`.
#[derive(clap::Args)]
pub struct ReflectanceArgs {
    /// Capture directories.
    #[arg(long, required = true, num_args = 1..)]
    capture: Vec<PathBuf>,
    /// Camera id written to the file (default: meta.json's camera_id).
    #[arg(long)]
    camera: Option<String>,
    /// A depth calibration file to apply to the captures first.
    #[arg(long)]
    depth_calibration: Option<PathBuf>,
    /// Output calibration file.
    #[arg(long)]
    out: PathBuf,
    /// Intensities at or above this are saturated.
    #[arg(long, default_value_t = 65000.0)]
    saturation: f32,
}

/// Arguments of `gfs calibrate hand-eye`.
#[derive(clap::Args)]
pub struct HandEyeArgs {
    /// JSON list of observations: `{"pose": {"position_mm", "quaternion_wxyz"},
    /// "target_in_camera_m": [x, y, z], "target": k}` (points, e.g. sphere centres) or
    /// `{"pose": ..., "camera_from_target": {"position_m", "quaternion_wxyz"}}` (poses).
    #[arg(long, conflicts_with = "scan")]
    observations: Option<PathBuf>,
    /// Scan directories of a sphere target (meta.json, pose.json, depth; optional
    /// target.json `{"sphere": k}` for several spheres); needs --sphere-radius-mm.
    #[arg(long, num_args = 1..)]
    scan: Vec<PathBuf>,
    /// Radius of the sphere target, mm.
    #[arg(long)]
    sphere_radius_mm: Option<f64>,
    /// Inlier tolerance of the sphere fit, mm.
    #[arg(long, default_value_t = 1.5)]
    sphere_tolerance_mm: f64,
    /// A depth calibration file to apply to the scans first.
    #[arg(long)]
    depth_calibration: Option<PathBuf>,
    /// Camera id written to the file.
    #[arg(long)]
    camera: String,
    /// Output calibration file.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `gfs calibrate deposition`.
#[derive(clap::Args)]
pub struct DepositionArgs {
    /// CSV of test passes.
    #[arg(long)]
    passes: PathBuf,
    /// Output calibration file.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `gfs calibrate ...`.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Depth(a) => depth(a),
        Command::Reflectance(a) => reflectance(a),
        Command::HandEye(a) => hand_eye(a),
        Command::Deposition(a) => deposition(a),
    }
}

fn camera_scan(path: &Path) -> anyhow::Result<CameraScan> {
    match Scan::load(path)? {
        Scan::Camera(scan) => Ok(*scan),
        Scan::Cloud(_) => bail!("capture {} must be a scan directory, not a cloud", path.display()),
    }
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("invalid {}", path.display()))
}

/// The camera id: the flag, or the captures' common meta.json camera_id.
fn camera_id(flag: Option<String>, scans: &[CameraScan]) -> anyhow::Result<String> {
    if let Some(id) = flag {
        return Ok(id);
    }
    let ids: Vec<&str> = scans.iter().filter_map(|s| s.camera_id.as_deref()).collect();
    match ids.first() {
        Some(first) if ids.len() == scans.len() && ids.iter().all(|i| i == first) => Ok((*first).to_string()),
        _ => bail!("the captures do not all name the same camera_id in meta.json: give --camera"),
    }
}

fn same_intrinsics(scans: &[CameraScan]) -> anyhow::Result<()> {
    if let Some(s) = scans.iter().find(|s| s.intrinsics != scans[0].intrinsics) {
        bail!("capture {} has other intrinsics than {}", s.path.display(), scans[0].path.display());
    }
    Ok(())
}

fn depth_calibration(path: Option<&Path>) -> anyhow::Result<Option<DepthCompensation>> {
    let Some(path) = path else { return Ok(None) };
    let file = CalibrationFile::read(path)?;
    match file.calibration {
        Calibration::Depth(d) => Ok(Some(d)),
        _ => Err(file.wrong_kind(path, "depth").into()),
    }
}

fn compensated(scan: &CameraScan, compensation: Option<&DepthCompensation>) -> anyhow::Result<AveragedFrame> {
    let mut frame = scan.averaged(&AcquisitionConfig::default())?;
    if let Some(c) = compensation {
        c.apply(&mut frame.depth_m, scan.conditions.temperature_c).with_context(|| format!("capture {}", scan.path.display()))?;
    }
    Ok(frame)
}

fn depth(args: DepthArgs) -> anyhow::Result<()> {
    let scans: Vec<CameraScan> = args.capture.iter().map(|p| camera_scan(p)).collect::<anyhow::Result<_>>()?;
    same_intrinsics(&scans)?;
    let camera = camera_id(args.camera, &scans)?;
    let mut captures = Vec::with_capacity(scans.len());
    for scan in &scans {
        let plane: PlaneInCamera = read_json(&scan.path.join("plane.json"))?;
        let frame = scan.averaged(&AcquisitionConfig::default())?;
        captures.push(PlaneCapture { depth_m: frame.depth_m, plane, temperature_c: scan.conditions.temperature_c });
    }
    let config = DepthFitConfig {
        poly_degree: args.poly_degree,
        harmonics: args.harmonics,
        cycle_period_m: args.cycle_period_mm.map(|p| p * 1e-3),
        offset_map: !args.no_offset_map,
        temperature: args.temperature,
        ..DepthFitConfig::default()
    };
    let (model, report) = DepthCompensation::fit(&captures, &scans[0].intrinsics, &config)?;
    println!(
        "depth compensation of {camera}: rms {:.3} mm before, {:.3} mm after, cyclic period {:.1} mm",
        report.rms_before_m * 1e3,
        report.rms_after_m * 1e3,
        model.cycle_period_m * 1e3
    );
    CalibrationFile::new(Some(&camera), Calibration::Depth(model), serde_json::to_value(&report)?).write(&args.out)?;
    Ok(())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetJson {
    reflectance: Option<f64>,
    sphere: Option<usize>,
}

fn reflectance(args: ReflectanceArgs) -> anyhow::Result<()> {
    let scans: Vec<CameraScan> = args.capture.iter().map(|p| camera_scan(p)).collect::<anyhow::Result<_>>()?;
    same_intrinsics(&scans)?;
    let camera = camera_id(args.camera, &scans)?;
    let compensation = depth_calibration(args.depth_calibration.as_deref())?;
    let mut captures = Vec::with_capacity(scans.len());
    for scan in &scans {
        let target: TargetJson = read_json(&scan.path.join("target.json"))?;
        let Some(reflectance) = target.reflectance else {
            bail!("{} has no \"reflectance\"", scan.path.join("target.json").display());
        };
        let Some(exposure_us) = scan.conditions.exposure_us else {
            bail!("{} has no \"exposure_us\"", scan.path.join("meta.json").display());
        };
        let mask_path = scan.path.join("mask.png");
        let mask = if mask_path.is_file() { Some(io::png16::read_u8(&mask_path)?) } else { None };
        let frame = compensated(scan, compensation.as_ref())?;
        captures.push(ReflectanceCapture { depth_m: frame.depth_m, intensity: frame.intensity, exposure_us, reflectance, mask });
    }
    let config = ReflectanceFitConfig { saturation: args.saturation, ..ReflectanceFitConfig::default() };
    let model = ReflectanceCalibration::fit(&captures, &scans[0].intrinsics, &config)?;
    println!(
        "reflectance calibration of {camera}: {} samples, rms log residual {:.4}, exposure exponent {:.3}",
        model.samples, model.rms_log_residual, model.exposure_exponent
    );
    let report = serde_json::json!({ "samples": model.samples, "rms_log_residual": model.rms_log_residual });
    CalibrationFile::new(Some(&camera), Calibration::Reflectance(model), report).write(&args.out)?;
    Ok(())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObservationJson {
    pose: ControllerPose,
    target_in_camera_m: Option<[f64; 3]>,
    target: Option<usize>,
    camera_from_target: Option<IsometryJson>,
}

#[derive(Deserialize)]
struct IsometryJson(#[serde(with = "gfs::hand_eye::isometry_json")] nalgebra::Isometry3<f64>);

fn hand_eye(args: HandEyeArgs) -> anyhow::Result<()> {
    let calibration = if let Some(path) = &args.observations {
        let list: Vec<ObservationJson> = read_json(path)?;
        let mut points = Vec::new();
        let mut poses = Vec::new();
        for (i, o) in list.iter().enumerate() {
            let base_from_tool0 = o.pose.base_from_tool0().with_context(|| format!("{} observation {i}", path.display()))?;
            match (o.target_in_camera_m, &o.camera_from_target) {
                (Some(p), None) => points.push(PointObservation {
                    base_from_tool0,
                    target_in_camera: nalgebra::Point3::from(p),
                    target: o.target.unwrap_or(0),
                }),
                (None, Some(c)) => poses.push(PoseObservation { base_from_tool0, camera_from_target: c.0 }),
                _ => bail!("{} observation {i}: give exactly one of target_in_camera_m and camera_from_target", path.display()),
            }
        }
        match (points.is_empty(), poses.is_empty()) {
            (false, true) => hand_eye::calibrate_from_points(&points)?,
            (true, false) => hand_eye::calibrate_from_poses(&poses)?,
            _ => bail!("{}: observations must be all points or all poses", path.display()),
        }
    } else {
        if args.scan.is_empty() {
            bail!("give --observations FILE or --scan DIR... with --sphere-radius-mm");
        }
        let Some(radius_mm) = args.sphere_radius_mm.filter(|r| r.is_finite() && *r > 0.0) else {
            bail!("--scan needs --sphere-radius-mm (a radius > 0)");
        };
        let compensation = depth_calibration(args.depth_calibration.as_deref())?;
        let mut observations = Vec::with_capacity(args.scan.len());
        for (index, path) in args.scan.iter().enumerate() {
            let scan = camera_scan(path)?;
            let Some(pose) = scan.pose else { bail!("scan {} has no pose.json", path.display()) };
            let frame = compensated(&scan, compensation.as_ref())?;
            let cloud = OrganizedCloud::from_depth(&frame.depth_m, &scan.intrinsics)?;
            let points: Vec<nalgebra::Point3<f64>> =
                cloud.points.iter().filter(|p| p.x.is_finite()).map(|p| p.cast::<f64>()).collect();
            let fit = sphere::fit_sphere(&points, radius_mm * 1e-3, args.sphere_tolerance_mm * 1e-3, 200, index as u64)
                .with_context(|| format!("scan {}", path.display()))?;
            let target_path = path.join("target.json");
            let target = if target_path.is_file() { read_json::<TargetJson>(&target_path)?.sphere.unwrap_or(0) } else { 0 };
            observations.push(PointObservation { base_from_tool0: pose.base_from_tool0()?, target_in_camera: fit.centre, target });
        }
        hand_eye::calibrate_from_points(&observations)?
    };
    let t = calibration.tool0_from_camera.translation.vector;
    println!(
        "hand-eye of {}: t = [{:.2}, {:.2}, {:.2}] mm, rms residual {:.3} mm, sigma t {:.3} mm, sigma r {:.4} deg",
        args.camera,
        t.x * 1e3,
        t.y * 1e3,
        t.z * 1e3,
        calibration.rms_residual_m * 1e3,
        calibration.translation_sigma_m.iter().map(|s| s * s).sum::<f64>().sqrt() * 1e3,
        calibration.rotation_sigma_rad.iter().map(|s| s * s).sum::<f64>().sqrt().to_degrees()
    );
    let report = serde_json::json!({ "observations": calibration.observations, "rms_residual_m": calibration.rms_residual_m });
    CalibrationFile::new(Some(&args.camera), Calibration::HandEye(calibration), report).write(&args.out)?;
    Ok(())
}

fn deposition(args: DepositionArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.passes).with_context(|| format!("cannot read {}", args.passes.display()))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().map(|(_, l)| l.split(',').map(str::trim).collect()).unwrap_or_default();
    let column = |name: &str| {
        header.iter().position(|h| *h == name).with_context(|| {
            format!("{}: header must name speed_m_per_s, standoff_m, line_spacing_m and thickness_m (missing {name})", args.passes.display())
        })
    };
    let (cs, co, cl, ct) = (column("speed_m_per_s")?, column("standoff_m")?, column("line_spacing_m")?, column("thickness_m")?);
    let mut passes = Vec::new();
    for (n, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let value = |c: usize| -> anyhow::Result<f64> {
            let f = fields.get(c).with_context(|| format!("{} line {}: too few columns", args.passes.display(), n + 1))?;
            f.parse().with_context(|| format!("{} line {}: {f:?} is not a number", args.passes.display(), n + 1))
        };
        passes.push(TestPass { speed_m_per_s: value(cs)?, standoff_m: value(co)?, line_spacing_m: value(cl)?, thickness_m: value(ct)? });
    }
    let relation = DepositionRelation::fit(&passes)?;
    println!(
        "deposition: thickness = {:.4e} / (speed^{:.3} standoff^{:.3}) on lines {:.1} mm apart, {} passes, rms log residual {:.4}",
        relation.k,
        relation.speed_exponent,
        relation.standoff_exponent,
        relation.line_spacing_m * 1e3,
        relation.passes,
        relation.rms_log_residual
    );
    let report = serde_json::json!({ "passes": relation.passes, "rms_log_residual": relation.rms_log_residual });
    CalibrationFile::new(None, Calibration::Deposition(relation), report).write(&args.out)?;
    Ok(())
}
