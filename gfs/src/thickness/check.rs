//! Classification, regions and actions.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::deposition::{DepositionError, DepositionRelation, Infeasible, NozzleLimits, NozzleSetting};
use crate::design_grid::DesignGrid;
use crate::fusion::FusedSurface;
use crate::regions::{RegionGeometry, connected_components, linked_components};

/// Errors of the thickness check.
#[derive(Debug, Error, PartialEq)]
pub enum ThicknessError {
    /// Thresholds or areas are out of range.
    #[error("thickness parameter {name} = {value} is invalid (expected {valid})")]
    BadParameter {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
        /// Valid range.
        valid: &'static str,
    },
    /// The fused surface does not belong to the grid.
    #[error("fused surface has {got} cells but the design grid has {expected}")]
    GridMismatch {
        /// Cells in the fused surface.
        got: usize,
        /// Cells in the grid.
        expected: usize,
    },
    /// The nozzle limits are invalid.
    #[error(transparent)]
    Nozzle(#[from] DepositionError),
}

/// What the check compares with the thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckMode {
    /// Signed deviation of the surface from the design along its normal.
    Deviation,
    /// Thickness added since an earlier scan (e.g. of the bare mould).
    Layer,
}

/// Parameters of the check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThicknessConfig {
    /// Below this value a cell has too little material, metres.
    pub low_m: f64,
    /// Above this value a cell has too much material, metres.
    pub high_m: f64,
    /// The value a correction aims at, metres; `None`: 0 clamped into `[low, high]` in
    /// deviation mode, the middle of `[low, high]` in layer mode.
    pub target_m: Option<f64>,
    /// Smallest region that triggers an action (the tool footprint), square metres.
    pub min_region_area_m2: f64,
    /// How far beyond a too-thin region's cells a correction deposits (the nozzle
    /// controller's margin plus the footprint's half-width), metres; 0: not known, and the
    /// correction lifts the region's least deficient part to the target whatever lies
    /// around it (see [`Region::lift_m`]).
    pub correction_reach_m: f64,
    /// The nozzle's valid range.
    pub nozzle: NozzleLimits,
}

impl ThicknessConfig {
    fn target(&self, mode: CheckMode) -> f64 {
        self.target_m.unwrap_or(match mode {
            CheckMode::Deviation => 0f64.clamp(self.low_m, self.high_m),
            CheckMode::Layer => 0.5 * (self.low_m + self.high_m),
        })
    }

    fn validate(&self) -> Result<(), ThicknessError> {
        let bad = |name, value, valid| Err(ThicknessError::BadParameter { name, value, valid });
        if !(self.low_m.is_finite() && self.high_m.is_finite() && self.low_m < self.high_m) {
            return bad("low_m", self.low_m, "finite thresholds with low < high");
        }
        if !(self.min_region_area_m2.is_finite() && self.min_region_area_m2 >= 0.0) {
            return bad("min_region_area_m2", self.min_region_area_m2, "an area >= 0");
        }
        if !(self.correction_reach_m.is_finite() && self.correction_reach_m >= 0.0) {
            return bad("correction_reach_m", self.correction_reach_m, "a distance >= 0");
        }
        if let Some(t) = self.target_m
            && !(t.is_finite() && t >= self.low_m && t <= self.high_m) {
                return bad("target_m", t, "a value within [low, high]");
            }
        self.nozzle.validate()?;
        Ok(())
    }
}

/// Class of a design cell. The numeric codes are those of the `class` field in
/// `thickness.ply`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum ThicknessClass {
    /// Off the design surface (not part of the check).
    OffDesign = 0,
    /// On the design but not observed.
    Unobserved = 1,
    /// Below the lower threshold.
    TooLittle = 2,
    /// Between the thresholds.
    Sufficient = 3,
    /// Above the upper threshold.
    TooMuch = 4,
}

