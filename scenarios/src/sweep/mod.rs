//! Parameter sweeps: many runs of one base scenario with some of its keys varied over grids
//! and random samples, each over repeated seeds, executed in parallel on this machine or as
//! shards of a cluster job, and collected into one table, a summary over seeds and plots.
//!
//! - [`SweepSpec`] reads a sweep file (`spec`); [`expand`] turns it into [`RunSpec`]s,
//!   resolving every axis' [`KeyPath`] in the base scenario and checking the values' types
//!   (`axes`, `keypath`), so bad input fails before anything runs.
//! - [`Plan`] is the sweep as stored in its results directory (`DIR/sweep.json`), with a
//!   [`sweep_id`](hash::sweep_id) that refuses a directory of another sweep; each run's
//!   directory is named by its [`RunId`], a stable hash of its parameters and seed (`hash`).
//! - [`ScenarioRunner`] is the interface to the closed loop: one call per run.
//! - [`run_local`] executes a sweep here (`local`); [`shard::plan`], [`shard::run_shard`] and
//!   [`shard::collect_dir`] do it through a scheduler (`shard`); [`collect`] writes the
//!   results (`results`, `table`).

mod axes;
mod error;
mod files;
pub mod hash;
mod keypath;
mod local;
mod lock;
mod metric;
mod plan;
mod record;
mod results;
mod runner;
pub mod shard;
mod spec;
mod table;

pub use axes::{Expansion, RunSpec, expand};
pub use error::SweepError;
pub use hash::RunId;
pub use keypath::{KeyPath, display_value};
pub use local::{ExecOptions, ExecSummary, LocalSweep, available_cores, execute, run_local};
pub use metric::{Metric, MetricError};
pub use plan::{BASE_FILE, PLAN_FILE, Plan, RESULTS_DIR, RUNS_DIR};
pub use record::{
    RECORD_FILE, REPORT_FILE, RunRecord, RunStatus, SCENARIO_FILE, finished, run_dir,
};
pub use results::{CollectSummary, collect};
pub use runner::{RunContext, ScenarioRunner};
pub use spec::{Distribution, GridAxis, GridValues, RandomAxes, RandomAxis, SweepSpec};
pub use table::{Column, ColumnData, Table};
