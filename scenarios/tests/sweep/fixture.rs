//! Sweep files and base scenarios written into temporary directories.

use std::path::{Path, PathBuf};

use scenarios::sweep::{ExecOptions, RunId, SweepSpec, run_dir};

/// The base scenario the tests sweep over.
pub const BASE: &str = r#"
name = "test panel"

[process.spray]
speed_m_per_s = 0.3
standoff_m = 0.4
passes = 2
"#;

/// [`BASE`] as a scenario the closed loop accepts too (it knows no `passes`), for the
/// commands that check every run's scenario with it (`spraycell sweep plan`).
pub const SCENARIO_BASE: &str = r#"
[scenario]
name = "test panel"

[mould]
kind = "flat"
size_m = [0.36, 0.30]
centre_m = [1.3, 0.0, 0.5]

[process.spray]
speed_m_per_s = 0.3
standoff_m = 0.4
"#;

/// The metrics the test runner reports.
pub const METRICS: &str = r#"metrics = ["thickness.I.iterations", "thickness.I.material_used_over_design", "thickness.I.fraction_within_tolerance"]"#;

/// A temporary directory with `base.toml` and `sweep.toml` (the given sweep text after a
/// `base = "base.toml"` line).
pub struct Fixture {
    /// The temporary directory (removed on drop).
    pub dir: tempfile::TempDir,
}

impl Fixture {
    /// Writes the base scenario and a sweep file whose body is `sweep`.
    pub fn new(sweep: &str) -> Self {
        Self::with_base(BASE, sweep)
    }

    /// [`Fixture::new`] with `base` as the base scenario.
    pub fn with_base(base: &str, sweep: &str) -> Self {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::write(dir.path().join("base.toml"), base).expect("write base");
        std::fs::write(
            dir.path().join("sweep.toml"),
            format!("base = \"base.toml\"\n{sweep}"),
        )
        .expect("write sweep");
        Self { dir }
    }

    /// A grid of speed x stand-off over `seeds` seeds with the three metrics.
    pub fn grid(speeds: &str, standoffs: &str, seeds: &str) -> Self {
        Self::grid_on(BASE, speeds, standoffs, seeds)
    }

    /// [`Fixture::grid`] on the base scenario `base`.
    pub fn grid_on(base: &str, speeds: &str, standoffs: &str, seeds: &str) -> Self {
        Self::with_base(base, &format!(
            "seeds = {seeds}\n{METRICS}\n[grid]\nprocess.spray.speed_m_per_s = {speeds}\nprocess.spray.standoff_m = {standoffs}\n"
        ))
    }

    /// The sweep file.
    pub fn sweep_path(&self) -> PathBuf {
        self.dir.path().join("sweep.toml")
    }

    /// The parsed sweep file.
    pub fn spec(&self) -> SweepSpec {
        SweepSpec::from_file(&self.sweep_path()).expect("valid sweep file")
    }

    /// A results directory inside the fixture (not created).
    pub fn out(&self) -> PathBuf {
        self.dir.path().join("out")
    }
}

/// The run directories (finished runs) in a results directory, sorted.
pub fn finished_runs(out: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(out.join("runs"))
        .expect("runs dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    names.sort();
    names
}

/// The temporary run directories (interrupted or in progress) in a results directory.
pub fn temporary_runs(out: &Path) -> Vec<String> {
    std::fs::read_dir(out.join("runs"))
        .expect("runs dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

/// The bytes of a run's report.
pub fn report_bytes(out: &Path, id: &RunId) -> Vec<u8> {
    std::fs::read(run_dir(out, id).join("report.json")).expect("report")
}

/// Reads a CSV file into a header and rows of strings.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut reader = csv::Reader::from_path(path).expect("csv");
    let header = reader
        .headers()
        .expect("header")
        .iter()
        .map(str::to_owned)
        .collect();
    let rows = reader
        .records()
        .map(|r| r.expect("record").iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

/// The value of `column` in `row`.
pub fn cell<'a>(header: &[String], row: &'a [String], column: &str) -> &'a str {
    let i = header
        .iter()
        .position(|h| h == column)
        .unwrap_or_else(|| panic!("no column {column} in {header:?}"));
    &row[i]
}

/// One job, no progress bar, failed runs not retried.
pub fn quiet() -> ExecOptions {
    ExecOptions {
        jobs: Some(1),
        progress: false,
        retry_failed: false,
    }
}
