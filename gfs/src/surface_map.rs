//! The surface check on the part: the per-view quality maps (image space) are projected
//! through their georeferenced points onto the design grid, where each cell takes the
//! majority of the labels that fall on it, and connected undesired areas at least one tool
//! footprint large become the regions to work again (the study's contour step, in 3D).
//! [`write_outputs`] writes the map as the cell's controller gets it: `quality.ply`,
//! `quality.png` and `summary.json`.

use std::path::Path;

use serde::Serialize;

use crate::design_grid::DesignGrid;
use crate::georef::GeoView;
use crate::heatmap;
use crate::io::{self, IoError, ply::PointCloud};
use crate::postprocess::{DESIRED, UNDESIRED};
use crate::model_file::SurfaceModel;
use crate::quality::{QualityError, QualityMap, QualityOptions, check_view};
use crate::regions::{RegionGeometry, connected_components};

/// Why a surface map could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SurfaceMapError {
    /// A view is not organized like its quality map.
    #[error("view {index} ({camera_id}) has {points} points but its quality map is {width}x{height}")]
    Mismatch {
        /// View index.
        index: usize,
        /// Camera.
        camera_id: String,
        /// Points in the view.
        points: usize,
        /// Map width.
        width: usize,
        /// Map height.
        height: usize,
    },
    /// No design cell lies `edge_margin_m` inside the part's outline: the part is too
    /// narrow for the features' radius, and the check could judge nothing.
    #[error(
        "no design cell lies {edge_margin_m} m (the features' radius) inside the part's outline: the part is too narrow for the surface check at that radius"
    )]
    NothingJudged {
        /// The edge band's width, metres.
        edge_margin_m: f64,
    },
}

/// Why the surface check of a part failed.
#[derive(Debug, thiserror::Error)]
pub enum PartCheckError {
    /// One view's check failed.
    #[error("surface check of view {index} (camera {camera_id}): {source}")]
    View {
        /// View index.
        index: usize,
        /// Camera.
        camera_id: String,
        /// The cause.
        #[source]
        source: QualityError,
    },
    /// The projection onto the design failed.
    #[error(transparent)]
    Map(#[from] SurfaceMapError),
}

/// The surface check of a part from one scan's views.
#[derive(Debug, Clone, PartialEq)]
pub struct PartCheck {
    /// The quality map of every view that has a valid point, with the view's index.
    pub views: Vec<(usize, QualityMap)>,
    /// Their labels on the design grid, and the regions to work again.
    pub map: SurfaceMap,
}

/// Checks the surface of a part: every view with a valid point is classified with `model`
/// ([`check_view`]) and the filtered labels are projected onto `grid` ([`project`]), with
/// the footprint of `options` and the model's radius as the edge band. Views without a
/// valid point (a camera that saw nothing of the part) are left out.
pub fn check_part(grid: &DesignGrid, model: &SurfaceModel, views: &[GeoView], options: &QualityOptions) -> Result<PartCheck, PartCheckError> {
    let mut maps = Vec::new();
    for (index, view) in views.iter().enumerate().filter(|(_, v)| v.valid_count() > 0) {
        let map = check_view(model, view, options)
            .map_err(|source| PartCheckError::View { index, camera_id: view.camera_id.clone(), source })?;
        maps.push((index, map));
    }
    let pairs: Vec<(&GeoView, &QualityMap)> = maps.iter().map(|(i, m)| (&views[*i], m)).collect();
    let map = project(grid, &pairs, options.footprint_m2, model.radius_m)?;
    Ok(PartCheck { views: maps, map })
}

/// Label of a design cell in the surface map.
pub const UNOBSERVED: u8 = 0;

/// A connected undesired area of the part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurfaceRegion {
    /// Where it lies.
    #[serde(flatten)]
    pub geometry: RegionGeometry,
    /// Its design cells.
    #[serde(skip)]
    pub cells: Vec<u32>,
    /// Whether it is at least one tool footprint large (smaller patches cannot be worked
    /// on their own and are left, as the study's footprint filter does).
    pub actionable: bool,
}

/// Areas of the part by label, square metres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SurfaceAreas {
    /// Desired.
    pub desired_m2: f64,
    /// Undesired.
    pub undesired_m2: f64,
    /// Judged (on the design, inside the edge band) but seen by no labelled pixel.
    pub unobserved_m2: f64,
}

/// The surface quality of the part on the design grid.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceMap {
    /// Per design cell: [`UNOBSERVED`], [`DESIRED`] or [`UNDESIRED`] (off-design cells and
    /// the edge band are [`UNOBSERVED`]).
    pub label: Vec<u8>,
    /// Connected undesired areas.
    pub regions: Vec<SurfaceRegion>,
    /// Area per label.
    pub areas: SurfaceAreas,
}