/// A connected region of one class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Its class.
    pub class: ThicknessClass,
    /// Cell indices (row-major in the design grid).
    #[serde(skip)]
    pub cells: Vec<u32>,
    /// Number of cells.
    pub cell_count: usize,
    /// Surface area, square metres.
    pub area_m2: f64,
    /// Area-weighted centroid of its design points, base frame, metres.
    pub centroid_base_m: [f64; 3],
    /// Bounding box of its design points, base frame, metres: `[min, max]`.
    pub bounds_base_m: [[f64; 3]; 2],
    /// Mean checked value, metres (NaN for unobserved regions).
    pub mean_value_m: f64,
    /// Most extreme value (minimum for too little, maximum for too much), metres.
    pub extreme_value_m: f64,
    /// The value of the region's least deviating part: the area-weighted 90th percentile
    /// for too little (10th for too much), metres; NaN for unobserved regions. The 90 % is an
    /// assumption: close to the region's shallowest part, robust to single noisy cells.
    pub near_value_m: f64,
    /// For too little: the thickness a correction adds, metres. With no correction reach
    /// known, what lifts [`Region::near_value_m`] to the target. Otherwise the lift that
    /// leaves the largest area within the thresholds among all the observed cells the spray
    /// reaches (the region's and those within the reach of them), each raised by the lift,
    /// and counted out above the upper threshold less a fifth of the lift (a correction's
    /// deposit varies across its raster; the fifth is an assumption): the middle of the
    /// lifts that do best, in 0.1 mm steps from the nozzle's thinnest deposit to what lifts
    /// the region's deepest cell to the target. 0 where no such lift gains area over not
    /// spraying (spraying would push more of its surroundings over the threshold than it
    /// brings in: [`Action::Uncorrectable`]); NaN for other classes and for regions too
    /// small to act on.
    pub lift_m: f64,
    /// Whether it reaches the minimum area and so triggers an action.
    pub actionable: bool,
}

/// What the cell should do about one region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum Action {
    /// Spray the region again with this nozzle setting. The setting deposits what lifts the
    /// region's least deficient part ([`Region::near_value_m`]) to the target, not the mean
    /// missing: where the deficit varies across the region, the mean would overshoot its
    /// shallow parts, and too much material cannot be corrected while too little can (the
    /// deeper parts get the rest in the next iteration). Knowing how far the spray reaches,
    /// it deposits [`Region::lift_m`]: the spray also lands around the region, on cells that
    /// may already be near the upper threshold.
    SprayMore {
        /// Index into [`ThicknessReport::regions`].
        region: usize,
        /// Mean thickness missing to reach the target, metres.
        missing_thickness_m: f64,
        /// Speed, stand-off and passes that deposit the correction.
        setting: NozzleSetting,
    },
    /// Material is missing but no nozzle setting within limits deposits it: a human decides.
    CannotSpray {
        /// Index into [`ThicknessReport::regions`].
        region: usize,
        /// Mean thickness missing, metres.
        missing_thickness_m: f64,
        /// Why.
        reason: Infeasible,
    },
    /// Material is missing over at least a footprint, but every lift the nozzle can lay
    /// would push more of the cells the spray reaches over the upper threshold than it
    /// brings into tolerance ([`Region::lift_m`] is 0): a correction cannot help, a human
    /// decides.
    Uncorrectable {
        /// Index into [`ThicknessReport::regions`].
        region: usize,
        /// Mean thickness missing to reach the target, metres.
        missing_thickness_m: f64,
    },
    /// Too much material: stop for human intervention.
    StopForHuman {
        /// Index into [`ThicknessReport::regions`].
        region: usize,
        /// Largest excess over the upper threshold, metres.
        excess_thickness_m: f64,
    },
    /// A large area was not observed: scan it again.
    Rescan {
        /// Index into [`ThicknessReport::regions`].
        region: usize,
    },
}

/// The overall decision of one check, most severe first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// Too much material or an impossible correction: a human must intervene.
    StopForHuman,
    /// Spray the listed regions again.
    SprayMore,
    /// Scan unobserved regions again before judging them.
    Rescan,
    /// Every observed area is sufficient: go on with the next step.
    Continue,
}

