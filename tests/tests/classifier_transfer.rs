//! Classifier transfer (the analogue of the study's Table 5): classifiers trained on manual
//! flat samples score best on their own held-out pixels, lose accuracy on the robot-worked
//! panels, and land near the study's accuracies. The study's full ordering, manual above
//! robotic flat above robotic irregular, is asserted for II on one seed (it holds on 5 of the
//! 6 seeds of `sweeps/transfer_seeds.toml` and on their mean). For I it holds on the mean over
//! seeds but not on every one: a robotic panel is 1.5–5.4 % undesired, a few dozen lumps, so
//! its accuracy moves by several points from panel to panel (RESULTS.md, "Classifier
//! transfer"). So on one seed manual above both is asserted, with the mechanism of the
//! ordering (the relief is read as a defect, so less of the irregular panel's sound surface
//! is recognised as sound), and the ordering itself on the mean over three seeds. For IV the
//! robotic panels are level within the seed-to-seed spread (flat above irregular on 7 of 12
//! seeds), so manual above both and the same mechanism are asserted, not their order.

use scenarios::report::Report;
use spraycell_tests::{ci_size, load, run};

/// The shipped scenario's 20 manual samples and panels at `seed`, with fewer frames,
/// producing only `steps`.
fn reduced_run(seed: u64, steps: &[&str]) -> Report {
    let mut edits = ci_size();
    edits.retain(|(key, _)| *key != "scan.frames");
    edits.push(("scan.frames", toml::Value::Integer(10)));
    edits.push(("strategy.steps", toml::Value::Array(steps.iter().map(|&s| s.into()).collect())));
    edits.push(("scenario.seed", toml::Value::Integer(i64::try_from(seed).expect("a small seed"))));
    run(&load("classifier_transfer", &edits))
}

/// The accuracies (before post-processing) of classifier `step` on the manual validation,
/// the robotic flat and the robotic irregular panel.
fn accuracies(report: &Report, step: &str) -> (f64, f64, f64) {
    let sets = &report.classification[step];
    let accuracy = |set: &str| sets.get(set).unwrap_or_else(|| panic!("no {set} score for {step}: {sets:#?}")).accuracy_before;
    let scores = (accuracy("manual_flat_validation"), accuracy("robotic_flat"), accuracy("robotic_irregular"));
    eprintln!(
        "seed {}, classifier {step}: manual {:.3}, robotic flat {:.3}, robotic irregular {:.3}",
        report.seed, scores.0, scores.1, scores.2
    );
    scores
}

