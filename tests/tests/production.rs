//! The whole production loop: the quickstart panel goes through all four steps, with every
//! thickness and surface check, and the GFS lets it finish (the README's main job): a
//! sound panel passes every check, none of them asks for rework it cannot get.

use spraycell_tests::{ci_size, load, run};

#[test]
fn the_quickstart_panel_is_produced_through_all_four_steps() {
    let report = run(&load("quickstart", &ci_size()));
    let decisions: Vec<(&str, &str)> = report.decisions.iter().map(|d| (d.step.as_str(), d.decision.as_str())).collect();
    assert_eq!(report.outcome, "finished", "{decisions:#?}");
    for step in ["I", "II", "III", "IV"] {
        assert!(decisions.contains(&(step, &*format!("check step {step}"))), "no check of step {step}: {decisions:#?}");
    }
    for step in ["I", "III"] {
        let within = report.thickness[step].fraction_within_tolerance;
        assert!(within >= 0.98, "step {step}: {within:.4} within tolerance");
    }
    for step in ["I", "II", "IV"] {
        assert!(report.classification[step].contains_key("robotic_flat"), "no surface check scored after step {step}");
    }
}