/// Surface area per class, square metres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ClassAreas {
    /// Unobserved.
    pub unobserved_m2: f64,
    /// Too little material.
    pub too_little_m2: f64,
    /// Sufficient.
    pub sufficient_m2: f64,
    /// Too much material.
    pub too_much_m2: f64,
}

/// The result of one thickness check.
#[derive(Debug, Clone, PartialEq)]
pub struct ThicknessReport {
    /// What was checked.
    pub mode: CheckMode,
    /// The parameters used.
    pub config: ThicknessConfig,
    /// The target value of corrections, metres.
    pub target_m: f64,
    /// Checked value per cell, metres (NaN unobserved).
    pub value_m: Vec<f32>,
    /// Uncertainty of the value per cell, metres.
    pub uncertainty_m: Vec<f32>,
    /// Class per cell.
    pub classes: Vec<ThicknessClass>,
    /// Connected regions of too little, too much and unobserved cells.
    pub regions: Vec<Region>,
    /// The actions, for actionable regions.
    pub actions: Vec<Action>,
    /// The overall decision.
    pub decision: Decision,
    /// Area per class.
    pub areas: ClassAreas,
}

/// Checks the deviation of a fused surface from the design.
pub fn check_deviation(
    grid: &DesignGrid,
    fused: &FusedSurface,
    config: &ThicknessConfig,
    deposition: &DepositionRelation,
) -> Result<ThicknessReport, ThicknessError> {
    if fused.deviation_m.len() != grid.len() {
        return Err(ThicknessError::GridMismatch { got: fused.deviation_m.len(), expected: grid.len() });
    }
    check(grid, fused.deviation_m.clone(), fused.uncertainty_m.clone(), CheckMode::Deviation, config, deposition)
}

/// Checks the layer added between an earlier fused surface and the current one (both on
/// the same grid): `value = current - earlier` per cell, observed where both are.
pub fn check_layer(
    grid: &DesignGrid,
    current: &FusedSurface,
    earlier: &FusedSurface,
    config: &ThicknessConfig,
    deposition: &DepositionRelation,
) -> Result<ThicknessReport, ThicknessError> {
    for f in [current, earlier] {
        if f.deviation_m.len() != grid.len() {
            return Err(ThicknessError::GridMismatch { got: f.deviation_m.len(), expected: grid.len() });
        }
    }
    let value = current.deviation_m.iter().zip(&earlier.deviation_m).map(|(a, b)| a - b).collect();
    let uncertainty =
        current.uncertainty_m.iter().zip(&earlier.uncertainty_m).map(|(a, b)| a.hypot(*b)).collect();
    check(grid, value, uncertainty, CheckMode::Layer, config, deposition)
}

