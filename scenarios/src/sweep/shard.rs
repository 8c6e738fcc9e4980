//! Cluster execution through an existing scheduler: `plan` writes the plan with a shard
//! count into a directory that every node sees (a shared file system), each scheduler task
//! runs one shard (`run`), and `collect` gathers the results once they are done.
//!
//! Run `i` of the plan belongs to shard `i % shards`, so every shard gets a mix of the
//! parameter space and shards take about the same time. A shard skips its finished runs and
//! reruns interrupted ones, so a preempted or requeued task resumes where it stopped. The
//! shard index comes from `--shard`, else `SLURM_ARRAY_TASK_ID` (a Slurm array job,
//! `sbatch --array=0-<shards-1>`), else `JOB_COMPLETION_INDEX` (a Kubernetes Indexed Job);
//! it must lie in `0..shards`.

use std::path::Path;

use super::files::create_dir_all;
use super::local::{ExecOptions, ExecSummary, execute};
use super::lock::{Mode, try_lock};
use super::plan::{LOCK_FILE, Plan};
use super::results::{CollectSummary, collect};
use super::{ScenarioRunner, SweepError, SweepSpec};

/// The environment variables a shard index is read from, in order.
pub const SHARD_INDEX_VARS: [&str; 2] = ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"];

/// The directory of the per-shard lock files in a results directory.
const LOCKS_DIR: &str = "locks";

/// Plans `spec` into `dir` split into `shards` shards, every run's scenario checked by
/// `runner` first. Reusing a directory that holds the same sweep keeps its finished runs
/// and changes only the split.
pub fn plan(spec: &SweepSpec, dir: &Path, shards: usize, runner: &dyn ScenarioRunner) -> Result<Plan, SweepError> {
    let plan = Plan::new(spec, shards)?;
    plan.check_runs(runner)?;
    plan.check_dir(dir)?;
    create_dir_all(dir)?;
    let _lock = try_lock(&dir.join(LOCK_FILE), Mode::Exclusive)?;
    plan.write(dir)?;
    Ok(plan)
}

/// The shard index: `cli` if given, else the first of [`SHARD_INDEX_VARS`] that `var`
/// returns (`var` reads the environment; tests pass their own).
pub fn shard_index(
    cli: Option<usize>,
    var: impl Fn(&str) -> Option<String>,
) -> Result<usize, SweepError> {
    if let Some(index) = cli {
        return Ok(index);
    }
    for name in SHARD_INDEX_VARS {
        if let Some(value) = var(name) {
            return value.trim().parse().map_err(|_| SweepError::BadShardIndex {
                var: name.to_owned(),
                value,
            });
        }
    }
    Err(SweepError::NoShardIndex)
}

/// Executes shard `index` of the sweep planned in `dir`.
pub fn run_shard(
    dir: &Path,
    index: usize,
    runner: &dyn ScenarioRunner,
    options: &ExecOptions,
) -> Result<ExecSummary, SweepError> {
    let plan = Plan::load(dir)?;
    let runs = plan.shard(dir, index)?;
    let _dir_lock = try_lock(&dir.join(LOCK_FILE), Mode::Shared)?;
    create_dir_all(&dir.join(LOCKS_DIR))?;
    let _shard_lock = try_lock(
        &dir.join(LOCKS_DIR).join(format!("shard-{index}.lock")),
        Mode::Exclusive,
    )?;
    execute(dir, &plan, &runs, runner, options)
}

/// Collects the results of the sweep in `dir` (finished or not) into `dir/results`.
pub fn collect_dir(dir: &Path) -> Result<CollectSummary, SweepError> {
    let plan = Plan::load(dir)?;
    collect(dir, &plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            pairs
                .iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| (*v).to_owned())
        }
    }

    #[test]
    fn shard_index_prefers_the_flag_then_slurm_then_kubernetes() {
        let both = [("SLURM_ARRAY_TASK_ID", "2"), ("JOB_COMPLETION_INDEX", "5")];
        assert_eq!(shard_index(Some(7), env(&both)).expect("flag"), 7);
        assert_eq!(shard_index(None, env(&both)).expect("slurm"), 2);
        assert_eq!(
            shard_index(None, env(&[("JOB_COMPLETION_INDEX", "5")])).expect("k8s"),
            5
        );
        assert!(matches!(
            shard_index(None, env(&[])),
            Err(SweepError::NoShardIndex)
        ));
        let err =
            shard_index(None, env(&[("SLURM_ARRAY_TASK_ID", "x1")])).expect_err("not a number");
        assert_eq!(
            err.to_string(),
            "environment variable SLURM_ARRAY_TASK_ID=\"x1\" is not a shard index (a non-negative integer)"
        );
    }
}
