//! Multi-view fusion onto the design surface's parameter grid.
//!
//! Every observation of every view is binned by its foot on the design along the local
//! normal ([`DesignGrid::locate`]) and keeps its signed distance from the design along
//! that normal (2.5D). Observations are rejected when they fall off the design, deviate
//! grossly (`max_abs_deviation_m`), graze the surface (incidence above
//! `max_incidence_rad`) or, on a wet surface, look at it near-orthogonally (incidence below
//! `wet_min_incidence_rad`): wet concrete reflects specularly and saturates there, so the
//! study drops those observations and relies on a second view (DESIGN.md, "Wet concrete").
//! The incidence used for these tests is the angle between the viewing ray and the design
//! normal of the cell (the measured normal is much noisier at a pixel's scale).
//!
//! Per cell, the kept observations are screened against their median (a robust standard
//! deviation of 1.4826 x MAD, not below the median observation uncertainty, times
//! `outlier_k`), and the rest are averaged with weights `1 / sigma^2`. The cell's
//! uncertainty is the larger of the propagated standard error and the scatter's standard
//! error. Cells without observations stay unobserved (NaN); nothing is interpolated.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::design_grid::DesignGrid;
use crate::georef::GeoView;

/// Observations per parallel work item of the classification.
const CHUNK: usize = 16384;

/// Target cells per tile of the per-cell reduction (a band of whole grid rows): its
/// counters and sorted observations (about 40 per cell with 32 views on a 2 mm grid, so
/// some 2.6 MB) stay in the processor's caches while it is sorted by cell.
const TILE_CELLS: usize = 4096;

/// Errors of fusion.
#[derive(Debug, Error, PartialEq)]
pub enum FusionError {
    /// No views were given.
    #[error("no views to fuse")]
    NoViews,
    /// A parameter is out of range.
    #[error("fusion parameter {name} = {value} is invalid (expected {valid})")]
    BadParameter {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
        /// Valid range.
        valid: &'static str,
    },
    /// Incidence cannot be judged for a view without a sensor position.
    #[error("view {index} (camera {camera_id}) has no sensor position, so near-orthogonal observations on a wet surface cannot be rejected")]
    NoSensorPosition {
        /// View index.
        index: usize,
        /// Camera.
        camera_id: String,
    },
    /// A view's per-observation arrays differ in length.
    #[error("view {index} (camera {camera_id}) has inconsistent observation arrays")]
    InconsistentView {
        /// View index.
        index: usize,
        /// Camera.
        camera_id: String,
    },
}

/// Parameters of fusion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FusionConfig {
    /// The surface is wet: reject near-orthogonal observations.
    pub wet: bool,
    /// On a wet surface, observations with an incidence below this are rejected, radians
    /// (the study: within about 10 deg of orthogonal).
    pub wet_min_incidence_rad: f64,
    /// Observations with an incidence above this are rejected, radians (grazing views).
    pub max_incidence_rad: f64,
    /// Observations farther than this from the design are rejected, metres.
    pub max_abs_deviation_m: f64,
    /// Per-cell outlier threshold in robust standard deviations.
    pub outlier_k: f64,
    /// Uncertainty used for observations without one, metres.
    pub default_sigma_m: f64,
    /// Smallest per-observation uncertainty, metres (pose and calibration errors do not
    /// average out across the frames of one view).
    pub min_sigma_m: f64,
}

impl Default for FusionConfig {
    /// Defaults: 10 deg wet cone (DESIGN.md), 75 deg grazing limit, +-50 mm gross limit
    /// (twice a thick layer), 3 robust sigmas, 1 mm default and 0.1 mm minimum uncertainty
    /// (assumptions).
    fn default() -> Self {
        FusionConfig {
            wet: false,
            wet_min_incidence_rad: 10f64.to_radians(),
            max_incidence_rad: 75f64.to_radians(),
            max_abs_deviation_m: 0.05,
            outlier_k: 3.0,
            default_sigma_m: 1.0e-3,
            min_sigma_m: 0.1e-3,
        }
    }
}

/// Counts of what fusion kept and rejected, in observations.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FusionStats {
    /// Valid observations offered.
    pub observations: usize,
    /// Kept and averaged.
    pub accepted: usize,
    /// Their foot lies off the design grid.
    pub off_design: usize,
    /// Farther than `max_abs_deviation_m` from the design.
    pub gross: usize,
    /// Grazing incidence.
    pub grazing: usize,
    /// Near-orthogonal on a wet surface.
    pub wet_orthogonal: usize,
    /// Per-cell outliers.
    pub outliers: usize,
}