fn check(
    grid: &DesignGrid,
    value_m: Vec<f32>,
    uncertainty_m: Vec<f32>,
    mode: CheckMode,
    config: &ThicknessConfig,
    deposition: &DepositionRelation,
) -> Result<ThicknessReport, ThicknessError> {
    config.validate()?;
    let target = config.target(mode);
    let (low, high) = (config.low_m as f32, config.high_m as f32);
    let classes: Vec<ThicknessClass> = (0..grid.len())
        .into_par_iter()
        .map(|i| {
            let v = value_m[i];
            if !grid.is_on_design(i) {
                ThicknessClass::OffDesign
            } else if v.is_nan() {
                ThicknessClass::Unobserved
            } else if v < low {
                ThicknessClass::TooLittle
            } else if v > high {
                ThicknessClass::TooMuch
            } else {
                ThicknessClass::Sufficient
            }
        })
        .collect();
    let mut areas = ClassAreas::default();
    for (i, c) in classes.iter().enumerate() {
        let a = grid.cell_area_m2(i);
        match c {
            ThicknessClass::Unobserved => areas.unobserved_m2 += a,
            ThicknessClass::TooLittle => areas.too_little_m2 += a,
            ThicknessClass::Sufficient => areas.sufficient_m2 += a,
            ThicknessClass::TooMuch => areas.too_much_m2 += a,
            ThicknessClass::OffDesign => {}
        }
    }
    let thinnest = deposition.thickness_m(config.nozzle.speed_max_m_per_s, config.nozzle.standoff_max_m, config.nozzle.line_spacing_m);
    let regions = regions(grid, &classes, &value_m, config, target, thinnest);
    let mut actions = Vec::new();
    for (index, r) in regions.iter().enumerate().filter(|(_, r)| r.actionable) {
        actions.push(match r.class {
            ThicknessClass::TooLittle if r.lift_m == 0.0 => {
                Action::Uncorrectable { region: index, missing_thickness_m: target - r.mean_value_m }
            }
            ThicknessClass::TooLittle => {
                let missing = target - r.mean_value_m;
                match deposition.setting_for(r.lift_m, &config.nozzle) {
                    Ok(setting) => Action::SprayMore { region: index, missing_thickness_m: missing, setting },
                    Err(reason) => Action::CannotSpray { region: index, missing_thickness_m: missing, reason },
                }
            }
            ThicknessClass::TooMuch => {
                Action::StopForHuman { region: index, excess_thickness_m: r.extreme_value_m - config.high_m }
            }
            _ => Action::Rescan { region: index },
        });
    }
    let decision = if actions.iter().any(|a| matches!(a, Action::StopForHuman { .. } | Action::CannotSpray { .. } | Action::Uncorrectable { .. })) {
        Decision::StopForHuman
    } else if actions.iter().any(|a| matches!(a, Action::SprayMore { .. })) {
        Decision::SprayMore
    } else if actions.iter().any(|a| matches!(a, Action::Rescan { .. })) {
        Decision::Rescan
    } else {
        Decision::Continue
    };
    Ok(ThicknessReport {
        mode,
        config: *config,
        target_m: target,
        value_m,
        uncertainty_m,
        classes,
        regions,
        actions,
        decision,
        areas,
    })
}

/// The area-weighted `q` quantile of sorted `(value, area)` pairs (NaN if empty).
fn quantile(sorted: &[(f64, f64)], q: f64) -> f64 {
    let total: f64 = sorted.iter().map(|(_, a)| a).sum();
    let mut acc = 0.0;
    for &(v, a) in sorted {
        acc += a;
        if acc >= q * total {
            return v;
        }
    }
    sorted.last().map_or(f64::NAN, |&(v, _)| v)
}

/// The area-weighted mean, the most extreme value (the maximum if `too_much`, else the
/// minimum) and the value of the least deviating part (see [`Region::near_value_m`]) of
/// `cells`, whose area is `area_m2`.
fn value_summary(grid: &DesignGrid, cells: &[u32], values: &[f32], too_much: bool, area_m2: f64) -> (f64, f64, f64) {
    let (mut sum_v, mut extreme) = (0.0, if too_much { f64::NEG_INFINITY } else { f64::INFINITY });
    // (value, area) from the extreme towards the tolerance band.
    let mut weighted: Vec<(f64, f64)> = Vec::with_capacity(cells.len());
    for &i in cells {
        let v = f64::from(values[i as usize]);
        let a = grid.cell_area_m2(i as usize);
        sum_v += v * a;
        extreme = if too_much { extreme.max(v) } else { extreme.min(v) };
        weighted.push((if too_much { -v } else { v }, a));
    }
    weighted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let near = quantile(&weighted, 0.9);
    (sum_v / area_m2, extreme, if too_much { -near } else { near })
}

/// The observed cells (value, area) a correction of `cells` reaches: the region's own and
/// those within `reach` cells of them.
fn reached_values(grid: &DesignGrid, cells: &[u32], values: &[f32], reach: isize) -> Vec<(f64, f64)> {
    let (cols, rows) = (grid.cols() as isize, grid.rows() as isize);
    let mut reached = vec![false; grid.len()];
    let mut out = Vec::new();
    for &i in cells {
        let (c, r) = ((i as usize % grid.cols()) as isize, (i as usize / grid.cols()) as isize);
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let (nc, nr) = (c + dc, r + dr);
                if dc * dc + dr * dr > reach * reach || nc < 0 || nr < 0 || nc >= cols || nr >= rows {
                    continue;
                }
                let j = (nr * cols + nc) as usize;
                if !reached[j] {
                    reached[j] = true;
                    if grid.is_on_design(j) && values[j].is_finite() {
                        out.push((f64::from(values[j]), grid.cell_area_m2(j)));
                    }
                }
            }
        }
    }
    out
}

