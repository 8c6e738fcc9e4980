//! Why a sweep cannot be planned, run or collected.

use std::path::PathBuf;

/// Every way a sweep can fail before or around its runs. A run that fails is not an error of
/// the sweep: it becomes a row with its error in the results table.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file or directory could not be written, created, renamed or removed.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A TOML file does not parse.
    #[error("{path} is not valid TOML: {message}")]
    Toml {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A JSON file written by the sweep does not parse.
    #[error("{path} is not a valid sweep file: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The sweep file is malformed: a missing or unknown key, a bad value.
    #[error("{path}: {message}")]
    Spec {
        /// The sweep file.
        path: PathBuf,
        /// What is wrong, naming the key and the value.
        message: String,
    },
    /// A key path that does not parse (empty, or an empty segment such as `a..b`).
    #[error("invalid key path `{path}`: {reason}")]
    KeyPathSyntax {
        /// The key path as written.
        path: String,
        /// Why it is invalid.
        reason: String,
    },
    /// An axis names a key that the base scenario does not have.
    #[error(
        "axis `{path}`: the base scenario {scenario} has no key `{missing}` in `{parent}` (it has: {available})"
    )]
    UnknownKey {
        /// The base scenario file.
        scenario: PathBuf,
        /// The axis' key path.
        path: String,
        /// The first segment that was not found.
        missing: String,
        /// The part of the path that was found (`<root>` for the top level).
        parent: String,
        /// The keys or the index range that exist at `parent`.
        available: String,
    },
    /// A run's scenario (the base with the `[set]` keys and the run's values) is one the
    /// runner refuses.
    #[error("run {run} ({params}) of the base scenario {scenario}: {message}")]
    InvalidRun {
        /// The base scenario file.
        scenario: PathBuf,
        /// The run's id.
        run: String,
        /// The run's axis values, `key = value, …` (`no axis values` without axes).
        params: String,
        /// Why the runner refuses it.
        message: String,
    },
    /// An axis value is a NaN or infinite float.
    #[error("axis `{path}`: value {value} is not finite (a run's values go into its report and its hash, which need finite numbers)")]
    NotFinite {
        /// The axis' key path.
        path: String,
        /// The offending value, as TOML.
        value: String,
    },
    /// An axis value's type differs from the base scenario's value at that key.
    #[error(
        "axis `{path}`: value {value} is {found}, but the base scenario {scenario} has {expected} there"
    )]
    WrongType {
        /// The base scenario file.
        scenario: PathBuf,
        /// The axis' key path.
        path: String,
        /// The offending value, as TOML.
        value: String,
        /// The type of the offending value (`a float`, `a string`, ...).
        found: String,
        /// The type in the base scenario.
        expected: String,
    },
    /// An axis with no values, or a range with zero steps or zero samples.
    #[error("{path}: axis `{axis}` has no values")]
    EmptyAxis {
        /// The sweep file.
        path: PathBuf,
        /// The axis' key path.
        axis: String,
    },
    /// A shard index outside `0..shards`.
    #[error("shard index {index} is out of range: the sweep in {dir} has {shards} shards (0..={last})", last = shards.saturating_sub(1))]
    ShardOutOfRange {
        /// The results directory.
        dir: PathBuf,
        /// The index asked for.
        index: usize,
        /// How many shards the plan has.
        shards: usize,
    },
    /// No shard index on the command line nor in the scheduler's environment.
    #[error(
        "no shard index: pass --shard I, or run under a scheduler that sets SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX"
    )]
    NoShardIndex,
    /// A shard index variable that is not a non-negative integer.
    #[error("environment variable {var}={value:?} is not a shard index (a non-negative integer)")]
    BadShardIndex {
        /// The variable's name.
        var: String,
        /// Its value.
        value: String,
    },
    /// The results directory holds another sweep's results.
    #[error(
        "{dir} holds the results of another sweep (id {found}, this sweep is {expected}): the base scenario or the axes differ; choose a new --out directory"
    )]
    OtherSweep {
        /// The results directory.
        dir: PathBuf,
        /// The sweep id stored there.
        found: String,
        /// The sweep id of the sweep asked for.
        expected: String,
    },
    /// The output directory is not empty and holds no sweep.
    #[error("{dir} is not empty and holds no sweep.json: refusing to write a sweep into it")]
    NotASweepDir {
        /// The directory.
        dir: PathBuf,
    },
    /// A directory given to `run` or `collect` that holds no planned sweep.
    #[error("{dir} holds no planned sweep (no sweep.json): run `spraycell sweep plan` first")]
    NoPlan {
        /// The directory.
        dir: PathBuf,
    },
    /// Another process holds the lock of the directory or shard.
    #[error("{path} is locked by another sweep process; wait for it to finish")]
    Locked {
        /// The lock file.
        path: PathBuf,
    },
    /// A bad option value, e.g. zero jobs or zero shards.
    #[error("invalid {name} {value}: {reason}")]
    BadOption {
        /// The option.
        name: String,
        /// Its value.
        value: String,
        /// The valid range.
        reason: String,
    },
    /// A run's rayon thread pool could not be started.
    #[error("cannot start a thread pool of {threads} threads for a run: {message}")]
    ThreadPool {
        /// The pool's size.
        threads: usize,
        /// rayon's message.
        message: String,
    },
    /// Writing the Parquet table failed.
    #[error("cannot write {path}: {message}")]
    Parquet {
        /// The file.
        path: PathBuf,
        /// The Parquet writer's message.
        message: String,
    },
    /// Writing the CSV table failed.
    #[error("cannot write {path}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The CSV writer's message.
        message: String,
    },
    /// A plot could not be rendered.
    #[error("cannot plot {path}: {source}")]
    Plot {
        /// The PNG file.
        path: PathBuf,
        /// The plotting error.
        source: crate::plot::PlotError,
    },
}

impl SweepError {
    /// A read error for `path`.
    pub(crate) fn read(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Read {
            path: path.into(),
            source,
        }
    }

    /// A write error for `path`.
    pub(crate) fn write(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Write {
            path: path.into(),
            source,
        }
    }

    /// A sweep-file error for `path`.
    pub(crate) fn spec(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Spec {
            path: path.into(),
            message: message.into(),
        }
    }
}