/// The fused surface: per grid cell, row-major like the [`DesignGrid`].
#[derive(Debug, Clone, PartialEq)]
pub struct FusedSurface {
    /// Signed distance of the measured surface from the design along its normal, metres
    /// (positive: material above the design); NaN where unobserved or off the design.
    pub deviation_m: Vec<f32>,
    /// Standard uncertainty of `deviation_m`, metres.
    pub uncertainty_m: Vec<f32>,
    /// Accepted observations per cell.
    pub observations: Vec<u32>,
    /// Incidence of the mean cosine of the accepted observations (against the design
    /// normal), radians.
    pub incidence_rad: Vec<f32>,
    /// Mean reflectance of the accepted observations (NaN without calibration).
    pub reflectance: Vec<f32>,
    /// What was kept and rejected.
    pub stats: FusionStats,
}

#[derive(Clone, Copy)]
struct Obs {
    deviation: f32,
    weight: f32,
    cos_incidence: f32,
    reflectance: f32,
}

/// A placeholder for slots about to be overwritten.
const EMPTY_OBS: Obs = Obs { deviation: 0.0, weight: 0.0, cos_incidence: 0.0, reflectance: 0.0 };

enum Outcome {
    Keep(u32, Obs),
    OffDesign,
    Gross,
    Grazing,
    WetOrthogonal,
}

/// Fuses georeferenced views onto `grid`.
pub fn fuse(grid: &DesignGrid, views: &[GeoView], config: &FusionConfig) -> Result<FusedSurface, FusionError> {
    validate(config)?;
    if views.is_empty() {
        return Err(FusionError::NoViews);
    }
    for (index, v) in views.iter().enumerate() {
        let n = v.points_base.len();
        let consistent = v.range_m.len() == n
            && v.sigma_m.len() == n
            && v.cos_incidence.len() == n
            && v.intensity.len() == n
            && v.reflectance.as_ref().is_none_or(|r| r.len() == n);
        if !consistent {
            return Err(FusionError::InconsistentView { index, camera_id: v.camera_id.clone() });
        }
        if config.wet && v.camera.is_none() {
            return Err(FusionError::NoSensorPosition { index, camera_id: v.camera_id.clone() });
        }
    }
    // Work items: fixed chunks of each view, in order, so the result does not depend on
    // the thread count.
    let items: Vec<(usize, usize)> =
        views.iter().enumerate().flat_map(|(vi, v)| (0..v.points_base.len()).step_by(CHUNK).map(move |s| (vi, s))).collect();
    let (cos_wet, cos_grazing) = (config.wet_min_incidence_rad.cos(), config.max_incidence_rad.cos());
    let rotation = grid.grid_from_base().rotation.to_rotation_matrix().into_inner();
    let translation = grid.grid_from_base().translation.vector;
    let origins: Vec<Option<nalgebra::Vector3<f64>>> =
        views.iter().map(|v| v.camera_origin_base().map(|o| rotation * o.coords + translation)).collect();
    let frame = GridFrame { rotation, translation };
    let tiles = Tiles::of(grid);
    // Phase 1, per chunk: classify every observation and group the kept ones by tile
    // (stable, so each tile keeps the chunk's observation order).
    let chunks: Vec<ChunkObs> = items
        .par_iter()
        .map_init(ChunkScratch::default, |scratch, &(vi, start)| {
            let v = &views[vi];
            let origin = origins[vi];
            let end = (start + CHUNK).min(v.points_base.len());
            scratch.kept.clear();
            let mut stats = FusionStats::default();
            for i in start..end {
                let p = v.points_base[i];
                if !p.x.is_finite() {
                    continue;
                }
                stats.observations += 1;
                match classify(grid, &frame, v, origin, i, config, cos_wet, cos_grazing) {
                    Outcome::Keep(cell, obs) => scratch.kept.push((cell, obs)),
                    Outcome::OffDesign => stats.off_design += 1,
                    Outcome::Gross => stats.gross += 1,
                    Outcome::Grazing => stats.grazing += 1,
                    Outcome::WetOrthogonal => stats.wet_orthogonal += 1,
                }
            }
            ChunkObs::by_tile(&scratch.kept, &tiles, &mut scratch.by_tile, stats)
        })
        .collect();
    let mut stats = FusionStats::default();
    for c in &chunks {
        stats.observations += c.stats.observations;
        stats.off_design += c.stats.off_design;
        stats.gross += c.stats.gross;
        stats.grazing += c.stats.grazing;
        stats.wet_orthogonal += c.stats.wet_orthogonal;
    }
    // Phase 2, per tile: gather its observations from every chunk in chunk order, sort
    // them by cell (stable: a cell sees its observations in view and pixel order, as a
    // sequential pass would) and reduce each cell into the tile's part of the output.
    let n = grid.len();
    let mut fused = FusedSurface {
        deviation_m: vec![f32::NAN; n],
        uncertainty_m: vec![f32::NAN; n],
        observations: vec![0; n],
        incidence_rad: vec![f32::NAN; n],
        reflectance: vec![f32::NAN; n],
        stats,
    };
    let len = tiles.cells;
    let per_tile: Vec<(usize, usize)> = (
        fused.deviation_m.par_chunks_mut(len),
        fused.uncertainty_m.par_chunks_mut(len),
        fused.incidence_rad.par_chunks_mut(len),
        fused.reflectance.par_chunks_mut(len),
        fused.observations.par_chunks_mut(len),
    )
        .into_par_iter()
        .enumerate()
        .map_init(TileScratch::default, |scratch, (t, (deviation, uncertainty, incidence, reflectance, observations))| {
            scratch.sort(t, len, deviation.len(), &chunks);
            let (mut accepted, mut outliers) = (0, 0);
            for c in 0..deviation.len() {
                let obs = &scratch.sorted[scratch.counts[c] as usize..scratch.counts[c + 1] as usize];
                let ([d, u, a, r], kept, rejected) = reduce_cell(obs, config.outlier_k as f32, &mut scratch.reduce);
                (deviation[c], uncertainty[c], incidence[c], reflectance[c], observations[c]) = (d, u, a, r, kept);
                accepted += kept as usize;
                outliers += rejected;
            }
            (accepted, outliers)
        })
        .collect();
    for (accepted, outliers) in per_tile {
        fused.stats.accepted += accepted;
        fused.stats.outliers += outliers;
    }
    Ok(fused)
}