#[test]
fn accuracy_falls_from_manual_samples_to_robotic_panels_and_for_compaction_from_flat_to_irregular() {
    let report = reduced_run(21, &["I", "II", "III", "IV"]);
    let accuracies = |step: &str| accuracies(&report, step);
    // Compaction: the study's ordering (this reduced run: 0.959 > 0.878 > 0.823).
    let (manual, flat, irregular) = accuracies("II");
    assert!(manual > flat && flat > irregular, "II: manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
    // The relief read as a defect: classifier I recognises less of the irregular panel's
    // sound surface (this reduced run: 0.897 flat, 0.794 irregular; 0.89-0.97 against
    // 0.65-0.85 on each of the sweep's 6 seeds, before the annotation noise's common draws).
    let desired_recall = |step: &str, set: &str| {
        let c = &report.classification[step][set].confusion.counts;
        c[0] as f64 / (c[0] + c[1]) as f64
    };
    let (flat_sound, irregular_sound) = (desired_recall("I", "robotic_flat"), desired_recall("I", "robotic_irregular"));
    eprintln!("classifier I, desired recall: robotic flat {flat_sound:.3}, robotic irregular {irregular_sound:.3}");
    assert!(flat_sound > irregular_sound, "I, sound surface recognised: robotic flat {flat_sound:.3}, robotic irregular {irregular_sound:.3}");
    // Trowelling: manual above both robotic panels (this reduced run: 0.909 > 0.746, 0.722;
    // over seeds 21-32 of `sweeps/transfer_reduced.toml`
    // manual is above robotic flat on every one, and 89.8 % against 73.4 % irregular on the
    // mean), and the relief read as a defect by classifier IV too (desired recall 0.948
    // flat, 0.616 irregular; 0.80-0.97 against 0.27-0.76 on each of the 6 full-size seeds,
    // before the common draws).
    // The irregular panel is 42 % undesired after IV here (33-43 % on the 6 full-size seeds:
    // the trowel's blade does not reach the valleys), so its balanced accuracy gains on the
    // undesired side what it loses on the sound side.
    let (manual, flat, irregular) = accuracies("IV");
    assert!(manual > flat && manual > irregular, "IV: manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
    let (flat_sound, irregular_sound) = (desired_recall("IV", "robotic_flat"), desired_recall("IV", "robotic_irregular"));
    eprintln!("classifier IV, desired recall: robotic flat {flat_sound:.3}, robotic irregular {irregular_sound:.3}");
    assert!(flat_sound > irregular_sound + 0.1, "IV, sound surface recognised: robotic flat {flat_sound:.3}, robotic irregular {irregular_sound:.3}");
    // Classifier I (this reduced run: manual 0.848, robotic flat 0.662, robotic irregular
    // 0.657); how near the study's figures it lands is checked on the mean over three seeds
    // in the next test.
    let (manual, flat, irregular) = accuracies("I");
    // Balanced accuracy of two classes: 0.5 is chance.
    assert!(manual > 0.6, "manual validation {manual:.3}");
    assert!(manual > flat && manual > irregular, "manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
}

#[test]
fn classifier_i_orders_the_robotic_panels_flat_above_irregular_on_the_mean_over_three_seeds() {
    // Seeds 21 (shipped), 22, 23, step I. Robotic flat minus irregular over the 6 seeds of
    // `sweeps/transfer_seeds.toml` at full size: +3.4 points on average, −2.9 to +12.0 per
    // seed (5.8 standard deviation); over seeds 21-32 of `sweeps/transfer_reduced.toml`: +3.5 ± 1.5
    // (standard error): the mean of three fresh seeds would have the study's sign about 85 % of
    // the time; on these fixed seeds it checks, with 4.6 points of margin, that the relief's
    // effect on classifier I stays. These reduced runs: flat / irregular 0.662 / 0.657 (21),
    // 0.694 / 0.686 (22), 0.822 / 0.698 (23); mean manual 0.851, flat 0.726, irregular 0.680
    // (before the renderer's alternating split of 2026-12-25: 0.855, 0.731, 0.697).
    let scores: Vec<(f64, f64, f64)> = [21, 22, 23].into_iter().map(|seed| accuracies(&reduced_run(seed, &["I"]), "I")).collect();
    let mean = |pick: fn(&(f64, f64, f64)) -> f64| scores.iter().map(pick).sum::<f64>() / scores.len() as f64;
    let (manual, flat, irregular) = (mean(|s| s.0), mean(|s| s.1), mean(|s| s.2));
    eprintln!("classifier I, mean over seeds 21-23: manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
    assert!(manual > flat && flat > irregular, "I over seeds 21-23: manual {manual:.3}, robotic flat {flat:.3}, robotic irregular {irregular:.3}");
    // The study's baseline (15 mm, forest, no filtering): about 0.85 on manual flat
    // validation, about 0.75 on robotic irregular. "Near" here: within 7 and 8 points, on the
    // mean over the three seeds, since one robotic panel's score moves by 5 points from seed
    // to seed (standard deviation over seeds 21-52 of the reduced sweep: 4.6 points).
    assert!((manual - 0.85).abs() <= 0.07, "manual validation {manual:.3} over seeds 21-23, the study about 0.85");
    assert!((irregular - 0.75).abs() <= 0.08, "robotic irregular {irregular:.3} over seeds 21-23, the study about 0.75");
}
