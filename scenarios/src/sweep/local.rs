//! Executing runs on this machine: `jobs` runs at a time, each inside its own rayon thread
//! pool of `max(1, cores / workers)` threads (`workers = min(jobs, runs left)`), so that a
//! sweep uses every core without oversubscribing them; one progress bar for the sweep.
//!
//! Each run executes in `runs/.tmp-<id>-<pid>/`, which is renamed to `runs/<id>/` when the
//! run has ended and its record is written. A killed sweep therefore leaves only temporary
//! directories behind, which the next execution removes before it reruns those runs; runs
//! that had finished are skipped, never recomputed or touched. Failed runs are finished
//! too (their error is data); [`ExecOptions::retry_failed`] reruns them, replacing their
//! directory only when the new attempt has ended.

use std::collections::HashSet;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use indicatif::{ProgressBar, ProgressStyle};

use super::files::{create_dir_all, write_bytes, write_json};
use super::lock::{Mode, try_lock};
use super::plan::{LOCK_FILE, Plan, RUNS_DIR};
use super::record::{
    RECORD_FILE, REPORT_FILE, RunRecord, RunStatus, SCENARIO_FILE, finished, run_dir,
};
use super::results::{CollectSummary, collect};
use super::{RunContext, RunSpec, ScenarioRunner, SweepError, SweepSpec};

/// How to execute runs.
#[derive(Clone, Debug)]
pub struct ExecOptions {
    /// How many runs execute at once; `None`: [`available_cores`].
    pub jobs: Option<usize>,
    /// Whether to draw the sweep's progress bar on stderr (hidden anyway when stderr is
    /// not a terminal).
    pub progress: bool,
    /// Whether to rerun runs that finished with an error.
    pub retry_failed: bool,
}

impl Default for ExecOptions {
    fn default() -> Self {
        Self {
            jobs: None,
            progress: true,
            retry_failed: false,
        }
    }
}

/// What an execution did.
#[derive(Clone, Debug, PartialEq)]
pub struct ExecSummary {
    /// Runs asked for.
    pub runs: usize,
    /// Runs found finished and skipped.
    pub skipped: usize,
    /// Runs executed now.
    pub executed: usize,
    /// Runs executed now that failed.
    pub failed: usize,
    /// Runs executed at once (0 when every run had finished).
    pub workers: usize,
    /// Threads of each run's pool.
    pub threads_per_run: usize,
    /// Wall-clock time of the execution, in seconds.
    pub wall_time_s: f64,
}

/// What a local sweep did: the execution and the collected results.
#[derive(Clone, Debug)]
pub struct LocalSweep {
    /// The execution.
    pub exec: ExecSummary,
    /// The collected results.
    pub results: CollectSummary,
}

