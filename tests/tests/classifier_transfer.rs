//! Classifier transfer (the analogue of the study's Table 5), step I only: classifiers trained on
//! manual flat samples score best on their own held-out pixels, lose accuracy on the
//! robot-sprayed panels, and land near the study's accuracies. The study's further
//! ordering, robotic flat above robotic irregular, is not asserted: the simulator does not
//! reproduce it for I (0.671 flat vs 0.746 irregular in the shipped scenario: the robotic
//! panels are 1-2 % undesired, mostly specks and isolated lumps; README, Limitations).

use spraycell_tests::{ci_size, load, run};

#[test]
fn accuracy_falls_from_manual_samples_to_robotic_panels() {
    // The shipped scenario's 20 manual samples and panels; fewer frames, step I only.
    let mut edits = ci_size();
    edits.retain(|(key, _)| *key != "scan.frames");
    edits.push(("scan.frames", toml::Value::Integer(10)));
    edits.push(("strategy.steps", toml::Value::Array(vec!["I".into()])));
    let report = run(&load("classifier_transfer", &edits));
    let sets = &report.classification["I"];
    let accuracy = |set: &str| sets.get(set).unwrap_or_else(|| panic!("no {set} score: {sets:#?}")).accuracy_before;
    let (manual, flat, irregular) = (accuracy("manual_flat_validation"), accuracy("robotic_flat"), accuracy("robotic_irregular"));
    eprintln!("classifier I: manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
    // Balanced accuracy of two classes: 0.5 is chance.
    assert!(manual > 0.6, "manual validation {manual:.3}");
    assert!(manual > flat && manual > irregular, "manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
    // The study's baseline (15 mm, forest, no filtering): about 0.85 on manual flat
    // validation, about 0.75 on robotic irregular. "Near" here: within 7 and 8 points (this
    // reduced run: 0.857 and 0.738; robotic flat 0.678).
    assert!((manual - 0.85).abs() <= 0.07, "manual validation {manual:.3}, the study about 0.85");
    assert!((irregular - 0.75).abs() <= 0.08, "robotic irregular {irregular:.3}, the study about 0.75");
}
