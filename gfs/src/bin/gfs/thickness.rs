//! `gfs thickness`: fuse scans on the design, check thickness, write the map and actions.

use std::path::PathBuf;

use anyhow::{Context, bail};
use gfs::calibration_file::CalibrationSet;
use gfs::check_flags::{ThicknessFlags, ThicknessSettings};
use gfs::design::DesignMesh;
use gfs::design_grid::DesignGrid;
use gfs::fusion::{self, FusionConfig};
use gfs::scan;
use gfs::thickness;

/// Arguments of `gfs thickness`.
#[derive(clap::Args)]
pub struct Args {
    /// Scans: camera scan directories (meta.json, pose.json, frames or depth) or
    /// georeferenced PLY clouds in the base frame (see the gfs README, "Scans").
    #[arg(long, required = true, num_args = 1..)]
    scan: Vec<PathBuf>,
    /// Design mesh (OBJ, STL or PLY), base frame, metres, normals away from the mould.
    #[arg(long)]
    design: PathBuf,
    /// Output directory for thickness.ply, thickness.png and summary.json.
    #[arg(long)]
    out: PathBuf,
    /// Calibration files (hand_eye per camera, optional depth, reflectance, deposition).
    #[arg(long, num_args = 1..)]
    calibration: Vec<PathBuf>,
    /// Scans of an earlier state (e.g. the bare mould): check the layer thickness added
    /// since then instead of the deviation from the design.
    #[arg(long, num_args = 1..)]
    reference_scan: Vec<PathBuf>,
    /// The check's settings.
    #[command(flatten)]
    flags: ThicknessFlags,
}

/// Runs `gfs thickness`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let flags = &args.flags;
    let ThicknessSettings { check: config, fusion: fusion_config, loading, cell_m } = flags.settings()?;
    let calibrations = CalibrationSet::read(&args.calibration)?;
    let design = DesignMesh::from_file(&args.design)?;
    let grid = DesignGrid::new(&design, cell_m).with_context(|| format!("design {}", args.design.display()))?;
    let views = scan::load_views(&args.scan, &calibrations, &loading)?;
    // The library's errors name its SI parameters; these name the flags they came from.
    let fusing = || format!("fusing the scans (--wet-cone-deg {}, --max-incidence-deg {})", flags.wet_cone_deg, flags.max_incidence_deg);
    let checking = || {
        let target = flags.target_mm.map_or(String::new(), |t| format!(", --target-mm {t}"));
        format!("checking the thickness (--low {}, --high {}{target})", flags.low, flags.high)
    };
    let fused = fusion::fuse(&grid, &views, &fusion_config).with_context(fusing)?;
    let deposition = calibrations.deposition();
    let report = if args.reference_scan.is_empty() {
        thickness::check_deviation(&grid, &fused, &config, &deposition).with_context(checking)?
    } else {
        let earlier_views = scan::load_views(&args.reference_scan, &calibrations, &loading)?;
        let earlier = fusion::fuse(&grid, &earlier_views, &FusionConfig { wet: false, ..fusion_config }).with_context(fusing)?;
        thickness::check_layer(&grid, &fused, &earlier, &config, &deposition).with_context(checking)?
    };
    if fused.stats.accepted == 0 {
        bail!(
            "no observation of the {} scans lies on the design surface ({} offered: {} off the design, {} gross, {} grazing, {} wet near-orthogonal)",
            args.scan.len(),
            fused.stats.observations,
            fused.stats.off_design,
            fused.stats.gross,
            fused.stats.grazing,
            fused.stats.wet_orthogonal
        );
    }
    let summary = thickness::write_outputs(&args.out, &grid, &fused, &report)?;
    println!(
        "decision: {:?}; too little {:.4} m2, sufficient {:.4} m2, too much {:.4} m2, unobserved {:.4} m2; {} actions; wrote {}",
        summary.decision,
        summary.areas.too_little_m2,
        summary.areas.sufficient_m2,
        summary.areas.too_much_m2,
        summary.areas.unobserved_m2,
        summary.actions.len(),
        args.out.display()
    );
    Ok(())
}
