//! The same scenario and seed give the same report, whatever the thread count.

use spraycell_tests::{ci_size, load, panel, run};

/// The report without what is measured rather than simulated (wall times).
fn deterministic_part(report: &scenarios::report::Report) -> serde_json::Value {
    let mut value = serde_json::to_value(report).expect("serialisable");
    let timing = value.get_mut("timing").and_then(|t| t.as_object_mut()).expect("timing");
    timing.remove("commissioning_wall_s");
    timing.remove("total_wall_s");
    for step in timing.get_mut("steps").and_then(|s| s.as_object_mut()).expect("steps").values_mut() {
        step.as_object_mut().expect("a step record").retain(|key, _| !key.ends_with("_wall_s"));
    }
    value
}

#[test]
fn same_seed_same_report_with_one_or_two_threads() {
    let mut edits = ci_size();
    edits.push(panel(0.3, 0.25));
    edits.push(("classifiers.manual_samples", toml::Value::Integer(6)));
    edits.push(("strategy.steps", toml::Value::Array(vec!["I".into(), "II".into()])));
    let scenario = load("quickstart", &edits);
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().expect("a thread pool");
    let one = pool(1).install(|| run(&scenario));
    let two = pool(2).install(|| run(&scenario));
    assert!(!one.decisions.is_empty());
    assert_eq!(deterministic_part(&one), deterministic_part(&two));
}
