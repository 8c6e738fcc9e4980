//! The same scenario and seed give the same report, whatever the thread count.

use spraycell_tests::{load, run, small_panel};

/// The report without what is measured rather than simulated (wall times).
fn deterministic_part(report: &scenarios::report::Report) -> serde_json::Value {
    let mut value = serde_json::to_value(report).expect("serialisable");
    without_wall_times(value.get_mut("timing").expect("timing"));
    value
}

/// Removes every `*_wall_s` key from `value` and the objects inside it.
fn without_wall_times(value: &mut serde_json::Value) {
    if let Some(object) = value.as_object_mut() {
        object.retain(|key, _| !key.ends_with("_wall_s"));
        object.values_mut().for_each(without_wall_times);
    }
}

#[test]
fn same_seed_same_report_with_one_or_two_threads() {
    let edits = small_panel(&["I", "II"]);
    let scenario = load("quickstart", &edits);
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().expect("a thread pool");
    let one = pool(1).install(|| run(&scenario));
    let two = pool(2).install(|| run(&scenario));
    assert!(!one.decisions.is_empty());
    assert_eq!(deterministic_part(&one), deterministic_part(&two));
}

/// The run's report without what depends on where the classifiers came from: the
/// commissioning's list of them and its manual validation, the keys set to load them, and
/// the timings.
fn without_classifier_source(report: &scenarios::report::Report) -> serde_json::Value {
    let mut value = deterministic_part(report);
    value.as_object_mut().expect("object").remove("timing");
    value.as_object_mut().expect("object").remove("overrides");
    let commissioning = value["commissioning"].as_object_mut().expect("commissioning");
    commissioning.remove("classifiers");
    commissioning.remove("manual_validation");
    let classification = value["classification"].as_object_mut().expect("classification");
    for sets in classification.values_mut() {
        sets.as_object_mut().expect("sample sets").remove("manual_flat_validation");
    }
    // A classifier trained for a step the run does not check has no other set.
    classification.retain(|_, sets| sets.as_object().is_some_and(|s| !s.is_empty()));
    value
}

#[test]
fn the_classifiers_a_run_writes_reproduce_its_checks_when_another_run_loads_them() {
    let edits = small_panel(&["I", "II"]);
    let scenario = load("quickstart", &edits);
    let dir = tempfile::tempdir().expect("a temporary directory");
    let trained = scenarios::runner::run_to_dir(&scenario, dir.path(), false, None).unwrap_or_else(|e| panic!("{e:#}"));
    let files: Vec<(String, String)> = trained.commissioning.classifiers.iter().map(|c| (c.step.clone(), c.file.clone().expect("a model file written"))).collect();
    assert_eq!(files.iter().map(|(s, _)| s.as_str()).collect::<Vec<_>>(), ["I", "II", "IV"]);

    // Steps I and II are checked: their two files, and no manual sample made.
    let keys: Vec<String> = files[..2].iter().map(|(step, _)| format!("classifiers.models.{step}")).collect();
    let mut loading_edits: Vec<(&str, toml::Value)> = edits.clone();
    for (key, (_, file)) in keys.iter().zip(&files) {
        loading_edits.push((key, toml::Value::String(dir.path().join(file).display().to_string())));
    }
    let loading = load("quickstart", &loading_edits);
    let loaded = run(&loading);
    assert!(loaded.commissioning.classifiers.iter().all(|c| c.source == scenarios::report::ClassifierOrigin::Loaded), "{:?}", loaded.commissioning.classifiers);
    assert!(loaded.commissioning.manual_validation.is_empty());
    assert!(loaded.classification["I"].contains_key("robotic_flat") && loaded.classification["II"].contains_key("robotic_flat"));
    let (a, b) = (without_classifier_source(&trained), without_classifier_source(&loaded));
    let differing: Vec<&String> = a.as_object().expect("object").iter().filter(|(k, v)| b.get(k.as_str()) != Some(v)).map(|(k, _)| k).collect();
    assert!(differing.is_empty(), "the reports differ in {differing:?}");

    // Step II's model given as step I's is refused when the scenario is read.
    let swapped = scenarios::overrides::Override::new("classifiers.models.I", toml::Value::String(dir.path().join(&files[1].1).display().to_string())).expect("an override");
    let path = spraycell_tests::scenario_dir().join("quickstart.toml");
    let err = scenarios::scenario::Scenario::load(Some(&path), &[swapped]).expect_err("a step II model for step I").to_string();
    assert!(err.contains("`classifiers.models.I`") && err.contains("is for step II, not step I"), "{err}");
}
