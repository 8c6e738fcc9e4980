//! Classifier transfer (the analogue of the study's Table 5), steps I and II: classifiers
//! trained on manual flat samples score best on their own held-out pixels, lose accuracy on
//! the robot-sprayed panels, and land near the study's accuracies. The study's full ordering,
//! manual above robotic flat above robotic irregular, is asserted for II (it holds on 5 of the
//! 6 seeds of `sweeps/transfer_seeds.toml` and on their mean); for I it holds on the mean
//! over those seeds but not on every one (a robotic panel is 1.5–5.4 % undesired, a few dozen lumps, so its
//! accuracy moves by several points from panel to panel; README, Limitations), so on this one
//! seed manual above both is asserted, and the mechanism of the ordering: the relief is read
//! as a defect, so less of the irregular panel's sound surface is recognised as sound.

use spraycell_tests::{ci_size, load, run};

#[test]
fn accuracy_falls_from_manual_samples_to_robotic_panels_and_for_compaction_from_flat_to_irregular() {
    // The shipped scenario's 20 manual samples and panels; fewer frames, steps I and II.
    let mut edits = ci_size();
    edits.retain(|(key, _)| *key != "scan.frames");
    edits.push(("scan.frames", toml::Value::Integer(10)));
    edits.push(("strategy.steps", toml::Value::Array(vec!["I".into(), "II".into()])));
    let report = run(&load("classifier_transfer", &edits));
    let accuracies = |step: &str| {
        let sets = &report.classification[step];
        let accuracy = |set: &str| sets.get(set).unwrap_or_else(|| panic!("no {set} score for {step}: {sets:#?}")).accuracy_before;
        let scores = (accuracy("manual_flat_validation"), accuracy("robotic_flat"), accuracy("robotic_irregular"));
        eprintln!("classifier {step}: manual {:.3}, robotic flat {:.3}, robotic irregular {:.3}", scores.0, scores.1, scores.2);
        scores
    };
    // Compaction: the study's ordering (this reduced run: 0.963 > 0.880 > 0.831).
    let (manual, flat, irregular) = accuracies("II");
    assert!(manual > flat && flat > irregular, "II: manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
    // The relief read as a defect: classifier I recognises less of the irregular panel's
    // sound surface (this reduced run: 0.923 flat, 0.849 irregular; 0.89-0.97 against
    // 0.65-0.85 on each of the sweep's 6 seeds).
    let desired_recall = |set: &str| {
        let c = &report.classification["I"][set].confusion.counts;
        c[0] as f64 / (c[0] + c[1]) as f64
    };
    let (flat_sound, irregular_sound) = (desired_recall("robotic_flat"), desired_recall("robotic_irregular"));
    eprintln!("classifier I, desired recall: robotic flat {flat_sound:.3}, robotic irregular {irregular_sound:.3}");
    assert!(flat_sound > irregular_sound, "I, sound surface recognised: robotic flat {flat_sound:.3}, robotic irregular {irregular_sound:.3}");
    let (manual, flat, irregular) = accuracies("I");
    // Balanced accuracy of two classes: 0.5 is chance.
    assert!(manual > 0.6, "manual validation {manual:.3}");
    assert!(manual > flat && manual > irregular, "manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
    // The study's baseline (15 mm, forest, no filtering): about 0.85 on manual flat
    // validation, about 0.75 on robotic irregular. "Near" here: within 7 and 8 points (this
    // reduced run: 0.857 and 0.690; robotic flat 0.678).
    assert!((manual - 0.85).abs() <= 0.07, "manual validation {manual:.3}, the study about 0.85");
    assert!((irregular - 0.75).abs() <= 0.08, "robotic irregular {irregular:.3}, the study about 0.75");
}
