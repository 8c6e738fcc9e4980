//! Workspace-level scenario tests (in `tests/tests/`): the shipped scenarios, reduced in size
//! so that CI runs them in minutes, with the outcomes the issues ask for asserted.
//!
//! This library holds what the tests share: loading a shipped scenario with some keys
//! changed, and running it into a temporary directory.

use std::path::{Path, PathBuf};

use scenarios::overrides::Override;
use scenarios::report::Report;
use scenarios::scenario::Scenario;

/// The directory of the shipped scenario files.
pub fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// Loads `scenarios/<name>.toml` with the dotted keys of `edits` set to new values, as
/// `spraycell run --set` sets them (tables on the way are created, an existing key keeps its
/// type), validated as any scenario.
pub fn load(name: &str, edits: &[(&str, toml::Value)]) -> Scenario {
    let path = scenario_dir().join(format!("{name}.toml"));
    let overrides: Vec<Override> =
        edits.iter().map(|(key, value)| Override::new(key, value.clone()).unwrap_or_else(|e| panic!("{e}"))).collect();
    Scenario::load(Some(&path), &overrides).unwrap_or_else(|e| panic!("{e}"))
}

/// The reductions every CI scenario test uses: fewer frames per pose (the noise of 5
/// averaged frames instead of 30) and a cheaper classifier search.
pub fn ci_size() -> Vec<(&'static str, toml::Value)> {
    vec![
        ("scan.frames", toml::Value::Integer(5)),
        ("classifiers.search_iterations", toml::Value::Integer(1)),
        ("classifiers.max_training_samples", toml::Value::Integer(20_000)),
    ]
}

/// The quickstart's loop at its smallest: [`ci_size`], a 0.30 m × 0.25 m panel, 6 manual
/// samples, and only the production `steps` given (a prefix of I, II, III, IV).
pub fn small_panel(steps: &[&str]) -> Vec<(&'static str, toml::Value)> {
    let mut edits = ci_size();
    edits.push(panel(0.3, 0.25));
    edits.push(("classifiers.manual_samples", toml::Value::Integer(6)));
    edits.push(("strategy.steps", toml::Value::Array(steps.iter().map(|&s| s.into()).collect())));
    edits
}

/// A panel of `x` by `y` metres.
pub fn panel(x: f64, y: f64) -> (&'static str, toml::Value) {
    ("mould.size_m", toml::Value::Array(vec![toml::Value::Float(x), toml::Value::Float(y)]))
}

/// Runs `scenario` into a fresh temporary directory (outputs off) and returns its report.
pub fn run(scenario: &Scenario) -> Report {
    run_recorded(scenario, None)
}

/// [`run`], logging a Rerun recording into `rerun` if given.
pub fn run_recorded(scenario: &Scenario, rerun: Option<&Path>) -> Report {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let mut scenario = scenario.clone();
    scenario.outputs.maps = false;
    scenario.outputs.clouds = false;
    scenarios::runner::run_to_dir(&scenario, dir.path(), false, rerun).unwrap_or_else(|e| panic!("{e:#}"))
}