/// The lift in `[from_m, to_m]` (0.1 mm steps) that leaves the most of `reached` (value,
/// area) within the thresholds, as [`Region::lift_m`] describes; 0 if none beats not
/// spraying.
fn best_lift(reached: &[(f64, f64)], config: &ThicknessConfig, from_m: f64, to_m: f64) -> f64 {
    let within = |lift: f64| -> f64 {
        let (low, high) = (config.low_m, config.high_m - 0.2 * lift);
        reached.iter().filter(|(v, _)| (low..=high).contains(&(v + lift))).map(|(_, a)| a).sum()
    };
    const STEP_M: f64 = 1e-4;
    let steps = ((to_m - from_m) / STEP_M).ceil().max(0.0) as usize;
    let lifts: Vec<f64> = (0..=steps).map(|k| from_m + k as f64 * STEP_M).collect();
    let scores: Vec<f64> = lifts.iter().map(|&l| within(l)).collect();
    let best = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // Ties within a square millimetre.
    if best <= within(0.0) + 1e-6 {
        return 0.0;
    }
    // The first run of best lifts, and its middle.
    let first = scores.iter().position(|&s| s >= best - 1e-6).unwrap_or(0);
    let last = first + scores[first..].iter().take_while(|&&s| s >= best - 1e-6).count() - 1;
    0.5 * (lifts[first] + lifts[last])
}

