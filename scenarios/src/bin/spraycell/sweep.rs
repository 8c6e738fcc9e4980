//! `spraycell sweep ...`: parameter sweeps, locally or as shards of a cluster job.
//!
//! ```text
//! spraycell sweep SWEEP.toml --out DIR [--jobs N] [--retry-failed]   plan, run and collect here
//! spraycell sweep plan SWEEP.toml --out DIR --shards N              plan for a scheduler
//! spraycell sweep run DIR [--shard I] [--jobs N] [--retry-failed]   run one shard
//! spraycell sweep collect DIR                                       write the tables and plots
//! ```
//!
//! A sweep file named `plan`, `run` or `collect` must be written with a path (`./plan`).

use std::path::PathBuf;

use clap::{Args, Subcommand};
use scenarios::sweep::shard::{self, collect_dir, run_shard, shard_index};
use scenarios::sweep::{
    CollectSummary, ExecOptions, ExecSummary, Plan, RESULTS_DIR, ScenarioRunner, SweepSpec,
    run_local,
};

/// Arguments of `spraycell sweep`: either a subcommand, or a sweep file to run here.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    action: Option<Action>,
    #[command(flatten)]
    local: LocalArgs,
}

/// `spraycell sweep SWEEP.toml --out DIR`: the whole sweep on this machine.
#[derive(Args, Debug)]
struct LocalArgs {
    /// The sweep file (TOML).
    #[arg(required = true)]
    sweep: Option<PathBuf>,
    /// The results directory: new, empty, or holding this same sweep (which then resumes).
    #[arg(long, required = true)]
    out: Option<PathBuf>,
    #[command(flatten)]
    exec: ExecArgs,
}

/// How runs execute.
#[derive(Args, Debug)]
struct ExecArgs {
    /// Runs at a time (default: the available cores). Each run's own rayon pool gets
    /// max(1, cores / jobs) threads.
    #[arg(long, short)]
    jobs: Option<usize>,
    /// Rerun the runs that failed before (finished runs that succeeded are never rerun).
    #[arg(long)]
    retry_failed: bool,
    /// Do not draw the progress bar.
    #[arg(long)]
    no_progress: bool,
}

#[derive(Subcommand, Debug)]
enum Action {
    /// Plan a sweep into DIR, split into N shards for a scheduler (Slurm array, Kubernetes
    /// Indexed Job). Nothing runs.
    Plan {
        /// The sweep file (TOML).
        sweep: PathBuf,
        /// The results directory, on a file system every node sees.
        #[arg(long)]
        out: PathBuf,
        /// The number of shards (array tasks, completions).
        #[arg(long)]
        shards: usize,
    },
    /// Run one shard of the sweep planned in DIR (skipping its finished runs).
    Run {
        /// The results directory written by `plan`.
        dir: PathBuf,
        /// The shard index, 0..N (default: SLURM_ARRAY_TASK_ID, else JOB_COMPLETION_INDEX).
        #[arg(long)]
        shard: Option<usize>,
        #[command(flatten)]
        exec: ExecArgs,
    },
    /// Collect the results of the sweep in DIR (finished or not) into DIR/results.
    Collect {
        /// The results directory.
        dir: PathBuf,
    },
}

/// Runs `spraycell sweep`.
pub fn run(args: SweepArgs) -> anyhow::Result<()> {
    match args.action {
        Some(Action::Plan { sweep, out, shards }) => {
            let spec = SweepSpec::from_file(&sweep)?;
            let plan = shard::plan(&spec, &out, shards, scenario_runner()?.as_ref())?;
            print_plan(&plan, &out);
            Ok(())
        }
        Some(Action::Run { dir, shard, exec }) => {
            let index = shard_index(shard, |name| std::env::var(name).ok())?;
            // Bad input (no plan, index out of range) is reported before the runner starts.
            Plan::load(&dir)?.shard(&dir, index)?;
            let runner = scenario_runner()?;
            let summary = run_shard(&dir, index, runner.as_ref(), &exec.options())?;
            println!("shard {index} of {}:", dir.display());
            print_exec(&summary);
            Ok(())
        }
        Some(Action::Collect { dir }) => {
            let summary = collect_dir(&dir)?;
            print_results(&summary, &dir);
            Ok(())
        }
        None => {
            let (Some(sweep), Some(out)) = (args.local.sweep, args.local.out) else {
                anyhow::bail!(
                    "give a sweep file and --out DIR, or a subcommand (plan, run, collect)"
                );
            };
            let spec = SweepSpec::from_file(&sweep)?;
            // `run_local` reports bad input (keys, types, values the scenario refuses,
            // another sweep in DIR) before it writes anything or starts a run.
            let runner = scenario_runner()?;
            let sweep = run_local(&spec, &out, runner.as_ref(), &args.local.exec.options())?;
            print_exec(&sweep.exec);
            print_results(&sweep.results, &out);
            Ok(())
        }
    }
}