/// The grid cut into tiles of whole rows, about [`TILE_CELLS`] cells each: the unit of
/// the per-cell reduction, so that sorting observations by cell stays within a tile.
struct Tiles {
    /// Cells per tile (the last tile may have fewer).
    cells: usize,
    /// Number of tiles.
    count: usize,
}

impl Tiles {
    fn of(grid: &DesignGrid) -> Self {
        let cells = (TILE_CELLS / grid.cols()).max(1) * grid.cols();
        Tiles { cells, count: grid.len().div_ceil(cells) }
    }
}

/// The kept observations of one chunk, grouped by tile (in observation order within a
/// tile), and what the chunk rejected.
struct ChunkObs {
    obs: Vec<(u32, Obs)>,
    /// `(tile, start, end)` of every tile with observations, by tile, indexing `obs`.
    runs: Vec<(u32, u32, u32)>,
    stats: FusionStats,
}

impl ChunkObs {
    /// Counting sort of `kept` by tile.
    fn by_tile(kept: &[(u32, Obs)], tiles: &Tiles, scratch: &mut TileOf, stats: FusionStats) -> Self {
        let TileOf { counts, tile_of } = scratch;
        counts.clear();
        counts.resize(tiles.count, 0);
        // One (32-bit) division per observation, kept for the second pass.
        tile_of.clear();
        tile_of.extend(kept.iter().map(|&(cell, _)| cell / tiles.cells as u32));
        for &t in tile_of.iter() {
            counts[t as usize] += 1;
        }
        let mut runs = Vec::new();
        let mut start = 0u32;
        for (t, count) in counts.iter_mut().enumerate() {
            if *count > 0 {
                runs.push((t as u32, start, start + *count));
            }
            // From here on `counts[t]` is the next free slot of tile `t`.
            (*count, start) = (start, start + *count);
        }
        let mut obs = vec![(0, EMPTY_OBS); kept.len()];
        for (&entry, &t) in kept.iter().zip(tile_of.iter()) {
            let slot = &mut counts[t as usize];
            obs[*slot as usize] = entry;
            *slot += 1;
        }
        ChunkObs { obs, runs, stats }
    }

    /// This chunk's observations in tile `t`.
    fn tile(&self, t: usize) -> &[(u32, Obs)] {
        match self.runs.binary_search_by_key(&(t as u32), |r| r.0) {
            Ok(k) => &self.obs[self.runs[k].1 as usize..self.runs[k].2 as usize],
            Err(_) => &[],
        }
    }
}

/// Reused working space of the classification of one chunk.
#[derive(Default)]
struct ChunkScratch {
    kept: Vec<(u32, Obs)>,
    by_tile: TileOf,
}

