//! The sweep files shipped in `scenarios/sweeps/`: each plans against its base scenario, and
//! the closed loop accepts every run's scenario (the base with the `[set]` keys and the run's
//! values), so a shipped sweep never fails for a key or value the scenario refuses.

use std::path::Path;

use scenarios::runner::ClosedLoop;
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
        plan.check_runs(&ClosedLoop).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        names.push(spec.name);
    }
    names.sort();
    assert_eq!(names, ["speed_standoff", "transfer_reduced", "transfer_seeds", "wet_views"]);
}

/// The sweep file example of `scenarios/README.md` ("Sweep files") plans against its base
/// scenario, and the closed loop accepts each of its runs: the documentation's keys exist.
#[test]
fn the_readme_sweep_example_plans_and_each_run_is_a_valid_scenario() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(crate_dir.join("README.md")).expect("scenarios/README.md");
    let section = &readme[readme.find("### Sweep files").expect("the section")..];
    let start = section.find("```toml\n").expect("a TOML block") + "```toml\n".len();
    let example = &section[start..start + section[start..].find("```").expect("its end")];
    // The example lives in `scenarios/sweeps/`; its base is relative to that directory.
    let dir = tempfile::tempdir().expect("temp dir");
    let base = crate_dir.join("sweeps").join("../thickness_convergence_irregular.toml");
    let text = example.replace(r#""../thickness_convergence_irregular.toml""#, &format!("{:?}", base.display().to_string()));
    assert_ne!(text, example, "the example's base is thickness_convergence_irregular.toml");
    let path = dir.path().join("speed_standoff.toml");
    std::fs::write(&path, text).expect("write");
    let spec = SweepSpec::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let plan = Plan::new(&spec, 1).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(plan.runs.len(), 4 * 3 * 8 * 5, "4 speeds × 3 stand-offs × 8 draws × 5 seeds");
    plan.check_runs(&ClosedLoop).unwrap_or_else(|e| panic!("{e}"));
}
