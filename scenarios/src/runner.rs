//! Running one scenario into a directory: the job behind `spraycell run` and behind every
//! run of a sweep.

use std::collections::BTreeSet;
use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::production::{self, RunOptions};
use crate::recording::Recording;
use crate::report::Report;
use crate::scenario::Scenario;
use crate::sweep::{RunContext, ScenarioRunner};

/// The file in an output directory that names, one per line, the entries the last run
/// wrote there (see [`run_to_dir`]).
pub const OUTPUTS_FILE: &str = ".spraycell-outputs";

/// Runs `scenario` with its outputs in `out_dir` (created if missing): maps, clouds, the
/// design exports and `report.json` (written atomically, last); with `rerun`, a Rerun
/// recording.
///
/// The directory then holds this run's outputs only. The entries an earlier run wrote
/// there, named in its [`OUTPUTS_FILE`], are removed first: a map of a check this run does
/// not make would otherwise read as this run's. So is a `report.json` (a run of a version
/// without the list, or one that was killed before writing it), so that a run that fails
/// leaves no report. Other entries are left alone. The list, written when the run ends
/// whether it finished or failed, names the entries that appeared in the directory while
/// it ran (so a file put there meanwhile counts as the run's); a run killed by a signal
/// writes none, and its outputs stay until removed by hand. A `rerun` path whose directory
/// does not exist fails before anything is removed; a recording that cannot be created for
/// another reason (permissions, a full disk) fails only after.
pub fn run_to_dir(scenario: &Scenario, out_dir: &Path, progress: bool, rerun: Option<&Path>) -> Result<Report> {
    if out_dir.exists() && !out_dir.is_dir() {
        bail!("the output directory {} exists and is not a directory", out_dir.display());
    }
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating the output directory {}", out_dir.display()))?;
    // Before the earlier run's outputs go: a mistyped recording path must not cost them.
    if let Some(dir) = rerun.and_then(Path::parent).filter(|d| !d.as_os_str().is_empty() && !d.is_dir()) {
        bail!("the Rerun recording's directory {} does not exist", dir.display());
    }
    remove_earlier_outputs(out_dir)?;
    let path = out_dir.join("report.json");
    remove_entry(&path).with_context(|| format!("removing the earlier run's {}", path.display()))?;
    let before = entries(out_dir)?;
    let run = || -> Result<Report> {
        let recording = rerun.map(Recording::create).transpose()?;
        let report = production::run(scenario, out_dir, &RunOptions { progress, recording: recording.as_ref() })?;
        if let Some(recording) = recording {
            recording.finish()?;
        }
        let json = serde_json::to_vec_pretty(&report).context("serialising the report")?;
        gfs::io::write_atomic(&path, |w| std::io::Write::write_all(w, &json))?;
        Ok(report)
    };
    let outcome = run();
    let listed = record_outputs(out_dir, &before);
    match (outcome, listed) {
        (Ok(report), Ok(())) => Ok(report),
        (Ok(_), Err(e)) => Err(e),
        // The run's own error is the one to report; the list's is secondary.
        (Err(e), listed) => {
            if let Err(list) = listed {
                tracing::warn!("the failed run's list of outputs was not written: {list:#}");
            }
            Err(e)
        }
    }
}

/// Removes the entries that `out_dir`'s [`OUTPUTS_FILE`] names, then the file. Each line
/// must be the plain name of an entry of the directory (no path separator, not `.` or
/// `..`): the file is checked whole before anything is removed.
fn remove_earlier_outputs(out_dir: &Path) -> Result<()> {
    let list = out_dir.join(OUTPUTS_FILE);
    let text = match std::fs::read_to_string(&list) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("reading the earlier run's list of outputs {}", list.display())),
    };
    let mut names = Vec::new();
    for (number, line) in text.lines().enumerate() {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut components = Path::new(line).components();
        match (components.next(), components.next()) {
            (Some(std::path::Component::Normal(name)), None) if name == line => names.push(line),
            _ => bail!(
                "{}, line {}: `{line}` is not the name of an entry of the directory; nothing was removed (fix or delete the file)",
                list.display(),
                number + 1
            ),
        }
    }
    for name in names {
        let entry = out_dir.join(name);
        remove_entry(&entry).with_context(|| format!("removing the earlier run's {} (named in {})", entry.display(), list.display()))?;
    }
    remove_entry(&list).with_context(|| format!("removing {}", list.display()))
}

