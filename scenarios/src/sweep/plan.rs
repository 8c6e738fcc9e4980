//! The plan of a sweep and the layout of its results directory.
//!
//! ```text
//! DIR/sweep.json          the plan: sweep id, axes, metrics, shards, every run (id, point,
//!                         seed, parameters); written first, and checked on every later use
//! DIR/base.toml           the base scenario as it was when planned, `[set]` keys set
//! DIR/runs/<id>/          one finished run: run.json (status, error, wall time), report.json
//!                         (when it succeeded), scenario.toml (the scenario it ran), and
//!                         whatever the runner wrote
//! DIR/runs/.tmp-<id>-<pid>/  a run in progress; renamed to runs/<id> when it ends, removed
//!                         and rerun when a sweep resumes after an interruption
//! DIR/results/            the collected tables and plots
//! ```
//!
//! The plan is self-contained: `run` and `collect` need only `DIR` (plus the files the base
//! scenario refers to, at their original paths).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::axes::{RunSpec, expand};
use super::files::{create_dir_all, read_json, read_toml, write_bytes, write_json};
use super::hash::sweep_id;
use super::{KeyPath, Metric, RunId, ScenarioRunner, SweepError, SweepSpec};

/// The plan file in a results directory.
pub const PLAN_FILE: &str = "sweep.json";
/// The copy of the base scenario in a results directory.
pub const BASE_FILE: &str = "base.toml";
/// The directory of finished runs.
pub const RUNS_DIR: &str = "runs";
/// The directory of the collected results.
pub const RESULTS_DIR: &str = "results";
/// The lock file of a results directory.
pub(crate) const LOCK_FILE: &str = ".lock";

const FORMAT: &str = "spraycell-sweep-plan/1";

/// Everything needed to execute and collect a sweep, as stored in `DIR/sweep.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The file format tag.
    pub format: String,
    /// The sweep's identity ([`super::hash::sweep_id`]): base scenario and run set.
    pub sweep_id: String,
    /// The sweep's name.
    pub name: String,
    /// The sweep file it was planned from.
    pub sweep_file: PathBuf,
    /// The base scenario file, as an absolute path.
    pub base_scenario: PathBuf,
    /// The grid axes.
    pub grid_axes: Vec<KeyPath>,
    /// The random axes.
    pub random_axes: Vec<KeyPath>,
    /// The metrics read from every report.
    pub metrics: Vec<Metric>,
    /// The metrics plotted against each axis.
    pub plots: Vec<Metric>,
    /// How many shards the runs are split into (run `i` belongs to shard `i % shards`).
    pub shards: usize,
    /// The number of parameter combinations.
    pub points: usize,
    /// Random points dropped as duplicates of earlier ones.
    pub duplicates_dropped: usize,
    /// Every run.
    pub runs: Vec<RunSpec>,
    /// The base scenario with the sweep's `[set]` keys (stored beside the plan in
    /// `base.toml`).
    #[serde(skip)]
    pub base: toml::Table,
}

impl Plan {
    /// Plans `spec`: reads its base scenario, sets its `[set]` keys, expands and checks
    /// every axis, splits the runs into `shards` shards.
    pub fn new(spec: &SweepSpec, shards: usize) -> Result<Self, SweepError> {
        check_shards(shards)?;
        let mut base = read_toml(&spec.base)?;
        for (key, value) in &spec.set {
            key.insert(&mut base, value.clone()).map_err(|reason| {
                SweepError::spec(&spec.path, format!("`[set]` key `{key}` in the base scenario {}: {reason}", spec.base.display()))
            })?;
        }
        let expansion = expand(spec, &base)?;
        let base_scenario =
            std::fs::canonicalize(&spec.base).map_err(|e| SweepError::read(&spec.base, e))?;
        let ids: Vec<RunId> = expansion.runs.iter().map(|r| r.id.clone()).collect();
        Ok(Self {
            format: FORMAT.to_owned(),
            sweep_id: sweep_id(&base, &ids),
            name: spec.name.clone(),
            sweep_file: std::path::absolute(&spec.path).unwrap_or_else(|_| spec.path.clone()),
            base_scenario,
            grid_axes: spec.grid.iter().map(|a| a.key.clone()).collect(),
            random_axes: spec
                .random
                .iter()
                .flat_map(|r| r.axes.iter().map(|a| a.key.clone()))
                .collect(),
            metrics: spec.metrics.clone(),
            plots: spec.plots.clone(),
            shards,
            points: expansion.points,
            duplicates_dropped: expansion.duplicates_dropped,
            runs: expansion.runs,
            base,
        })
    }

    /// Every axis: grid axes, then random axes.
    pub fn axes(&self) -> impl Iterator<Item = &KeyPath> {
        self.grid_axes.iter().chain(&self.random_axes)
    }

