//! Scoring the GFS against the simulator's truth: thickness error and coverage, material
//! use, and the classifiers' accuracy on the robotic scans. Only `scenarios` sees both sides.

use gfs::design_grid::DesignGrid;
use gfs::fusion::FusedSurface;
use gfs::metrics::ConfusionMatrix;
use gfs::postprocess::{DESIRED, UNDESIRED};
use serde::Serialize;
use sim::material::{Layer, MaterialState};

/// How the fused thickness map compares with the true surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ThicknessError {
    /// Root mean square of GFS deviation minus true deviation over the observed cells, mm.
    pub rmse_mm: f64,
    /// Mean of GFS minus true deviation (bias), mm.
    pub bias_mm: f64,
    /// Cells compared.
    pub cells: usize,
}

/// The true deviation of the surface from the design along the design normal at every
/// design cell (NaN off the design or off the mould): the true surface height (micro-texture
/// included, as the camera sees it) above the design point, projected on the normal.
pub fn true_deviation_m(grid: &DesignGrid, state: &MaterialState, time_s: f64) -> Vec<f32> {
    let surface = state.surface(time_s);
    let g = state.grid();
    (0..grid.len())
        .map(|i| {
            let (Some(p), Some(n)) = (grid.design_point(i), grid.design_normal(i)) else {
                return f32::NAN;
            };
            let (x, y) = g.cell_coords(p.x, p.y);
            if x < 0.0 || y < 0.0 || x > (g.nx - 1) as f64 || y > (g.ny - 1) as f64 {
                return f32::NAN;
            }
            let h = g.origin_m.z + g.sample(&surface.height_m, p.x, p.y);
            ((h - p.z) * n.z) as f32
        })
        .collect()
}

/// Compares the GFS's fused deviation with the truth over the cells both have.
pub fn thickness_error(fused: &FusedSurface, truth_m: &[f32]) -> ThicknessError {
    let (mut sum2, mut sum, mut n) = (0.0, 0.0, 0usize);
    for (&gfs, &truth) in fused.deviation_m.iter().zip(truth_m) {
        if gfs.is_finite() && truth.is_finite() {
            let e = f64::from(gfs - truth);
            sum2 += e * e;
            sum += e;
            n += 1;
        }
    }
    let n_f = n.max(1) as f64;
    ThicknessError {
        rmse_mm: (sum2 / n_f).sqrt() * 1e3,
        bias_mm: sum / n_f * 1e3,
        cells: n,
    }
}

/// Shares of the mould's cells by their true layer thickness against the tolerance band:
/// within it, below it (too thin) and above it (too thick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToleranceShares {
    /// Within the band.
    pub within: f64,
    /// Thinner than the design by more than the lower tolerance.
    pub too_little: f64,
    /// Thicker than the design by more than the upper tolerance.
    pub too_much: f64,
}

impl ToleranceShares {
    /// The shares of `deviations_m` (thickness minus design, one per cell of equal area)
    /// against the band `[low_m, high_m]`; a NaN counts in none of them.
    pub fn of(deviations_m: impl ExactSizeIterator<Item = f64>, low_m: f64, high_m: f64) -> Self {
        let n = deviations_m.len().max(1) as f64;
        let [mut within, mut little, mut much] = [0usize; 3];
        for d in deviations_m {
            if d < low_m {
                little += 1;
            } else if d > high_m {
                much += 1;
            } else if !d.is_nan() {
                within += 1;
            }
        }
        ToleranceShares { within: within as f64 / n, too_little: little as f64 / n, too_much: much as f64 / n }
    }
}

/// The mould's cells by their true layer thickness (GFRC, or GFRC + concrete) against the
/// tolerance of the design thickness, along the design's thickness direction (`cosines`:
/// [`sim::design::DesignModel::thickness_cosines`]).
pub fn tolerance_shares(state: &MaterialState, layers: &[Layer], cosines: &[f32], design_m: f64, low_m: f64, high_m: f64) -> ToleranceShares {
    let per_layer: Vec<&[f32]> = layers.iter().map(|&l| state.thickness_m(l)).collect();
    let deviations = (0..state.grid().len()).map(|i| {
        let vertical: f64 = per_layer.iter().map(|v| f64::from(v[i])).sum();
        vertical * f64::from(cosines[i]) - design_m
    });
    ToleranceShares::of(deviations, low_m, high_m)
}

/// Design volume of the layers on the mould, m³: the design thickness along the thickness
/// direction over every cell (`cosines` as for [`tolerance_shares`]), i.e. the
/// vertical `t / cos` times the cell's area.
pub fn design_volume_m3(state: &MaterialState, cosines: &[f32], thickness_m: f64) -> f64 {
    let area: f64 = cosines.iter().map(|&c| state.grid().cell_area_m2() / f64::from(c)).sum();
    area * thickness_m
}

/// Accuracy of a predicted label image against the professional's labels: mean per-class
/// recall (the study's accuracy) over the pixels both label; `None` if either class is
/// missing from the truth.
pub fn balanced_accuracy(truth: &[u8], predicted: &[u8]) -> Option<(f64, ConfusionMatrix)> {
    let (t, p): (Vec<u8>, Vec<u8>) = truth
        .iter()
        .zip(predicted)
        .filter(|(t, p)| matches!(**t, DESIRED | UNDESIRED) && matches!(**p, DESIRED | UNDESIRED))
        .map(|(t, p)| (t - 1, p - 1))
        .unzip();
    let has_both = t.contains(&0) && t.contains(&1);
    has_both.then(|| {
        let cm = ConfusionMatrix::new(2, &t, &p);
        (cm.balanced_accuracy(), cm)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balanced_accuracy_is_mean_recall_over_labelled_pixels() {
        // Truth: 3 desired, 1 undesired, 1 ignored; prediction gets 2 of 3 desired and the
        // undesired one right.
        let truth = [1, 1, 1, 2, 0];
        let predicted = [1, 1, 2, 2, 1];
        let (acc, _) = balanced_accuracy(&truth, &predicted).expect("both classes");
        assert!((acc - (2.0 / 3.0 + 1.0) / 2.0).abs() < 1e-12);
        assert!(balanced_accuracy(&[1, 1], &[1, 2]).is_none());
    }

    #[test]
    fn tolerance_shares_split_cells_at_the_band_edges() {
        // Band -2..+4 mm: two cells thin (one just below the edge), three within (both
        // edges included), one thick, one NaN in none.
        let deviations = [-0.0025, -0.002_000_1, -0.002, 0.0, 0.004, 0.0041, f64::NAN];
        let s = ToleranceShares::of(deviations.into_iter(), -0.002, 0.004);
        assert_eq!(s, ToleranceShares { within: 3.0 / 7.0, too_little: 2.0 / 7.0, too_much: 1.0 / 7.0 });
    }
}
