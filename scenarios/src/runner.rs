//! Running one scenario into a directory: the job behind `spraycell run` and behind every
//! run of a sweep.

use std::path::Path;

use anyhow::{Context, Result};

use crate::production::{self, RunOptions};
use crate::recording::Recording;
use crate::report::Report;
use crate::scenario::Scenario;
use crate::sweep::{RunContext, ScenarioRunner};

/// Runs `scenario` with its outputs in `out_dir` (created if missing): maps, clouds, the
/// design exports and `report.json` (written atomically, last); with `rerun`, a Rerun
/// recording. A `report.json` already in `out_dir` is removed first, so that a run that fails
/// leaves no report, not an earlier run's that would read as its own.
pub fn run_to_dir(scenario: &Scenario, out_dir: &Path, progress: bool, rerun: Option<&Path>) -> Result<Report> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating the output directory {}", out_dir.display()))?;
    let path = out_dir.join("report.json");
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing the earlier run's {}", path.display()));
        }
        _ => {}
    }
    let recording = rerun.map(Recording::create).transpose()?;
    let report = production::run(scenario, out_dir, &RunOptions { progress, recording: recording.as_ref() })?;
    if let Some(recording) = recording {
        recording.finish()?;
    }
    let json = serde_json::to_vec_pretty(&report).context("serialising the report")?;
    gfs::io::write_atomic(&path, |w| std::io::Write::write_all(w, &json))?;
    Ok(report)
}

/// The closed loop as a sweep runner: every run gets the sweep's values substituted into the
/// base scenario and the run's seed.
pub struct ClosedLoop;

impl ScenarioRunner for ClosedLoop {
    fn run(&self, run: &RunContext<'_>) -> Result<serde_json::Value> {
        let mut scenario = Scenario::from_table(run.scenario, "<sweep run>", run.scenario_dir)?;
        scenario.scenario.seed = run.seed;
        let report = run_to_dir(&scenario, run.out_dir, false, None)?;
        serde_json::to_value(&report).context("serialising the report")
    }

    fn check(&self, scenario: &toml::Table, scenario_dir: &Path) -> Result<()> {
        Scenario::from_table(scenario, "with the sweep's `[set]` and axis values", scenario_dir)?;
        Ok(())
    }
}