/// Working space of [`ChunkObs::by_tile`]: observations per tile (then the next free
/// slot of each tile), and the tile of every observation.
#[derive(Default)]
struct TileOf {
    counts: Vec<u32>,
    tile_of: Vec<u32>,
}

/// Reused working space of the reduction of one tile.
#[derive(Default)]
struct TileScratch {
    /// Per cell of the tile, the start of its observations in `sorted`; one past the end.
    counts: Vec<u32>,
    /// Per cell, the next free slot in `sorted` while sorting.
    next: Vec<u32>,
    sorted: Vec<Obs>,
    reduce: Scratch,
}

impl TileScratch {
    /// Sorts the observations of tile `t` (`cells` of them, `stride` cells per tile) by
    /// cell, stably, from `chunks` in order; `counts` then delimits each cell's.
    fn sort(&mut self, t: usize, stride: usize, cells: usize, chunks: &[ChunkObs]) {
        let first = t * stride;
        self.counts.clear();
        self.counts.resize(cells + 1, 0);
        for chunk in chunks {
            for &(cell, _) in chunk.tile(t) {
                self.counts[cell as usize - first + 1] += 1;
            }
        }
        for c in 1..self.counts.len() {
            self.counts[c] += self.counts[c - 1];
        }
        self.sorted.clear();
        self.sorted.resize(self.counts[cells] as usize, EMPTY_OBS);
        // `next[c]` is the next free slot of cell `c`.
        self.next.clear();
        self.next.extend_from_slice(&self.counts[..cells]);
        for chunk in chunks {
            for &(cell, o) in chunk.tile(t) {
                let slot = &mut self.next[cell as usize - first];
                self.sorted[*slot as usize] = o;
                *slot += 1;
            }
        }
    }
}

/// The base-to-grid transform as a matrix (cheaper per point than a quaternion).
struct GridFrame {
    rotation: nalgebra::Matrix3<f64>,
    translation: nalgebra::Vector3<f64>,
}

#[allow(clippy::too_many_arguments)]
fn classify(
    grid: &DesignGrid,
    frame: &GridFrame,
    v: &GeoView,
    origin_grid: Option<nalgebra::Vector3<f64>>,
    i: usize,
    config: &FusionConfig,
    cos_wet: f64,
    cos_grazing: f64,
) -> Outcome {
    let p = frame.rotation * v.points_base[i].coords.cast::<f64>() + frame.translation;
    let Some((cell, deviation, normal)) = grid.locate_in_grid(&p) else { return Outcome::OffDesign };
    if deviation.abs() > config.max_abs_deviation_m {
        return Outcome::Gross;
    }
    let (cos_incidence, along_ray) = match origin_grid {
        Some(o) => {
            let ray = p - o;
            let norm = ray.norm();
            let cos = (-ray.dot(&normal) / norm).clamp(-1.0, 1.0);
            // Depth error along the optical axis becomes an error along the ray of
            // sigma / cos(off-axis), of which cos(incidence) lies along the normal.
            (cos, norm / f64::from(v.range_m[i]).max(1e-9))
        }
        // A cloud without a sensor position: the incidence is unknown (NaN) unless the
        // view carries it; unknown incidence is only accepted on dry surfaces (checked
        // in `fuse`).
        None => (f64::from(v.cos_incidence[i]), 1.0),
    };
    if cos_incidence.is_finite() {
        if cos_incidence < cos_grazing {
            return Outcome::Grazing;
        }
        if config.wet && cos_incidence > cos_wet {
            return Outcome::WetOrthogonal;
        }
    }
    let cos_incidence = if cos_incidence.is_finite() { cos_incidence } else { 1.0 };
    let sigma_axis = f64::from(v.sigma_m[i]);
    let sigma_axis = if sigma_axis.is_finite() && sigma_axis > 0.0 { sigma_axis } else { config.default_sigma_m };
    let sigma = (sigma_axis * along_ray.max(1.0) * cos_incidence).max(config.min_sigma_m);
    let reflectance = v.reflectance.as_ref().map_or(f32::NAN, |r| r[i]);
    Outcome::Keep(
        cell as u32,
        Obs {
            deviation: deviation as f32,
            weight: (1.0 / (sigma * sigma)) as f32,
            cos_incidence: cos_incidence as f32,
            reflectance,
        },
    )
}

/// Reused working space of [`reduce_cell`].
#[derive(Default)]
struct Scratch {
    keys: Vec<u32>,
}

