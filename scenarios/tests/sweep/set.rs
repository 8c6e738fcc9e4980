//! A sweep's `[set]` keys with the closed loop's own check: keys the base scenario leaves to
//! their defaults reach every run, and a key or value the scenario refuses fails the sweep
//! when it is planned, naming the run, with nothing written.

use std::path::Path;

use scenarios::runner::ClosedLoop;
use scenarios::scenario::Scenario;
use scenarios::sweep::{ExecOptions, Plan, SweepSpec, run_local};

/// A sweep of the shipped quickstart over one seed, with `set` as its `[set]` table and
/// `grid` as its `[grid]` table.
fn sweep_with(dir: &Path, set: &str, grid: &str) -> SweepSpec {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("quickstart.toml");
    let text = format!(
        "base = {:?}\nseeds = [1]\nmetrics = ['thickness.I.iterations']\n[set]\n{set}\n[grid]\n{grid}\n",
        base.display().to_string()
    );
    let path = dir.join("s.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    SweepSpec::from_file(&path).expect("a valid sweep file")
}

/// The scenario of every run of `plan`, as the closed loop reads it.
fn run_scenarios(plan: &Plan, spec: &SweepSpec) -> Vec<Scenario> {
    plan.runs
        .iter()
        .map(|run| {
            let table = run.scenario(&plan.base, &spec.base).expect("the run's scenario");
            Scenario::from_table(&table, "run", plan.scenario_dir()).expect("valid")
        })
        .collect()
}

/// [`sweep_with`] over two nozzle speeds.
fn sweep(dir: &Path, set: &str) -> SweepSpec {
    sweep_with(dir, set, "process.spray.speed_m_per_s = [0.3, 0.4]")
}

#[test]
fn set_keys_absent_from_the_base_reach_every_run() {
    let dir = tempfile::tempdir().expect("temp dir");
    // The quickstart names `scan.frames` but no `strategy.steps` and no `scan.overlap`.
    let spec = sweep(dir.path(), "scan.frames = 5\nscan.overlap = 0.3\nstrategy.steps = ['I', 'II']");
    let plan = Plan::new(&spec, 1).expect("plans");
    plan.check_runs(&ClosedLoop).expect("the closed loop accepts every run");
    assert_eq!(plan.runs.len(), 2);
    for scenario in run_scenarios(&plan, &spec) {
        assert_eq!(scenario.scan.frames, 5);
        assert_eq!(scenario.scan.overlap, 0.3);
        assert_eq!(scenario.strategy.steps, ["I", "II"]);
    }
}

#[test]
fn an_axis_may_vary_a_key_that_only_set_gives_the_base() {
    let dir = tempfile::tempdir().expect("temp dir");
    let spec = sweep_with(dir.path(), "material.gfrc.rebound_normal = 0.1", "material.gfrc.rebound_normal = [0.05, 0.2]");
    let plan = Plan::new(&spec, 1).expect("plans");
    plan.check_runs(&ClosedLoop).expect("valid runs");
    let rebounds: Vec<f64> = run_scenarios(&plan, &spec).iter().map(|s| s.material.gfrc.rebound_normal).collect();
    assert_eq!(rebounds, [0.05, 0.2]);
    // Without `[set]` the axis names a key the base lacks: refused when planned.
    let spec = sweep_with(dir.path(), "", "material.gfrc.rebound_normal = [0.05, 0.2]");
    let err = Plan::new(&spec, 1).expect_err("no such key in the base").to_string();
    assert!(err.contains("has no key `material`"), "{err}");
}

#[test]
fn set_keys_the_scenario_refuses_fail_the_sweep_before_anything_is_written() {
    for (set, expected) in [
        ("scan.framez = 5", "unknown field `framez`"),
        ("scan.frames = 0", "`scan.frames`"),
        ("scan.frames = 'many'", "value \"many\" is a string, but the scenario has an integer there"),
    ] {
        let dir = tempfile::tempdir().expect("temp dir");
        let out = dir.path().join("out");
        let err = match Plan::new(&sweep(dir.path(), set), 1) {
            Err(e) => e.to_string(),
            Ok(plan) => plan.check_runs(&ClosedLoop).expect_err(set).to_string(),
        };
        assert!(err.contains(expected), "{set}: {err}");
        let err = run_local(&sweep(dir.path(), set), &out, &ClosedLoop, &ExecOptions::default()).expect_err(set);
        assert!(err.to_string().contains(expected), "{set}: {err}");
        assert!(!out.exists(), "{set}: nothing is written");
    }
}