/// The cores this process may use: `SLURM_CPUS_PER_TASK` under Slurm (which, without task
/// affinity, does not restrict what the process sees), else the standard library's
/// `available_parallelism` (affinity masks and cgroup quotas, as in a Kubernetes pod).
pub fn available_cores() -> usize {
    if let Ok(value) = std::env::var("SLURM_CPUS_PER_TASK")
        && let Ok(cores) = value.trim().parse::<usize>()
        && cores > 0
    {
        return cores;
    }
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

/// Plans `spec` into `dir` (a new directory, or one that holds this same sweep), executes
/// every run not yet finished, and collects the results into `dir/results`.
pub fn run_local(
    spec: &SweepSpec,
    dir: &Path,
    runner: &dyn ScenarioRunner,
    options: &ExecOptions,
) -> Result<LocalSweep, SweepError> {
    jobs(options, available_cores())?;
    let plan = Plan::new(spec, 1)?;
    plan.check_runs(runner)?;
    plan.check_dir(dir)?;
    create_dir_all(dir)?;
    let _lock = try_lock(&dir.join(LOCK_FILE), Mode::Exclusive)?;
    plan.write(dir)?;
    let runs: Vec<&RunSpec> = plan.runs.iter().collect();
    let exec = execute(dir, &plan, &runs, runner, options)?;
    let results = collect(dir, &plan)?;
    Ok(LocalSweep { exec, results })
}

/// Executes those of `runs` (from `plan`, in `dir`) that have not finished. The caller
/// holds the locks that keep other processes off these runs.
pub fn execute(
    dir: &Path,
    plan: &Plan,
    runs: &[&RunSpec],
    runner: &dyn ScenarioRunner,
    options: &ExecOptions,
) -> Result<ExecSummary, SweepError> {
    let start = Instant::now();
    let cores = available_cores();
    let jobs = jobs(options, cores)?;
    let mut pending = Vec::new();
    for run in runs {
        match finished(dir, &run.id)? {
            None => pending.push(*run),
            Some(record) if options.retry_failed && record.status == RunStatus::Failed => {
                pending.push(*run)
            }
            Some(_) => {}
        }
    }
    remove_leftovers(dir, runs)?;

    let workers = jobs.min(pending.len());
    let threads_per_run = (cores / workers.max(1)).max(1);
    let progress = progress_bar(options.progress, runs.len(), runs.len() - pending.len());
    let next = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let first_error: Mutex<Option<SweepError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for worker in 0..workers {
            let (next, failed, stop, first_error, progress, pending) =
                (&next, &failed, &stop, &first_error, &progress, &pending);
            scope.spawn(move || {
                let pool = match rayon::ThreadPoolBuilder::new()
                    .num_threads(threads_per_run)
                    .thread_name(move |i| format!("sweep-{worker}-{i}"))
                    .build()
                {
                    Ok(pool) => pool,
                    Err(err) => {
                        stop.store(true, Ordering::SeqCst);
                        let err = SweepError::ThreadPool {
                            threads: threads_per_run,
                            message: err.to_string(),
                        };
                        first_error
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .get_or_insert(err);
                        return;
                    }
                };
                while !stop.load(Ordering::SeqCst) {
                    let index = next.fetch_add(1, Ordering::SeqCst);
                    let Some(run) = pending.get(index) else { break };
                    match execute_one(dir, plan, run, runner, &pool) {
                        Ok(record) => {
                            if record.status == RunStatus::Failed {
                                let n = failed.fetch_add(1, Ordering::SeqCst) + 1;
                                progress.set_message(format!("{n} failed"));
                                progress.suspend(|| {
                                    tracing::warn!(
                                        "run {} (seed {}) failed: {}",
                                        run.id,
                                        run.seed,
                                        record.error.as_deref().unwrap_or_default()
                                    );
                                });
                            }
                            progress.inc(1);
                        }
                        Err(err) => {
                            stop.store(true, Ordering::SeqCst);
                            first_error
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .get_or_insert(err);
                        }
                    }
                }
            });
        }
    });
    progress.finish();
    if let Some(err) = first_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(err);
    }
    Ok(ExecSummary {
        runs: runs.len(),
        skipped: runs.len() - pending.len(),
        executed: pending.len(),
        failed: failed.into_inner(),
        workers,
        threads_per_run,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// The number of concurrent runs: `options.jobs`, or `cores`; zero is refused.
fn jobs(options: &ExecOptions, cores: usize) -> Result<usize, SweepError> {
    match options.jobs.unwrap_or(cores) {
        0 => Err(SweepError::BadOption {
            name: "--jobs".to_owned(),
            value: "0".to_owned(),
            reason: "at least one run must execute at a time".to_owned(),
        }),
        jobs => Ok(jobs),
    }
}

/// Executes one run in a temporary directory and renames it into place.
fn execute_one(
    dir: &Path,
    plan: &Plan,
    run: &RunSpec,
    runner: &dyn ScenarioRunner,
    pool: &rayon::ThreadPool,
) -> Result<RunRecord, SweepError> {
    let runs_dir = dir.join(RUNS_DIR);
    let tmp = runs_dir.join(format!(".tmp-{}-{}", run.id, std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| SweepError::write(&tmp, e))?;
    }
    create_dir_all(&tmp)?;
    let scenario = run.scenario(&plan.base, &plan.base_scenario)?;
    let scenario_text = toml::to_string(&scenario)
        .map_err(|e| SweepError::write(tmp.join(SCENARIO_FILE), std::io::Error::other(e)))?;
    write_bytes(&tmp.join(SCENARIO_FILE), scenario_text.as_bytes())?;

    let context = RunContext {
        scenario: &scenario,
        scenario_dir: plan.scenario_dir(),
        seed: run.seed,
        out_dir: &tmp,
    };
    let start = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| pool.install(|| runner.run(&context))));
    let wall_time_s = start.elapsed().as_secs_f64();
    let (status, error) = match outcome {
        Ok(Ok(report)) => {
            write_json(&tmp.join(REPORT_FILE), &report)?;
            (RunStatus::Ok, None)
        }
        Ok(Err(err)) => (RunStatus::Failed, Some(format!("{err:#}"))),
        Err(panic) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a non-string panic payload".to_owned());
            (
                RunStatus::Failed,
                Some(format!("the runner panicked: {message}")),
            )
        }
    };
    let record = RunRecord {
        id: run.id.clone(),
        point: run.point,
        seed: run.seed,
        params: run.params.clone(),
        status,
        error,
        wall_time_s,
        threads: pool.current_num_threads(),
        finished_unix_s: SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
    };
    write_json(&tmp.join(RECORD_FILE), &record)?;

    let target = run_dir(dir, &run.id);
    if target.exists() {
        // Retrying a failed run: move the old attempt aside, then swap the new one in.
        let old = runs_dir.join(format!(".old-{}-{}", run.id, std::process::id()));
        std::fs::rename(&target, &old).map_err(|e| SweepError::write(&target, e))?;
        std::fs::rename(&tmp, &target).map_err(|e| SweepError::write(&target, e))?;
        std::fs::remove_dir_all(&old).map_err(|e| SweepError::write(&old, e))?;
    } else {
        std::fs::rename(&tmp, &target).map_err(|e| SweepError::write(&target, e))?;
    }
    Ok(record)
}

/// Removes the temporary directories of interrupted attempts at `runs` (`.tmp-<id>-*`) and
/// old attempts left by an interrupted retry (`.old-<id>-*`).
fn remove_leftovers(dir: &Path, runs: &[&RunSpec]) -> Result<(), SweepError> {
    let runs_dir = dir.join(RUNS_DIR);
    let ids: HashSet<&str> = runs.iter().map(|r| r.id.as_str()).collect();
    let entries = std::fs::read_dir(&runs_dir).map_err(|e| SweepError::read(&runs_dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| SweepError::read(&runs_dir, e))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let Some(rest) = name
            .strip_prefix(".tmp-")
            .or_else(|| name.strip_prefix(".old-"))
        else {
            continue;
        };
        if rest.split('-').next().is_some_and(|id| ids.contains(id)) {
            let path = entry.path();
            tracing::info!("removing {} left by an interrupted run", path.display());
            std::fs::remove_dir_all(&path).map_err(|e| SweepError::write(&path, e))?;
        }
    }
    Ok(())
}

fn progress_bar(visible: bool, total: usize, done: usize) -> ProgressBar {
    if !visible {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total as u64);
    if let Ok(style) = ProgressStyle::with_template(
        "{elapsed_precise} [{wide_bar}] {pos}/{len} runs {msg} (eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_position(done as u64);
    bar.set_message("0 failed");
    bar
}