    /// Checks that the plan may be written into `dir`: a directory that does not exist yet,
    /// an empty one, or one that holds this same sweep. One that holds another sweep, or is
    /// not empty and holds no sweep, is refused, and nothing in it is touched.
    pub fn check_dir(&self, dir: &Path) -> Result<(), SweepError> {
        let plan_path = dir.join(PLAN_FILE);
        if plan_path.exists() {
            let existing = read_json::<StoredId>(&plan_path)?;
            if existing.sweep_id != self.sweep_id {
                return Err(SweepError::OtherSweep {
                    dir: dir.to_owned(),
                    found: existing.sweep_id,
                    expected: self.sweep_id.clone(),
                });
            }
        } else if dir.exists() {
            let entries = std::fs::read_dir(dir).map_err(|e| SweepError::read(dir, e))?;
            for entry in entries {
                let entry = entry.map_err(|e| SweepError::read(dir, e))?;
                if entry.file_name() != LOCK_FILE {
                    return Err(SweepError::NotASweepDir {
                        dir: dir.to_owned(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Writes the plan into `dir`, creating it, after [`Plan::check_dir`]. A directory that
    /// already holds this sweep keeps its finished runs; its plan is rewritten, so shards,
    /// metrics and plots may change.
    pub fn write(&self, dir: &Path) -> Result<(), SweepError> {
        self.check_dir(dir)?;
        create_dir_all(&dir.join(RUNS_DIR))?;
        let base_text = toml::to_string(&self.base)
            .map_err(|e| SweepError::write(dir.join(BASE_FILE), std::io::Error::other(e)))?;
        write_bytes(&dir.join(BASE_FILE), base_text.as_bytes())?;
        write_json(&dir.join(PLAN_FILE), self)
    }

    /// Loads the plan of `dir` and checks it: every run id must match its parameters and
    /// the sweep id its base scenario and runs, so an edited plan is refused.
    pub fn load(dir: &Path) -> Result<Self, SweepError> {
        let plan_path = dir.join(PLAN_FILE);
        if !plan_path.exists() {
            return Err(SweepError::NoPlan {
                dir: dir.to_owned(),
            });
        }
        let mut plan: Self = read_json(&plan_path)?;
        let corrupt = |message: String| SweepError::Json {
            path: plan_path.clone(),
            message,
        };
        if plan.format != FORMAT {
            return Err(corrupt(format!(
                "format {:?}, this build reads {FORMAT:?}",
                plan.format
            )));
        }
        check_shards(plan.shards)?;
        plan.base = read_toml(&dir.join(BASE_FILE))?;
        for run in &plan.runs {
            let id = RunId::of(&run.params, run.seed);
            if id != run.id {
                return Err(corrupt(format!(
                    "run {} does not match its parameters (their id is {id}): the plan was edited",
                    run.id
                )));
            }
        }
        let ids: Vec<RunId> = plan.runs.iter().map(|r| r.id.clone()).collect();
        if sweep_id(&plan.base, &ids) != plan.sweep_id {
            return Err(corrupt(
                "the sweep id does not match base.toml and the runs: the plan or base.toml was edited".to_owned(),
            ));
        }
        Ok(plan)
    }

    /// The runs of shard `index`.
    pub fn shard(&self, dir: &Path, index: usize) -> Result<Vec<&RunSpec>, SweepError> {
        if index >= self.shards {
            return Err(SweepError::ShardOutOfRange {
                dir: dir.to_owned(),
                index,
                shards: self.shards,
            });
        }
        Ok(self
            .runs
            .iter()
            .enumerate()
            .filter(|(i, _)| i % self.shards == index)
            .map(|(_, r)| r)
            .collect())
    }

    /// Checks every run's scenario with `runner` ([`ScenarioRunner::check`]); the first
    /// one refused is the error. Runs of one parameter combination differ only in the seed,
    /// which the scenario does not carry, so each combination is checked once. A sweep
    /// checks its runs before it writes its plan.
    pub fn check_runs(&self, runner: &dyn ScenarioRunner) -> Result<(), SweepError> {
        let mut checked = std::collections::HashSet::new();
        for run in self.runs.iter().filter(|run| checked.insert(run.point)) {
            let scenario = run.scenario(&self.base, &self.base_scenario)?;
            runner.check(&scenario, self.scenario_dir()).map_err(|e| SweepError::InvalidRun {
                scenario: self.base_scenario.clone(),
                run: run.id.to_string(),
                params: if run.params.is_empty() {
                    "no axis values".to_owned()
                } else {
                    run.params.iter().map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
                },
                message: format!("{e:#}"),
            })?;
        }
        Ok(())
    }

    /// The directory of the base scenario (relative paths in it are relative to this).
    pub fn scenario_dir(&self) -> &Path {
        self.base_scenario.parent().unwrap_or(Path::new("/"))
    }
}

/// Only the id, to compare a directory's sweep without trusting the rest of its plan.
#[derive(Deserialize)]
struct StoredId {
    sweep_id: String,
}

fn check_shards(shards: usize) -> Result<(), SweepError> {
    if shards == 0 {
        return Err(SweepError::BadOption {
            name: "shard count".to_owned(),
            value: "0".to_owned(),
            reason: "a sweep needs at least one shard".to_owned(),
        });
    }
    Ok(())
}