impl SurfaceMap {
    /// Share of the observed area that is desired.
    pub fn desired_fraction(&self) -> f64 {
        let observed = self.areas.desired_m2 + self.areas.undesired_m2;
        if observed > 0.0 { self.areas.desired_m2 / observed } else { 0.0 }
    }

    /// Share of the design area that was observed.
    pub fn observed_fraction(&self) -> f64 {
        let total = self.areas.desired_m2 + self.areas.undesired_m2 + self.areas.unobserved_m2;
        if total > 0.0 { (total - self.areas.unobserved_m2) / total } else { 0.0 }
    }
}

/// Projects the filtered labels of each view onto `grid` and extracts the undesired regions;
/// regions smaller than `footprint_m2` are not actionable. Ties between desired and
/// undesired votes count as undesired (a second look is cheaper than a defect).
///
/// Only cells at least `edge_margin_m` inside the part's outline are judged (the features'
/// radius: closer to the edge a pixel's neighbourhood takes in the drop past the edge,
/// which reads as roughness whatever the surface); the band along the outline is left out
/// of the map, its labels and its areas, like cells off the design.
pub fn project(
    grid: &DesignGrid,
    views: &[(&GeoView, &QualityMap)],
    footprint_m2: f64,
    edge_margin_m: f64,
) -> Result<SurfaceMap, SurfaceMapError> {
    let judged = grid.interior(edge_margin_m);
    if !judged.contains(&true) {
        return Err(SurfaceMapError::NothingJudged { edge_margin_m });
    }
    let mut votes = vec![[0u32; 2]; grid.len()];
    for (index, (view, map)) in views.iter().enumerate() {
        let labels = &map.label_filtered;
        if view.points_base.len() != labels.data.len() {
            return Err(SurfaceMapError::Mismatch {
                index,
                camera_id: view.camera_id.clone(),
                points: view.points_base.len(),
                width: labels.width,
                height: labels.height,
            });
        }
        for (p, &l) in view.points_base.iter().zip(&labels.data) {
            let slot = match l {
                DESIRED => 0,
                UNDESIRED => 1,
                _ => continue,
            };
            if !p.x.is_finite() {
                continue;
            }
            if let Some((cell, _)) = grid.locate(&p.cast::<f64>()).filter(|&(cell, _)| judged[cell]) {
                votes[cell][slot] += 1;
            }
        }
    }
    let label: Vec<u8> = votes
        .iter()
        .map(|&[d, u]| match (d, u) {
            (0, 0) => UNOBSERVED,
            (d, u) if u >= d => UNDESIRED,
            _ => DESIRED,
        })
        .collect();
    let mut areas = SurfaceAreas::default();
    for (i, &l) in label.iter().enumerate() {
        if !judged[i] {
            continue;
        }
        let a = grid.cell_area_m2(i);
        match l {
            DESIRED => areas.desired_m2 += a,
            UNDESIRED => areas.undesired_m2 += a,
            _ => areas.unobserved_m2 += a,
        }
    }
    let regions = connected_components(grid.cols(), grid.rows(), |i| (label[i] == UNDESIRED).then_some(()))
        .into_iter()
        .map(|((), cells)| {
            let geometry = RegionGeometry::of(grid, &cells);
            SurfaceRegion {
                actionable: geometry.area_m2 >= footprint_m2,
                geometry,
                cells,
            }
        })
        .collect();
    Ok(SurfaceMap {
        label,
        regions,
        areas,
    })
}

/// Why the surface map's files could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The map does not belong to the grid.
    #[error("surface map has {map} cells but the design grid has {grid}")]
    Mismatch {
        /// Cells in the map.
        map: usize,
        /// Cells in the grid.
        grid: usize,
    },
    /// A file could not be written.
    #[error(transparent)]
    Io(#[from] IoError),
}

/// Version of the surface check's `summary.json` layout.
pub const SUMMARY_VERSION: u32 = 1;

/// The content of the surface check's `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurfaceSummary {
    /// Layout version ([`SUMMARY_VERSION`]).
    pub version: u32,
    /// Area per label, square metres.
    pub areas: SurfaceAreas,
    /// Share of the observed area that is desired.
    pub desired_fraction: f64,
    /// Share of the judged design area that was observed.
    pub observed_fraction: f64,
    /// The undesired regions (those at least a footprint large are the ones to work again).
    pub regions: Vec<SurfaceRegion>,
}

/// Colours of `quality.png`: desired cells.
pub const DESIRED_COLOUR: [u8; 3] = [60, 170, 75];
/// Undesired cells of a region smaller than the footprint (left as they are).
pub const SMALL_UNDESIRED_COLOUR: [u8; 3] = [250, 160, 140];
/// Undesired cells of a region to work again.
pub const UNDESIRED_COLOUR: [u8; 3] = [170, 20, 20];

