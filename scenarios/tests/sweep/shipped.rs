//! The sweep files shipped in `scenarios/sweeps/`: each plans against its base scenario, and
//! every run's scenario (the base with the run's values) is a valid scenario, so a shipped
//! sweep never fails on its first run for a key or value the scenario refuses.

use std::path::Path;

use scenarios::scenario::Scenario;
use scenarios::sweep::{Plan, SweepSpec};

#[test]
fn every_shipped_sweep_plans_and_each_run_is_a_valid_scenario() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("scenarios/sweeps/") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let spec = SweepSpec::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let plan = Plan::new(&spec, 1).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(!plan.runs.is_empty(), "{} plans no run", path.display());
        assert!(!plan.metrics.is_empty(), "{} reads no metric", path.display());
        let base_dir = spec.base.parent().expect("the base's directory");
        for run in &plan.runs {
            let table = run.scenario(&plan.base, &spec.base).unwrap_or_else(|e| panic!("{e}"));
            let origin = format!("{} run {}", path.display(), run.id);
            Scenario::from_table(&table, &origin, base_dir).unwrap_or_else(|e| panic!("{e}"));
        }
        names.push(spec.name);
    }
    names.sort();
    assert_eq!(names, ["speed_standoff", "transfer_seeds", "wet_views"]);
}
