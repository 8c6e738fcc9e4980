//! Deliberate defects of a robotic panel (`[defects]`): surface faults planted on purpose.
//!
//! The experimenter has the robot spoil some patches of the panel after the work of the
//! surface-checked steps that `[defects] steps` names, with one extra pass of the step's tool
//! over each patch, mis-set as the professional mis-set it by hand for the manual samples
//! ([`Defect::setting_factor`]):
//!
//! - I: a quick coat of a *lumpy* mix, or a quick coat sprayed from *too far* (open, porous);
//! - II: a roller pass with *excess force* (marks, pulled fibres);
//! - IV: a trowel pass *too fast* (chatter).
//!
//! These are the defects one extra robot pass can make; the others of the manual samples
//! (a thin layer, a patch left unrolled or rolled late, ...) would change the step's own
//! work. The GFS is not told: it checks the panel as any other, and its surface check should
//! find the patches and have them worked again (`tests/tests/planted_faults.rs`). A panel
//! produced well leaves only a few marginal defects (1–2 % of it, mostly specks under the
//! tool's footprint); spoiled patches also make sample panels that show both surface types
//! in clear patches, as the study's samples did (README, classifier transfer).

use anyhow::Result;
use rand::RngExt;
use sim::manual::Defect;

use crate::cell::{Area, Cell, PassSetting, WorkOutcome};
use crate::scenario::{DefectSpec, Scenario};
use gfs::steps::ProductionStep;

/// A patch to spoil and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedDefect {
    /// The patch, world x/y.
    pub area: Area,
    /// The defect.
    pub defect: Defect,
    /// Its severity, `[0, 1]`.
    pub severity: f64,
}

/// The defects one extra robot pass of the step's tool makes (none for step III, which has
/// no surface check).
fn modes(step: ProductionStep) -> &'static [Defect] {
    match step {
        ProductionStep::I => &[Defect::Lumpy, Defect::Open],
        ProductionStep::II => &[Defect::OverRolled],
        ProductionStep::III => &[],
        ProductionStep::IV => &[Defect::FastTrowel],
    }
}

/// The patches of `panel` to spoil after `step` (none if `spec.steps` does not name it):
/// the panel is tiled by the whole number of
/// patches closest to `spec.patch_size_m` along each side, each spoiled with
/// `spec.probability`, its mode and severity drawn uniformly, all from the component stream
/// `defects-<step>` of `seed` (the same layout on every panel of the same size and seed).
pub fn plan(spec: &DefectSpec, step: ProductionStep, panel: Area, seed: u64) -> Vec<PlannedDefect> {
    let modes = modes(step);
    if modes.is_empty() || !spec.steps.iter().any(|s| s == step.name()) {
        return Vec::new();
    }
    let mut rng = sim::rng::component_rng(seed, &format!("defects-{}", step.name()));
    let size = [panel.max_x_m - panel.min_x_m, panel.max_y_m - panel.min_y_m];
    let [nx, ny] = size.map(|s| (s / spec.patch_size_m).round().max(1.0) as usize);
    let (wx, wy) = (size[0] / nx as f64, size[1] / ny as f64);
    let mut planned = Vec::new();
    for k in 0..nx * ny {
        let (px, py) = ((k % nx) as f64, (k / nx) as f64);
        // Every draw is made for every patch, so that one patch's outcome does not shift
        // the next one's.
        let spoiled = rng.random_bool(spec.probability);
        let defect = modes[rng.random_range(0..modes.len())];
        let severity = rng.random_range(spec.severity[0]..=spec.severity[1]);
        if spoiled {
            let area = Area {
                min_x_m: panel.min_x_m + px * wx,
                max_x_m: panel.min_x_m + (px + 1.0) * wx,
                min_y_m: panel.min_y_m + py * wy,
                max_y_m: panel.min_y_m + (py + 1.0) * wy,
            };
            planned.push(PlannedDefect { area, defect, severity });
        }
    }
    planned
}