/// The files [`write_outputs`] writes into its directory, together.
pub const OUTPUT_FILES: [&str; 3] = ["quality.ply", "quality.png", "summary.json"];

/// Writes the map of `grid` into `dir` as the files handed on to the cell: `quality.ply`
/// (one point per design cell at its design point, robot base frame; fields `label` (0
/// not judged or not seen, 1 desired, 2 undesired), `region` (index into the summary's
/// regions, −1 for none) and `actionable` (1 where the region is to be worked again)),
/// `quality.png` (seen from above, row 0 at the bottom: desired green, undesired red, dark
/// where it is to be worked again, light where the region is smaller than the footprint;
/// cells not judged or not seen mid grey, off the design dark grey) and `summary.json`
/// ([`SurfaceSummary`]). The three appear together or not at all ([`io::write_together`]).
pub fn write_outputs(dir: &Path, grid: &DesignGrid, map: &SurfaceMap) -> Result<SurfaceSummary, OutputError> {
    if map.label.len() != grid.len() {
        return Err(OutputError::Mismatch { map: map.label.len(), grid: grid.len() });
    }
    let mut region_of = vec![-1.0f32; grid.len()];
    for (k, r) in map.regions.iter().enumerate() {
        for &c in &r.cells {
            region_of[c as usize] = k as f32;
        }
    }
    let actionable = |i: usize| region_of[i] >= 0.0 && map.regions[region_of[i] as usize].actionable;
    let cells: Vec<usize> = (0..grid.len()).filter(|&i| grid.is_on_design(i)).collect();
    let cloud = PointCloud {
        points: cells.iter().filter_map(|&i| grid.design_point(i)).collect(),
        scalars: vec![
            ("label".into(), cells.iter().map(|&i| f32::from(map.label[i])).collect()),
            ("region".into(), cells.iter().map(|&i| region_of[i]).collect()),
            ("actionable".into(), cells.iter().map(|&i| if actionable(i) { 1.0 } else { 0.0 }).collect()),
        ],
        organized: None,
    };
    let image = heatmap::render_categories(grid.cols(), grid.rows(), |i| match map.label[i] {
        _ if !grid.is_on_design(i) => heatmap::OFF_DESIGN,
        DESIRED => DESIRED_COLOUR,
        UNDESIRED if actionable(i) => UNDESIRED_COLOUR,
        UNDESIRED => SMALL_UNDESIRED_COLOUR,
        _ => heatmap::UNOBSERVED,
    });
    let summary = SurfaceSummary {
        version: SUMMARY_VERSION,
        areas: map.areas,
        desired_fraction: map.desired_fraction(),
        observed_fraction: map.observed_fraction(),
        regions: map.regions.clone(),
    };
    let json = serde_json::to_vec_pretty(&summary).map_err(|e| IoError::format(dir.join("summary.json"), e.to_string()))?;
    let [ply, png, summary_json] = OUTPUT_FILES;
    io::write_together(dir, &OUTPUT_FILES, |staging| {
        io::ply::write_binary(&staging.join(ply), &cloud)?;
        io::png16::write_rgb8(&staging.join(png), &image)?;
        io::write_atomic(&staging.join(summary_json), |w| std::io::Write::write_all(w, &json))
    })?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use nalgebra::Point3;

    use super::*;
    use crate::design::test_meshes::panel;
    use crate::image::Image;
    use crate::postprocess::FootprintSummary;

    /// One "view" with one pixel on every cell's design point of `grid`, labelled `labels`.
    fn one_pixel_per_cell(grid: &DesignGrid, labels: Vec<u8>) -> (GeoView, QualityMap) {
        let (cols, rows, n) = (grid.cols(), grid.rows(), grid.len());
        let points: Vec<Point3<f32>> = (0..n)
            .map(|i| grid.design_point(i).map_or(Point3::new(f32::NAN, f32::NAN, f32::NAN), |p| p.cast::<f32>()))
            .collect();
        let view = GeoView {
            camera_id: "cam0".into(),
            camera: None,
            organized: Some((cols, rows)),
            points_base: points,
            range_m: vec![0.4; n],
            sigma_m: vec![1e-4; n],
            cos_incidence: vec![1.0; n],
            intensity: vec![1000.0; n],
            reflectance: None,
        };
        let label = Image::new(cols, rows, labels).expect("image");
        let p = Image::filled(cols, rows, 0.5f32);
        let map = QualityMap {
            p_desired: p.clone(),
            p_desired_filtered: p,
            label: label.clone(),
            label_filtered: label,
            footprint: FootprintSummary { undesired_removed: 0, desired_removed: 0 },
        };
        (view, map)
    }

    #[test]
    fn the_edge_band_is_not_judged() {
        // A 0.2 m panel on a 5 mm grid seen by one "view" with one pixel on every cell's
        // design point, labelled undesired within 10 mm of the outline (what a 15 mm
        // neighbourhood that takes in the drop past the edge reads) and desired inside.
        let grid = DesignGrid::new(&panel(3, 0.2, |_, _| 0.0), 0.005).expect("grid");
        let (cols, rows) = (grid.cols(), grid.rows());
        let labels: Vec<u8> = (0..grid.len())
            .map(|i| {
                let (c, r) = (i % cols, i / cols);
                let from_edge = c.min(r).min(cols - 1 - c).min(rows - 1 - r);
                if from_edge < 2 { UNDESIRED } else { DESIRED }
            })
            .collect();
        let (view, map) = one_pixel_per_cell(&grid, labels);
        let footprint = 2.5e-3;
        let judged_all = project(&grid, &[(&view, &map)], footprint, 0.0).expect("projects");
        assert!(judged_all.desired_fraction() < 0.85, "{}", judged_all.desired_fraction());
        assert!(judged_all.regions.iter().any(|r| r.actionable), "the edge ring is a region to work again");
        let inside = project(&grid, &[(&view, &map)], footprint, 0.015).expect("projects");
        assert_eq!(inside.desired_fraction(), 1.0);
        assert!(inside.regions.is_empty());
        // The band is out of the areas too, not counted as unobserved.
        let judged_m2 = inside.areas.desired_m2 + inside.areas.undesired_m2 + inside.areas.unobserved_m2;
        let interior = grid.interior(0.015).iter().filter(|&&b| b).count() as f64 * 0.005 * 0.005;
        assert!((judged_m2 - interior).abs() < 1e-9 && inside.areas.unobserved_m2 == 0.0, "{judged_m2} vs {interior}");
        // A band as wide as half the panel leaves nothing to judge: an error, not a map
        // that reads as a blind sensor.
        let nothing = project(&grid, &[(&view, &map)], footprint, 0.1);
        assert!(matches!(nothing, Err(SurfaceMapError::NothingJudged { .. })), "{nothing:?}");
    }

    #[test]
    fn the_written_map_marks_the_regions_to_work_again() {
        // Desired but for a 60 mm square (144 cells of 25 mm², over the 25 cm² footprint)
        // and a 10 mm one (4 cells, under it).
        let grid = DesignGrid::new(&panel(3, 0.2, |_, _| 0.0), 0.005).expect("grid");
        let cols = grid.cols();
        let labels: Vec<u8> = (0..grid.len())
            .map(|i| {
                let (c, r) = (i % cols, i / cols);
                let big = (8..20).contains(&c) && (8..20).contains(&r);
                let small = (28..30).contains(&c) && (28..30).contains(&r);
                if big || small { UNDESIRED } else { DESIRED }
            })
            .collect();
        let (view, quality) = one_pixel_per_cell(&grid, labels);
        let map = project(&grid, &[(&view, &quality)], 2.5e-3, 0.0).expect("projects");
        let dir = tempfile::tempdir().expect("tempdir");
        let out = dir.path().join("quality_I_0");
        let summary = write_outputs(&out, &grid, &map).expect("writes");
        assert_eq!(summary.regions.len(), 2);
        assert_eq!(summary.regions.iter().filter(|r| r.actionable).count(), 1);
        let cloud = io::ply::read(&out.join("quality.ply")).expect("reads the cloud");
        assert_eq!(cloud.points.len(), grid.cells_on_design());
        let count = |field: &str, value: f32| cloud.scalar(field).expect(field).iter().filter(|&&v| v == value).count();
        assert_eq!(count("label", f32::from(UNDESIRED)), 148);
        assert_eq!(count("actionable", 1.0), 144, "the big square only");
        assert_eq!(count("region", -1.0), grid.cells_on_design() - 148);
        let json: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary")).expect("json");
        assert_eq!(json["regions"].as_array().map(Vec::len), Some(2));
        assert!(std::fs::metadata(out.join("quality.png")).expect("png").len() > 0);
        // A map of another grid: an error, and nothing written.
        let other = DesignGrid::new(&panel(3, 0.1, |_, _| 0.0), 0.005).expect("grid");
        let missing = dir.path().join("mismatch");
        let err = write_outputs(&missing, &other, &map).expect_err("wrong grid");
        assert!(matches!(err, OutputError::Mismatch { .. }), "{err}");
        assert!(!missing.exists());
    }
}
