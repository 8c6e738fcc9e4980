//! `gfs surface`: the surface check of a part from its scans, on the design, with the
//! regions to work again.

use std::path::PathBuf;

use anyhow::{Context, bail};
use gfs::calibration_file::CalibrationSet;
use gfs::check_flags::{SurfaceFlags, SurfaceSettings};
use gfs::design::DesignMesh;
use gfs::design_grid::DesignGrid;
use gfs::model_file::SurfaceModel;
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
    /// The check's settings.
    #[command(flatten)]
    flags: SurfaceFlags,
}

/// Runs `gfs surface`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let SurfaceSettings { options, loading, cell_m } = args.flags.settings()?;
    let model = SurfaceModel::load(&args.model, None)?;
    let calibrations = CalibrationSet::read(&args.calibration)?;
    let design = DesignMesh::from_file(&args.design)?;
    let grid = DesignGrid::new(&design, cell_m).with_context(|| format!("design {}", args.design.display()))?;
    let views = scan::load_views(&args.scan, &calibrations, &loading)?;
    let check = surface_map::check_part(&grid, &model, &views, &options).map_err(|err| {
        // The library names a view by its index; the user gave it as a path.
        let context = match &err {
            surface_map::PartCheckError::View { index, .. } => format!("scan {}", args.scan[*index].display()),
            surface_map::PartCheckError::Map(_) => format!("design {} (--cell-mm {})", args.design.display(), args.flags.cell_mm),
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
