//! Thickness classes, regions and actions on fused synthetic scans.

use gfs::deposition::{DepositionRelation, NozzleLimits};
use gfs::design_grid::DesignGrid;
use gfs::fusion::{FusionConfig, fuse};
use gfs::thickness::{Action, Decision, ThicknessClass, ThicknessConfig, check_deviation, check_layer};

use crate::fusion::views;
use crate::scene::{self, Render};

fn config(min_area_m2: f64) -> ThicknessConfig {
    ThicknessConfig { low_m: -2e-3, high_m: 3e-3, target_m: None, min_region_area_m2: min_area_m2, correction_reach_m: 0.0, nozzle: NozzleLimits::default() }
}

#[test]
fn deficit_and_excess_become_spray_and_stop_actions() {
    let grid = DesignGrid::new(&scene::design(), 4e-3).expect("grid");
    let fused = fuse(&grid, &views(&scene::stations(), Render::default()), &FusionConfig::default()).expect("fuse");
    let relation = DepositionRelation::default();
    let report = check_deviation(&grid, &fused, &config(0.002), &relation).expect("check");
    assert_eq!(report.decision, Decision::StopForHuman);
    let disc = |r: f64| std::f64::consts::PI * r * r;
    // One actionable too-little region: the 4 mm deficit disc.
    let little: Vec<_> = report.regions.iter().enumerate().filter(|(_, r)| r.class == ThicknessClass::TooLittle && r.actionable).collect();
    assert_eq!(little.len(), 1, "{} regions", report.regions.len());
    let (index, region) = little[0];
    assert!((region.area_m2 / disc(0.08) - 1.0).abs() < 0.1, "area {}", region.area_m2);
    assert!((region.centroid_base_m[0] - 1.2).abs() < 0.005 && (region.centroid_base_m[1] - 0.1).abs() < 0.005);
    let spray = report.actions.iter().find_map(|a| match a {
        Action::SprayMore { region, missing_thickness_m, setting } if *region == index => Some((*missing_thickness_m, *setting)),
        _ => None,
    });
    let (missing, setting) = spray.expect("a spray-more action for the deficit");
    assert!((missing - 0.004).abs() < 0.3e-3, "missing {missing}");
    let deposited = relation.thickness_m(setting.speed_m_per_s, setting.standoff_m, setting.line_spacing_m) * f64::from(setting.passes);
    // The correction lifts the region's least deficient part to the target: no overshoot.
    assert!((deposited - (report.target_m - region.near_value_m)).abs() < 1e-9);
    assert!(deposited <= missing + 1e-9 && deposited > 0.0, "deposited {deposited}, missing {missing}");
    // One too-much region: the 5 mm excess, a stop for a human.
    let much: Vec<_> = report.regions.iter().enumerate().filter(|(_, r)| r.class == ThicknessClass::TooMuch && r.actionable).collect();
    assert_eq!(much.len(), 1);
    assert!((much[0].1.area_m2 / disc(0.06) - 1.0).abs() < 0.1);
    let stop = report.actions.iter().find_map(|a| match a {
        Action::StopForHuman { region, excess_thickness_m } if *region == much[0].0 => Some(*excess_thickness_m),
        _ => None,
    });
    let excess = stop.expect("a stop action for the excess");
    assert!((excess - 0.002).abs() < 1.0e-3, "excess {excess}");
    // Area per class adds up to the observed and unobserved design area.
    let a = report.areas;
    let total = a.unobserved_m2 + a.too_little_m2 + a.sufficient_m2 + a.too_much_m2;
    assert!((total - 0.36).abs() < 0.005, "total area {total}");
}

#[test]
fn regions_smaller_than_the_footprint_trigger_nothing() {
    let grid = DesignGrid::new(&scene::design(), 4e-3).expect("grid");
    let fused = fuse(&grid, &views(&scene::stations(), Render::default()), &FusionConfig::default()).expect("fuse");
    // A footprint larger than both discs and than any unobserved corner.
    let report = check_deviation(&grid, &fused, &config(0.1), &DepositionRelation::default()).expect("check");
    assert!(report.actions.is_empty(), "{} actions", report.actions.len());
    assert_eq!(report.decision, Decision::Continue);
    assert!(report.regions.iter().any(|r| r.class == ThicknessClass::TooMuch && !r.actionable));
}

#[test]
fn layer_mode_measures_the_material_added_since_the_bare_scan() {
    let grid = DesignGrid::new(&scene::design(), 4e-3).expect("grid");
    let stations = scene::stations();
    let bare = fuse(&grid, &views(&stations, Render { material: false, seed: 50, ..Render::default() }), &FusionConfig::default()).expect("fuse");
    let now = fuse(&grid, &views(&stations, Render::default()), &FusionConfig::default()).expect("fuse");
    // Layer thresholds around nothing-added: the deficit is a negative layer here.
    let config = ThicknessConfig { low_m: -2e-3, high_m: 2e-3, ..config(0.002) };
    let report = check_layer(&grid, &now, &bare, &config, &DepositionRelation::default()).expect("check");
    let deficit = report
        .regions
        .iter()
        .find(|r| r.class == ThicknessClass::TooLittle && r.actionable)
        .expect("the deficit region");
    assert!((deficit.mean_value_m + 0.004).abs() < 0.3e-3, "mean layer over the deficit {}", deficit.mean_value_m);
    let p = grid.locate(&nalgebra::Point3::new(1.2, 0.1, 0.5)).expect("on design").0;
    assert_eq!(report.classes[p], ThicknessClass::TooLittle);
    assert!(report.actions.iter().any(|a| matches!(a, Action::StopForHuman { .. })));
}

#[test]
fn a_deficit_too_large_for_the_nozzle_cannot_be_sprayed() {
    let grid = DesignGrid::new(&scene::design(), 4e-3).expect("grid");
    let fused = fuse(&grid, &views(&scene::stations()[..1], Render::default()), &FusionConfig::default()).expect("fuse");
    let tight = NozzleLimits { max_passes: 1, speed_min_m_per_s: 0.3, ..NozzleLimits::default() };
    let report = check_deviation(&grid, &fused, &ThicknessConfig { nozzle: tight, ..config(0.002) }, &DepositionRelation::default()).expect("check");
    assert!(report.actions.iter().any(|a| matches!(a, Action::CannotSpray { .. })), "{} actions", report.actions.len());
    assert_eq!(report.decision, Decision::StopForHuman);
}