/// Regions of too little, too much and unobserved cells, in scan order of their first cell
/// (cells within a region in flood-fill order). Too-much and unobserved regions are
/// 8-connected; too-little cells link across gaps narrower than the footprint's radius
/// (`sqrt(min_region_area_m2 / pi)`), since one correction covers such patches together,
/// and a texture's slopes leave a deficit as many small patches close together.
fn regions(
    grid: &DesignGrid,
    classes: &[ThicknessClass],
    values: &[f32],
    config: &ThicknessConfig,
    target: f64,
    thinnest_m: f64,
) -> Vec<Region> {
    let footprint_cells = ((config.min_region_area_m2 / std::f64::consts::PI).sqrt() / grid.cell_size_m()).round() as usize;
    let little = linked_components(grid.cols(), grid.rows(), footprint_cells, |i| {
        (classes[i] == ThicknessClass::TooLittle).then_some(ThicknessClass::TooLittle)
    });
    let others = connected_components(grid.cols(), grid.rows(), |i| match classes[i] {
        ThicknessClass::TooMuch | ThicknessClass::Unobserved => Some(classes[i]),
        _ => None,
    });
    let mut components: Vec<(ThicknessClass, Vec<u32>)> = little.into_iter().chain(others).collect();
    components.sort_by_key(|(_, cells)| cells[0]);
    components
        .into_iter()
        .map(|(class, cells)| {
            let geometry = RegionGeometry::of(grid, &cells);
            let (mean, extreme, near) = if class == ThicknessClass::Unobserved {
                // Unobserved cells have no values to summarise.
                (f64::NAN, f64::NAN, f64::NAN)
            } else {
                value_summary(grid, &cells, values, class == ThicknessClass::TooMuch, geometry.area_m2)
            };
            let actionable = geometry.area_m2 >= config.min_region_area_m2;
            let lift_m = if actionable && class == ThicknessClass::TooLittle {
                let reach = (config.correction_reach_m / grid.cell_size_m()).floor() as isize;
                if reach > 0 {
                    best_lift(&reached_values(grid, &cells, values, reach), config, thinnest_m, target - extreme)
                } else {
                    target - near
                }
            } else {
                f64::NAN
            };
            Region {
                class,
                cell_count: cells.len(),
                cells,
                area_m2: geometry.area_m2,
                centroid_base_m: geometry.centroid_base_m,
                bounds_base_m: geometry.bounds_base_m,
                mean_value_m: mean,
                extreme_value_m: extreme,
                near_value_m: near,
                lift_m,
                actionable,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::test_meshes::panel;

    #[test]
    fn a_correction_lifts_by_what_leaves_the_most_area_within_tolerance() {
        // A flat 0.2 m panel on a 5 mm grid: a 4 mm deficit square of 30 mm (6 cells), a
        // strip right of it at `right_m` (`right_cols` wide, 6 or `2 * half_rows` cells tall),
        // the rest on the design.
        let grid = DesignGrid::new(&panel(41, 0.2, |_, _| 0.0), 0.005).expect("grid");
        let (cols, rows) = (grid.cols(), grid.rows());
        let values = |right_m: f32, right_cols: usize, half_rows: usize| -> Vec<f32> {
            (0..grid.len())
                .map(|i| {
                    let (c, r) = (i % cols, i / cols);
                    let in_rows = |half: usize| (rows / 2 - half..rows / 2 + half).contains(&r);
                    if in_rows(3) && (cols / 2 - 3..cols / 2 + 3).contains(&c) {
                        -0.004
                    } else if in_rows(half_rows) && (cols / 2 + 3..cols / 2 + 3 + right_cols).contains(&c) {
                        right_m
                    } else {
                        0.0
                    }
                })
                .collect()
        };
        let config = ThicknessConfig {
            low_m: -2e-3,
            high_m: 3e-3,
            target_m: None,
            min_region_area_m2: 1e-4,
            correction_reach_m: 0.0,
            nozzle: NozzleLimits::default(),
        };
        let relation = DepositionRelation::default();
        let run = |values: Vec<f32>, config: &ThicknessConfig| {
            let n = values.len();
            let report = check(&grid, values, vec![0.0; n], CheckMode::Deviation, config, &relation).expect("check");
            let region = report.regions.iter().find(|r| r.class == ThicknessClass::TooLittle).expect("the deficit").clone();
            let deposited = report.actions.iter().find_map(|a| match a {
                Action::SprayMore { setting, .. } => {
                    Some(relation.thickness_m(setting.speed_m_per_s, setting.standoff_m, setting.line_spacing_m) * f64::from(setting.passes))
                }
                _ => None,
            });
            (region, deposited, report.decision)
        };
        // Not knowing its reach, the correction lifts the deficit to the target (0).
        let (region, deposited, _) = run(values(0.001, 5, 3), &config);
        assert!((region.lift_m - 0.004).abs() < 1e-9 && (deposited.expect("a correction") - 0.004).abs() < 1e-9);
        // Reaching 30 mm around, it also covers the 30 strip cells 1 mm up and many on the
        // design. Lifts of 2.0 mm bring the 36 deficit cells in; above 1.67 mm the strip
        // (1 + lift > 3 - lift / 5) and above 2.5 mm the design cells leave: 2.0-2.5 do best.
        let reach = ThicknessConfig { correction_reach_m: 0.03, ..config };
        let (region, deposited, _) = run(values(0.001, 5, 3), &reach);
        // (In 0.1 mm steps; the 4 mm deficit in single precision is a hair deeper.)
        assert!((region.lift_m - 0.00225).abs() < 0.6e-4, "lift {}", region.lift_m);
        assert!((deposited.expect("a correction") - region.lift_m).abs() < 1e-9);
        // A taller strip 2.9 mm up: every lift loses more of it than it brings in. The
        // deficit stays, large enough to act on, and no correction can help: a human decides.
        let (region, deposited, decision) = run(values(0.0029, 8, 10), &reach);
        assert_eq!(region.lift_m, 0.0);
        assert!(region.actionable && deposited.is_none() && decision == Decision::StopForHuman);
        let bad = ThicknessConfig { correction_reach_m: f64::NAN, ..config };
        let v = values(0.001, 5, 3);
        assert!(check(&grid, v.clone(), vec![0.0; v.len()], CheckMode::Deviation, &bad, &relation).is_err());
    }
}
