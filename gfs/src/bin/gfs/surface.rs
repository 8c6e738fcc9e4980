//! `gfs surface`: the surface check of a part from its scans, on the design, with the
//! regions to work again.

use std::path::PathBuf;

use anyhow::{Context, bail};
use gfs::calibration_file::CalibrationSet;
use gfs::design::DesignMesh;
use gfs::design_grid::DesignGrid;
use gfs::model_file::SurfaceModel;
use gfs::quality::QualityOptions;
use gfs::scan;
use gfs::surface_map;

/// Arguments of `gfs surface`.
#[derive(clap::Args)]
pub struct Args {
    /// Camera scan directories of the part (meta.json, pose.json, frames or depth with
    /// intensity; see the gfs README, "Scans"). Georeferenced PLY clouds cannot be
    /// classified: the features are computed in the camera's image.
    #[arg(long, required = true, num_args = 1..)]
    scan: Vec<PathBuf>,
    /// Design mesh (OBJ, STL or PLY) of the surface just worked, base frame, metres,
    /// normals away from the mould.
    #[arg(long)]
    design: PathBuf,
    /// Model file of the step just worked, from `gfs train`.
    #[arg(long)]
    model: PathBuf,
    /// Calibration files: hand_eye and reflectance per camera (the features need the
    /// reflectance), optional depth.
    #[arg(long, required = true, num_args = 1..)]
    calibration: Vec<PathBuf>,
    /// Output directory for quality.ply, quality.png and summary.json.
    #[arg(long)]
    out: PathBuf,
    /// Grid cell size on the design, mm.
    #[arg(long, default_value_t = 2.0)]
    cell_mm: f64,
    /// Tool footprint, mm²: undesired patches smaller than this are removed from each
    /// view's map, and smaller regions on the part are listed but not worked again.
    #[arg(long, default_value_t = 2500.0)]
    footprint_mm2: f64,
    /// Spatial sigma of the bilateral filter of the probabilities, pixels.
    #[arg(long, default_value_t = QualityOptions::default().bilateral_sigma_px)]
    bilateral_sigma_px: f64,
    /// The surface is wet: pixels seen within --wet-cone-deg of orthogonal are not
    /// classified (their glints read as texture); another view covers them.
    #[arg(long)]
    wet: bool,
    /// Half-angle of the cone around the normal in which wet pixels are left out, degrees.
    #[arg(long, default_value_t = 10.0)]
    wet_cone_deg: f64,
    #[command(flatten)]
    views: crate::views::ViewArgs,
}

/// Runs `gfs surface`.
pub fn run(args: Args) -> anyhow::Result<()> {
    for (name, value) in [("--cell-mm", args.cell_mm), ("--footprint-mm2", args.footprint_mm2), ("--wet-cone-deg", args.wet_cone_deg), ("--bilateral-sigma-px", args.bilateral_sigma_px)] {
        if !(value.is_finite() && value > 0.0) {
            bail!("{name} {value} must be a positive number");
        }
    }
    if args.wet_cone_deg >= 90.0 {
        bail!("--wet-cone-deg {} must be below 90", args.wet_cone_deg);
    }
    let options = QualityOptions {
        footprint_m2: args.footprint_mm2 * 1e-6,
        bilateral_sigma_px: args.bilateral_sigma_px,
        wet_min_incidence_rad: args.wet.then(|| args.wet_cone_deg.to_radians()),
        ..QualityOptions::default()
    };
    let loading = args.views.options();
    let model = SurfaceModel::load(&args.model, None)?;
    let calibrations = CalibrationSet::read(&args.calibration)?;
    let design = DesignMesh::from_file(&args.design)?;
    let grid = DesignGrid::new(&design, args.cell_mm * 1e-3).with_context(|| format!("design {}", args.design.display()))?;
    let views = scan::load_views(&args.scan, &calibrations, &loading)?;
    let check = surface_map::check_part(&grid, &model, &views, &options).map_err(|err| {
        // The library names a view by its index; the user gave it as a path.
        let context = match &err {
            surface_map::PartCheckError::View { index, .. } => format!("scan {}", args.scan[*index].display()),
            surface_map::PartCheckError::Map(_) => format!("design {} (--cell-mm {})", args.design.display(), args.cell_mm),
        };
        anyhow::Error::new(err).context(context)
    })?;
    if check.views.is_empty() {
        bail!("none of the {} scans has a valid pixel", args.scan.len());
    }
    let summary = surface_map::write_outputs(&args.out, &grid, &check.map)?;
    let to_work: Vec<_> = summary.regions.iter().filter(|r| r.actionable).collect();
    println!(
        "step {}: {:.1} % of the observed surface desired, {:.1} % of the judged area observed; {} region(s) to work again ({:.4} m2), {} smaller than the footprint left; wrote {}",
        model.step.name(),
        100.0 * summary.desired_fraction,
        100.0 * summary.observed_fraction,
        to_work.len(),
        to_work.iter().fold(0.0, |sum, r| sum + r.geometry.area_m2),
        summary.regions.len() - to_work.len(),
        args.out.display()
    );
    Ok(())
}