/// Robust weighted mean of one cell: `([deviation, uncertainty, incidence, reflectance],
/// accepted, outliers)`. The incidence is that of the mean cosine of the accepted views.
fn reduce_cell(obs: &[Obs], outlier_k: f32, scratch: &mut Scratch) -> ([f32; 4], u32, usize) {
    if obs.is_empty() {
        return ([f32::NAN; 4], 0, 0);
    }
    if obs.len() <= 2 {
        // Too few to screen: the weighted mean as it is.
        return mean_of(obs.iter(), obs.len());
    }
    let keys = &mut scratch.keys;
    let centre = median(obs.iter().map(|o| o.deviation), keys);
    let mad = median(obs.iter().map(|o| (o.deviation - centre).abs()), keys);
    // The largest weight's median is the smallest sigma's median: median of 1/sqrt(w).
    let typical_sigma = 1.0 / median(obs.iter().map(|o| o.weight), keys).sqrt();
    let limit = outlier_k * (1.4826f32 * mad).max(typical_sigma);
    mean_of(obs.iter().filter(|o| (o.deviation - centre).abs() <= limit), obs.len())
}

/// Weighted mean and uncertainty of the kept observations `kept` out of `total`.
fn mean_of<'a>(kept: impl Iterator<Item = &'a Obs> + Clone, total: usize) -> ([f32; 4], u32, usize) {
    let (mut sw, mut swd, mut swa, mut sr, mut nr, mut n) = (0f64, 0f64, 0f64, 0f64, 0usize, 0u32);
    for o in kept.clone() {
        let w = f64::from(o.weight);
        sw += w;
        swd += w * f64::from(o.deviation);
        swa += f64::from(o.cos_incidence);
        n += 1;
        if o.reflectance.is_finite() {
            sr += f64::from(o.reflectance);
            nr += 1;
        }
    }
    let mean = swd / sw;
    let scatter = kept.map(|o| f64::from(o.weight) * (f64::from(o.deviation) - mean).powi(2)).sum::<f64>() / sw;
    let propagated = (1.0 / sw).sqrt();
    let scatter_error = if n > 1 { (scatter / f64::from(n - 1)).sqrt() } else { 0.0 };
    let reflectance = if nr > 0 { (sr / nr as f64) as f32 } else { f32::NAN };
    (
        [mean as f32, propagated.max(scatter_error) as f32, (swa / f64::from(n)).clamp(-1.0, 1.0).acos() as f32, reflectance],
        n,
        total - n as usize,
    )
}

/// The median of `values` (the mean of the middle two for an even count), `keys` being
/// working space. The selection runs on integer keys in `f32::total_cmp`'s order, which
/// are cheaper to compare than the floats themselves.
fn median(values: impl Iterator<Item = f32>, keys: &mut Vec<u32>) -> f32 {
    // total_cmp's key: the bits, with the magnitude bits flipped for negative values.
    let key = |v: f32| {
        let bits = v.to_bits();
        bits ^ (((bits as i32 >> 31) as u32) >> 1) ^ (1 << 31)
    };
    let value = |k: u32| {
        let bits = k ^ (1 << 31);
        f32::from_bits(bits ^ (((bits as i32 >> 31) as u32) >> 1))
    };
    keys.clear();
    keys.extend(values.map(key));
    let (mid, odd) = (keys.len() / 2, keys.len() % 2 == 1);
    let (lower, m, _) = keys.select_nth_unstable(mid);
    let upper = value(*m);
    if odd { upper } else { 0.5 * (upper + value(lower.iter().copied().max().unwrap_or(0))) }
}

fn validate(config: &FusionConfig) -> Result<(), FusionError> {
    let checks: [(&'static str, f64, bool, &'static str); 6] = [
        ("wet_min_incidence_rad", config.wet_min_incidence_rad, (0.0..std::f64::consts::FRAC_PI_2).contains(&config.wet_min_incidence_rad), "an angle in [0, pi/2) rad"),
        ("max_incidence_rad", config.max_incidence_rad, config.max_incidence_rad > config.wet_min_incidence_rad && config.max_incidence_rad <= std::f64::consts::FRAC_PI_2, "an angle above the wet limit, at most pi/2 rad"),
        ("max_abs_deviation_m", config.max_abs_deviation_m, config.max_abs_deviation_m > 0.0, "a distance > 0"),
        ("outlier_k", config.outlier_k, config.outlier_k > 0.0, "a value > 0"),
        ("default_sigma_m", config.default_sigma_m, config.default_sigma_m > 0.0, "a value > 0"),
        ("min_sigma_m", config.min_sigma_m, config.min_sigma_m >= 0.0, "a value >= 0"),
    ];
    for (name, value, ok, valid) in checks {
        if !(ok && value.is_finite()) {
            return Err(FusionError::BadParameter { name, value, valid });
        }
    }
    Ok(())
}