/// Removes a file, a link or a directory with its contents; nothing there is not an error.
fn remove_entry(path: &Path) -> std::io::Result<()> {
    let removed = match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.is_dir() => std::fs::remove_dir_all(path),
        Ok(_) => std::fs::remove_file(path),
        Err(e) => Err(e),
    };
    match removed {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        other => other,
    }
}

/// The names of `dir`'s entries that can be a run's: its names are its own, UTF-8 on one
/// line (a name with a line break would read as two names in the list).
fn entries(dir: &Path) -> Result<BTreeSet<String>> {
    let read = std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))?;
    let mut names = BTreeSet::new();
    for entry in read {
        let entry = entry.with_context(|| format!("listing {}", dir.display()))?;
        if let Ok(name) = entry.file_name().into_string()
            && !name.contains(['\n', '\r'])
        {
            names.insert(name);
        }
    }
    Ok(names)
}

/// Writes `out_dir`'s [`OUTPUTS_FILE`]: the entries that are there now and were not
/// `before` the run.
fn record_outputs(out_dir: &Path, before: &BTreeSet<String>) -> Result<()> {
    let now = entries(out_dir)?;
    let mut text = String::from("# Written by `spraycell run`: what the run wrote into this directory. The next run into it removes these first.\n");
    for name in now.difference(before).filter(|n| *n != OUTPUTS_FILE) {
        text.push_str(name);
        text.push('\n');
    }
    gfs::io::write_atomic(&out_dir.join(OUTPUTS_FILE), |w| std::io::Write::write_all(w, text.as_bytes()))?;
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(path: &Path) {
        std::fs::write(path, b"x").expect("writing a test file");
    }

    #[test]
    fn a_run_into_a_directory_removes_what_the_earlier_run_wrote_and_nothing_else() {
        let dir = tempfile::tempdir().expect("tempdir");
        let root = dir.path();
        touch(&root.join("notes.txt"));
        let before = entries(root).expect("listing");
        // The earlier run's outputs: a file and a directory of maps.
        touch(&root.join("design_gfrc.stl"));
        std::fs::create_dir(root.join("quality_IV_1")).expect("mkdir");
        touch(&root.join("quality_IV_1").join("quality.png"));
        // Not a run's name: listed, it would read as the names `notes.txt` and `x`.
        touch(&root.join("notes.txt\nx"));
        record_outputs(root, &before).expect("recording");
        let list = std::fs::read_to_string(root.join(OUTPUTS_FILE)).expect("the list");
        assert_eq!(list.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>(), ["design_gfrc.stl", "quality_IV_1"]);

        remove_earlier_outputs(root).expect("removing");
        assert_eq!(entries(root).expect("listing"), BTreeSet::from(["notes.txt".to_string()]));
        assert!(root.join("notes.txt\nx").exists());
    }

    #[test]
    fn a_list_naming_anything_but_an_entry_of_the_directory_is_refused_before_anything_is_removed() {
        for bad in ["../outside", "sub/file", ".", "/etc"] {
            let dir = tempfile::tempdir().expect("tempdir");
            let root = dir.path();
            touch(&root.join("design_gfrc.stl"));
            std::fs::write(root.join(OUTPUTS_FILE), format!("design_gfrc.stl\n{bad}\n")).expect("writing the list");
            let message = format!("{:#}", remove_earlier_outputs(root).expect_err(bad));
            assert!(message.contains("line 2") && message.contains(bad) && message.contains(OUTPUTS_FILE), "{message}");
            assert!(root.join("design_gfrc.stl").exists(), "{bad}: an entry was removed");
        }
    }
}