/// The closed loop that executes each run of a sweep.
///
/// Wiring it is this one line, once the closed loop provides `scenarios::runner()`:
/// `Ok(Box::new(scenarios::runner()))`.
fn scenario_runner() -> anyhow::Result<Box<dyn ScenarioRunner>> {
    Ok(Box::new(scenarios::runner::ClosedLoop))
}

impl ExecArgs {
    fn options(&self) -> ExecOptions {
        ExecOptions {
            jobs: self.jobs,
            progress: !self.no_progress,
            retry_failed: self.retry_failed,
        }
    }
}

fn print_plan(plan: &Plan, out: &std::path::Path) {
    println!(
        "planned sweep {:?} in {}: {} runs ({} parameter combinations x seeds) in {} shards",
        plan.name,
        out.display(),
        plan.runs.len(),
        plan.points,
        plan.shards
    );
    if plan.duplicates_dropped > 0 {
        println!(
            "{} random draws equal to earlier ones were dropped",
            plan.duplicates_dropped
        );
    }
    println!("sweep id {}", plan.sweep_id);
}

fn print_exec(summary: &ExecSummary) {
    println!(
        "{} runs: {} executed ({} failed), {} already finished; {} at a time x {} threads each; {:.1} s",
        summary.runs,
        summary.executed,
        summary.failed,
        summary.skipped,
        summary.workers,
        summary.threads_per_run,
        summary.wall_time_s
    );
}

fn print_results(summary: &CollectSummary, dir: &std::path::Path) {
    println!(
        "results of {} runs: {} ok, {} failed, {} with a metric error, {} pending -> {}",
        summary.runs,
        summary.ok,
        summary.failed,
        summary.metric_errors,
        summary.pending,
        dir.join(RESULTS_DIR).display()
    );
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(subcommand)]
        command: Top,
    }

    #[derive(Subcommand, Debug)]
    enum Top {
        Sweep(SweepArgs),
    }

    fn parse(args: &[&str]) -> Result<SweepArgs, clap::Error> {
        let argv = std::iter::once("spraycell")
            .chain(std::iter::once("sweep"))
            .chain(args.iter().copied());
        Cli::try_parse_from(argv).map(|cli| match cli.command {
            Top::Sweep(args) => args,
        })
    }

    #[test]
    fn a_sweep_file_runs_locally() {
        let args = parse(&["s.toml", "--out", "out", "--jobs", "3"]).expect("parses");
        assert!(args.action.is_none());
        assert_eq!(args.local.sweep, Some(PathBuf::from("s.toml")));
        assert_eq!(args.local.out, Some(PathBuf::from("out")));
        assert_eq!(args.local.exec.jobs, Some(3));
    }

    #[test]
    fn subcommands_parse_beside_the_positional_form() {
        let args = parse(&["plan", "s.toml", "--out", "d", "--shards", "4"]).expect("parses");
        assert!(matches!(args.action, Some(Action::Plan { shards: 4, .. })));
        let args = parse(&["run", "d", "--shard", "2", "-j", "1"]).expect("parses");
        assert!(matches!(
            args.action,
            Some(Action::Run { shard: Some(2), .. })
        ));
        let args = parse(&["run", "d"]).expect("the shard may come from the environment");
        assert!(matches!(args.action, Some(Action::Run { shard: None, .. })));
        let args = parse(&["collect", "d"]).expect("parses");
        assert!(matches!(args.action, Some(Action::Collect { .. })));
        let args = parse(&["./plan", "--out", "d"]).expect("a file named plan, with a path");
        assert_eq!(args.local.sweep, Some(PathBuf::from("./plan")));
    }

    #[test]
    fn missing_arguments_are_refused() {
        assert!(
            parse(&[]).is_err(),
            "a sweep file or a subcommand is required"
        );
        assert!(parse(&["s.toml"]).is_err(), "--out is required");
        assert!(
            parse(&["plan", "s.toml", "--out", "d"]).is_err(),
            "--shards is required"
        );
        assert!(parse(&["s.toml", "--out", "d", "--jobs", "x"]).is_err());
    }
}