/// Spoils one patch: one pass of the step's tool over it, mis-set for the defect. A spray
/// coat runs at twice the scenario's speed (a quick coat on top of the layer).
pub fn make(cell: &mut Cell, scenario: &Scenario, step: ProductionStep, planned: &PlannedDefect) -> Result<WorkOutcome> {
    let mut process = scenario.process.clone();
    let mut setting = cell.default_setting(step);
    let factor = planned.defect.setting_factor(planned.severity);
    match planned.defect {
        Defect::Lumpy => {
            process.spray.nozzle.clumps.rate_per_s *= factor;
            setting.speed_m_per_s *= 2.0;
        }
        Defect::Open => {
            let nozzle = &process.spray.nozzle;
            setting = PassSetting {
                speed_m_per_s: 2.0 * setting.speed_m_per_s,
                standoff_m: (setting.standoff_m * factor).min(0.95 * nozzle.max_standoff_m),
                line_spacing_m: setting.line_spacing_m,
            };
        }
        Defect::OverRolled => process.compaction.roller.force_n *= factor,
        Defect::FastTrowel => {
            let trowel = &process.trowel.trowel;
            setting.speed_m_per_s = (trowel.chatter_speed_m_per_s * factor).min(0.6 * trowel.max_speed_m_per_s);
        }
        other => anyhow::bail!("the robot cannot make a {other:?} defect with one extra pass"),
    }
    cell.work_with(step, Some(planned.area), setting, None, &process)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PANEL: Area = Area { min_x_m: 1.05, max_x_m: 1.55, min_y_m: -0.2, max_y_m: 0.2 };

    #[test]
    fn every_patch_is_spoiled_at_probability_one_and_the_tiling_covers_the_panel() {
        let spec = DefectSpec { probability: 1.0, ..DefectSpec::default() };
        // 0.5 m x 0.4 m at 12 cm: 4 x 3 patches of 12.5 x 13.3 cm.
        let planned = plan(&spec, ProductionStep::I, PANEL, 7);
        assert_eq!(planned.len(), 12);
        let area: f64 = planned.iter().map(|p| (p.area.max_x_m - p.area.min_x_m) * (p.area.max_y_m - p.area.min_y_m)).sum();
        assert!((area - 0.2).abs() < 1e-12, "patches cover {area} m²");
        for p in &planned {
            assert!(matches!(p.defect, Defect::Lumpy | Defect::Open), "{:?}", p.defect);
            assert!((0.2..=1.0).contains(&p.severity));
            assert!(p.area.min_x_m >= PANEL.min_x_m - 1e-12 && p.area.max_x_m <= PANEL.max_x_m + 1e-12);
        }
        assert!(plan(&spec, ProductionStep::II, PANEL, 7).iter().all(|p| p.defect == Defect::OverRolled));
        assert!(plan(&spec, ProductionStep::IV, PANEL, 7).iter().all(|p| p.defect == Defect::FastTrowel));
        assert!(plan(&spec, ProductionStep::III, PANEL, 7).is_empty(), "step III has no surface check");
        let only_ii = DefectSpec { steps: vec!["II".into()], ..spec.clone() };
        assert!(plan(&only_ii, ProductionStep::I, PANEL, 7).is_empty());
        assert_eq!(plan(&only_ii, ProductionStep::II, PANEL, 7), plan(&spec, ProductionStep::II, PANEL, 7));
    }

    #[test]
    fn the_layout_depends_on_the_seed_only() {
        let spec = DefectSpec::default();
        let a = plan(&spec, ProductionStep::IV, PANEL, 21);
        assert_eq!(a, plan(&spec, ProductionStep::IV, PANEL, 21));
        assert!(plan(&DefectSpec { probability: 0.0, ..spec.clone() }, ProductionStep::IV, PANEL, 21).is_empty());
        let other: Vec<_> = (22..30).map(|seed| plan(&spec, ProductionStep::IV, PANEL, seed)).collect();
        assert!(other.iter().any(|b| *b != a), "eight other seeds give the same layout");
    }
}
