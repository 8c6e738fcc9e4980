//! The same scenario and seed give the same report, whatever the thread count.

use spraycell_tests::{ci_size, load, panel, run};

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
