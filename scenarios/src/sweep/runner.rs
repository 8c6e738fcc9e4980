//! The one interface between the sweep engine and the closed loop.

use std::path::Path;

/// What one run of a sweep gets.
#[derive(Debug, Clone, Copy)]
pub struct RunContext<'a> {
    /// The base scenario's TOML document with this run's axis values substituted.
    pub scenario: &'a toml::Table,
    /// The directory of the base scenario file: relative paths in `scenario` (meshes, URDF,
    /// calibration files) are relative to it. On a cluster it must be on the shared file
    /// system at the same path.
    pub scenario_dir: &'a Path,
    /// The run's seed: the runner seeds every random process of the run from it.
    pub seed: u64,
    /// An empty directory the run may write into (recordings, maps, logs). It is a
    /// temporary directory that is renamed into place when the run ends, so outputs must
    /// not store its absolute path.
    pub out_dir: &'a Path,
}

/// Runs one scenario of a sweep and returns its report.
///
/// The sweep engine calls `run` from several threads at once (one per concurrent run), each
/// call inside its own rayon thread pool of `max(1, cores / jobs)` threads: rayon work in
/// the runner is bounded by that, and the runner must not start threads of its own beyond
/// it. The engine writes the returned report to `out_dir/report.json` (replacing a file
/// the runner wrote there) and reads the sweep's metrics from it. An error, or a panic,
/// becomes that run's row in the results table, with the error's message; the sweep goes
/// on. The result must depend only on the scenario and the seed (not on the thread count),
/// so that a resumed sweep is the same as an uninterrupted one.
pub trait ScenarioRunner: Sync {
    /// Runs the scenario of `run` and returns the report as JSON.
    fn run(&self, run: &RunContext<'_>) -> anyhow::Result<serde_json::Value>;

    /// Checks a run's scenario as `run` would read it, before any run starts
    /// ([`super::Plan::check_runs`]): a key the scenario does not know or a value out of
    /// its range then fails the sweep at planning, naming the run, instead of failing every
    /// run. The default accepts every scenario.
    fn check(&self, scenario: &toml::Table, scenario_dir: &Path) -> anyhow::Result<()> {
        let _ = (scenario, scenario_dir);
        Ok(())
    }
}
