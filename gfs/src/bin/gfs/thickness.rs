//! `gfs thickness`: fuse scans on the design, check thickness, write the map and actions.

use std::path::PathBuf;

use anyhow::{Context, bail};
use gfs::calibration_file::CalibrationSet;
use gfs::deposition::NozzleLimits;
use gfs::design::DesignMesh;
use gfs::design_grid::DesignGrid;
use gfs::fusion::{self, FusionConfig};
use gfs::scan;
use gfs::thickness::{self, ThicknessConfig};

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
    /// Lower threshold, mm: deviation from the design (or layer thickness with
    /// --reference-scan) below which there is too little material.
    #[arg(long, allow_negative_numbers = true)]
    low: f64,
    /// Upper threshold, mm: above it there is too much material.
    #[arg(long, allow_negative_numbers = true)]
    high: f64,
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
    /// The surface is wet: drop near-orthogonal observations.
    #[arg(long)]
    wet: bool,
    /// Half-angle of the cone around the normal in which wet observations are dropped, degrees.
    #[arg(long, default_value_t = 10.0)]
    wet_cone_deg: f64,
    /// Observations more inclined than this to the design normal are dropped, degrees.
    #[arg(long, default_value_t = 75.0)]
    max_incidence_deg: f64,
    /// Grid cell size on the design, mm.
    #[arg(long, default_value_t = 2.0)]
    cell_mm: f64,
    /// Smallest region that triggers an action (the tool footprint), mm².
    #[arg(long, default_value_t = 10_000.0)]
    min_area_mm2: f64,
    /// How far beyond a too-thin region a correction deposits, mm (margin plus footprint
    /// half-width); a correction then adds no more than the cells it reaches can take
    /// (default 0: unlimited).
    #[arg(long, default_value_t = 0.0)]
    correction_reach_mm: f64,
    /// Value corrections aim at, mm (default: 0 within the thresholds, or their middle in
    /// layer mode).
    #[arg(long, allow_negative_numbers = true)]
    target_mm: Option<f64>,
    /// Preferred stand-off of a correction's passes, mm (the nozzle's nominal one).
    #[arg(long, default_value_t = NozzleLimits::default().standoff_nominal_m * 1e3)]
    nozzle_standoff_mm: f64,
    /// Fastest traverse speed of a correction's passes, mm/s.
    #[arg(long, default_value_t = NozzleLimits::default().speed_max_m_per_s * 1e3)]
    nozzle_max_speed_mm_s: f64,
    /// Line spacing of a correction's raster, mm.
    #[arg(long, default_value_t = NozzleLimits::default().line_spacing_m * 1e3)]
    line_spacing_mm: f64,
    #[command(flatten)]
    views: crate::views::ViewArgs,
}

/// Runs `gfs thickness`.
pub fn run(args: Args) -> anyhow::Result<()> {
    for (name, value) in [("--low", args.low), ("--high", args.high), ("--cell-mm", args.cell_mm), ("--min-area-mm2", args.min_area_mm2), ("--correction-reach-mm", args.correction_reach_mm)] {
        if !value.is_finite() {
            bail!("{name} {value} is not a finite number");
        }
    }
    if args.low >= args.high {
        bail!("--low {} mm must be below --high {} mm", args.low, args.high);
    }
    let config = ThicknessConfig {
        low_m: args.low * 1e-3,
        high_m: args.high * 1e-3,
        target_m: args.target_mm.map(|t| t * 1e-3),
        min_region_area_m2: args.min_area_mm2 * 1e-6,
        correction_reach_m: args.correction_reach_mm * 1e-3,
        nozzle: NozzleLimits {
            standoff_nominal_m: args.nozzle_standoff_mm * 1e-3,
            speed_max_m_per_s: args.nozzle_max_speed_mm_s * 1e-3,
            line_spacing_m: args.line_spacing_mm * 1e-3,
            ..NozzleLimits::default()
        },
    };
    config.nozzle.validate().with_context(|| {
        format!(
            "the nozzle limits (--nozzle-standoff-mm {}, --nozzle-max-speed-mm-s {}, --line-spacing-mm {})",
            args.nozzle_standoff_mm, args.nozzle_max_speed_mm_s, args.line_spacing_mm
        )
    })?;
    let fusion_config = FusionConfig {
        wet: args.wet,
        wet_min_incidence_rad: args.wet_cone_deg.to_radians(),
        max_incidence_rad: args.max_incidence_deg.to_radians(),
        ..FusionConfig::default()
    };
    let loading = args.views.options();
    let calibrations = CalibrationSet::read(&args.calibration)?;
    let design = DesignMesh::from_file(&args.design)?;
    let grid = DesignGrid::new(&design, args.cell_mm * 1e-3).with_context(|| format!("design {}", args.design.display()))?;
    let views = scan::load_views(&args.scan, &calibrations, &loading)?;
    // The library's errors name its SI parameters; these name the flags they came from.
    let fusing = || format!("fusing the scans (--wet-cone-deg {}, --max-incidence-deg {})", args.wet_cone_deg, args.max_incidence_deg);
    let checking = || {
        let target = args.target_mm.map_or(String::new(), |t| format!(", --target-mm {t}"));
        format!("checking the thickness (--low {}, --high {}{target})", args.low, args.high)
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
