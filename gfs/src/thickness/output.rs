//! The check's files: `thickness.ply`, `thickness.png` and `summary.json`.

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::check::{Action, CheckMode, ClassAreas, Decision, Region, ThicknessReport};
use crate::design_grid::DesignGrid;
use crate::fusion::{FusedSurface, FusionStats};
use crate::heatmap::{self, HeatmapInput};
use crate::io::{self, IoError, ply::PointCloud};

/// Version of the `summary.json` layout.
pub const SUMMARY_VERSION: u32 = 1;

/// Errors of writing the outputs.
#[derive(Debug, Error)]
pub enum OutputError {
    /// A file could not be written.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The report does not belong to the grid and fused surface.
    #[error("thickness report has {report} cells, the grid {grid} and the fused surface {fused}")]
    Mismatch {
        /// Cells in the report.
        report: usize,
        /// Cells in the grid.
        grid: usize,
        /// Cells in the fused surface.
        fused: usize,
    },
}

/// The content of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Layout version ([`SUMMARY_VERSION`]).
    pub version: u32,
    /// What was checked.
    pub mode: CheckMode,
    /// The overall decision.
    pub decision: Decision,
    /// Lower threshold, metres.
    pub low_m: f64,
    /// Upper threshold, metres.
    pub high_m: f64,
    /// Target value of corrections, metres.
    pub target_m: f64,
    /// Smallest actionable region, square metres.
    pub min_region_area_m2: f64,
    /// Grid cell size, metres.
    pub cell_size_m: f64,
    /// Area per class.
    pub areas: ClassAreas,
    /// RMS of the checked value over observed cells, metres.
    pub rms_value_m: f64,
    /// Fusion statistics.
    pub fusion: FusionStats,
    /// All regions (actionable or not).
    pub regions: Vec<Region>,
    /// The actions.
    pub actions: Vec<Action>,
}

impl Summary {
    /// The summary of a report.
    pub fn new(grid: &DesignGrid, fused: &FusedSurface, report: &ThicknessReport) -> Self {
        let observed: Vec<f64> = report.value_m.iter().filter(|v| v.is_finite()).map(|&v| f64::from(v)).collect();
        let rms = (observed.iter().map(|v| v * v).sum::<f64>() / observed.len().max(1) as f64).sqrt();
        Summary {
            version: SUMMARY_VERSION,
            mode: report.mode,
            decision: report.decision,
            low_m: report.config.low_m,
            high_m: report.config.high_m,
            target_m: report.target_m,
            min_region_area_m2: report.config.min_region_area_m2,
            cell_size_m: grid.cell_size_m(),
            areas: report.areas,
            rms_value_m: rms,
            fusion: fused.stats,
            regions: report.regions.clone(),
            actions: report.actions.clone(),
        }
    }
}

/// The files [`write_outputs`] writes into its directory, together.
pub const OUTPUT_FILES: [&str; 3] = ["thickness.ply", "thickness.png", "summary.json"];

/// Writes `dir/thickness.ply` (one point per design cell: the measured surface where
/// observed, the design point where not; fields `deviation_mm`, `class` (codes of
/// [`ThicknessClass`](super::ThicknessClass)), `observations`, `incidence_deg`,
/// `reflectance`, `uncertainty_mm`, and `layer_mm` in layer mode), `dir/thickness.png`
/// and `dir/summary.json`. The files are first written to a temporary directory inside
/// `dir` and moved into place only when all three are complete.
pub fn write_outputs(
    dir: &Path,
    grid: &DesignGrid,
    fused: &FusedSurface,
    report: &ThicknessReport,
) -> Result<Summary, OutputError> {
    if report.classes.len() != grid.len() || fused.deviation_m.len() != grid.len() {
        return Err(OutputError::Mismatch { report: report.classes.len(), grid: grid.len(), fused: fused.deviation_m.len() });
    }
    let summary = Summary::new(grid, fused, report);

    let cells: Vec<usize> = (0..grid.len()).filter(|&i| grid.is_on_design(i)).collect();
    let mm = |v: f32| v * 1e3;
    let mut cloud = PointCloud {
        points: cells
            .iter()
            .filter_map(|&i| {
                let d = fused.deviation_m[i];
                grid.point_at(i, if d.is_finite() { f64::from(d) } else { 0.0 })
            })
            .collect(),
        scalars: vec![
            ("deviation_mm".into(), cells.iter().map(|&i| mm(fused.deviation_m[i])).collect()),
            ("class".into(), cells.iter().map(|&i| f32::from(report.classes[i] as u8)).collect()),
            ("observations".into(), cells.iter().map(|&i| fused.observations[i] as f32).collect()),
            ("incidence_deg".into(), cells.iter().map(|&i| fused.incidence_rad[i].to_degrees()).collect()),
            ("reflectance".into(), cells.iter().map(|&i| fused.reflectance[i]).collect()),
            ("uncertainty_mm".into(), cells.iter().map(|&i| mm(fused.uncertainty_m[i])).collect()),
        ],
        organized: None,
    };
    if report.mode == CheckMode::Layer {
        cloud.scalars.push(("layer_mm".into(), cells.iter().map(|&i| mm(report.value_m[i])).collect()));
    }
    let on_design: Vec<bool> = (0..grid.len()).map(|i| grid.is_on_design(i)).collect();
    let image = heatmap::render(&HeatmapInput {
        cols: grid.cols(),
        rows: grid.rows(),
        values_m: &report.value_m,
        on_design: &on_design,
        low_m: report.config.low_m,
        high_m: report.config.high_m,
    });
    let json = serde_json::to_vec_pretty(&summary)
        .map_err(|e| IoError::format(dir.join("summary.json"), e.to_string()))?;

    let [ply, png, summary_json] = OUTPUT_FILES;
    io::write_together(dir, &OUTPUT_FILES, |staging| {
        io::ply::write_binary(&staging.join(ply), &cloud)?;
        io::png16::write_rgb8(&staging.join(png), &image)?;
        io::write_atomic(&staging.join(summary_json), |w| std::io::Write::write_all(w, &json))
    })?;
    Ok(summary)
}
