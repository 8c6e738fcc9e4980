//! `gfs_checks.sh`: the `gfs` commands that redo a run's checks from its files alone.
//!
//! With `outputs.scans`, a run's directory holds what a real cell hands its GFS: the scans,
//! the calibration files, the classifiers and the design exports. This script, written
//! beside them, runs `gfs thickness` and `gfs surface` on those files with the very
//! settings the loop checked with ([`gfs::check_flags`], exact to the bit) and compares
//! each output with the run's own, so anyone can see the real GFS, outside the twin, reach
//! the same maps and actions.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use gfs::check_flags::{SurfaceFlags, SurfaceSettings, ThicknessFlags, ThicknessSettings};
use gfs::scan::LoadOptions;
use gfs::steps::{CheckedStep, ProductionStep};

use crate::inspection::GfsStation;
use crate::report::{ClassifierOrigin, ClassifierSource};
use crate::scenario::Scenario;

/// The script's name in the run's directory.
pub const SCRIPT: &str = "gfs_checks.sh";

/// The directory (in the run's) into which the script writes what it redoes.
const REDO_DIR: &str = "gfs_checks";


/// The checks of a run, collected as they are made, written as a script at the end.
pub struct CheckScript {
    /// The run's directory: every path in the script is relative to it.
    root: PathBuf,
    /// The classifier file of each checked step, relative to `root` or absolute; `None`
    /// where the run did not write its trained classifier (`outputs.models = false`).
    models: Vec<(CheckedStep, Option<PathBuf>)>,
    thickness: ThicknessFlags,
    surface: SurfaceFlags,
    /// The script's body: one block per check.
    body: String,
    checks: usize,
}

impl CheckScript {
    /// A script for the run in `root` with the station's settings and the classifiers
    /// the report lists (`commissioning.classifiers`: a trained one's file relative to
    /// `root`, a loaded one's as the scenario gave it).
    pub fn new(scenario: &Scenario, station: &GfsStation, root: &Path, classifiers: &[ClassifierSource]) -> Result<Self> {
        let loading = LoadOptions { acquisition: station.acquisition, multipath_correction: scenario.gfs.multipath_correction };
        let cell_m = scenario.design.check_cell_m;
        let thickness = ThicknessFlags::for_settings(&ThicknessSettings { check: station.thickness, fusion: station.fusion, loading: loading.clone(), cell_m })
            .context("writing the thickness check's settings as gfs flags")?;
        let surface = SurfaceFlags::for_settings(&SurfaceSettings { options: station.quality, loading, cell_m })
            .context("writing the surface check's settings as gfs flags")?;
        let models = classifiers
            .iter()
            .map(|c| -> Result<_> {
                let step = CheckedStep::parse(&c.step)?;
                let path = match (&c.file, c.source) {
                    (None, _) => None,
                    (Some(f), ClassifierOrigin::Trained) => Some(PathBuf::from(f)),
                    // By its absolute path, so that the script runs from the run's directory.
                    (Some(f), ClassifierOrigin::Loaded) => Some(std::fs::canonicalize(f).with_context(|| format!("locating the step {} classifier {f}", step.name()))?),
                };
                Ok((step, path))
            })
            .collect::<Result<_>>()?;
        Ok(Self { root: root.to_owned(), models, thickness, surface, body: String::new(), checks: 0 })
    }

    /// Adds the checks of one scan: its views in `scan_dir`, the step's design export in
    /// `panel_dir`, and the run's outputs to compare with (`thickness` and `surface`, the
    /// directories of the maps, where the check was made and its maps written).
    pub fn push(&mut self, step: ProductionStep, panel_dir: &Path, scan_dir: &Path, thickness: Option<&Path>, surface: Option<&Path>) -> Result<()> {
        let rel = |p: &Path| -> Result<String> {
            let r = p.strip_prefix(&self.root).with_context(|| format!("{} lies outside the run's directory {}", p.display(), self.root.display()))?;
            Ok(quote(&r.display().to_string()))
        };
        let design = rel(&panel_dir.join(crate::production::design_file(step)))?;
        let inputs = format!("--scan {}/view_* --design {design} --calibration calibration/*.json", rel(scan_dir)?);
        if let Some(outputs) = thickness {
            let (run, redo) = (rel(outputs)?, format!("{REDO_DIR}/{}", rel(outputs)?));
            let flags = self.thickness.args().join(" ");
            self.body += &format!("\n# step {}: thickness\n\"$GFS\" thickness {inputs} {flags} --out {redo} > /dev/null\ncompare {run} {redo} {}\n", step.name(), gfs::thickness::OUTPUT_FILES.join(" "));
            self.checks += 1;
        }
        if let (Some(outputs), Some(checked)) = (surface, step.surface_check()) {
            let (run, redo) = (rel(outputs)?, format!("{REDO_DIR}/{}", rel(outputs)?));
            match self.models.iter().find(|(s, _)| *s == checked) {
                Some((_, Some(model))) => {
                    let flags = self.surface.args().join(" ");
                    self.body += &format!("\n# step {}: surface\n\"$GFS\" surface {inputs} --model {} {flags} --out {redo} > /dev/null\ncompare {run} {redo} {}\n", step.name(), quote(&model.display().to_string()), gfs::surface_map::OUTPUT_FILES.join(" "));
                    self.checks += 1;
                }
                _ => self.body += &format!("\n# step {}: surface: not redone, the run did not write its classifier (outputs.models = false)\n", step.name()),
            }
        }
        Ok(())
    }

    /// Writes the script into the run's directory (atomically), if any check was added.
    pub fn write(&self, scenario: &Scenario) -> Result<()> {
        if self.body.is_empty() {
            return Ok(());
        }
        let header = format!(
            "#!/bin/sh
# Written by `spraycell run` (scenario {name}, seed {seed}): the gfs commands that redo this
# run's {n} checks from its files alone (the scans scan_*/, calibration/, the classifiers
# and the design exports), with the settings the run checked with, each followed by a
# comparison of its outputs with the run's own. Run it in this directory, with the gfs
# binary on the PATH or named by GFS:
#   GFS=/path/to/target/release/gfs sh {SCRIPT}
# It writes into {REDO_DIR}/ and exits with 1 if any file differs.
set -eu
export LC_ALL=C   # the views in shot order: fusion sums them in the order given
GFS=\"${{GFS:-gfs}}\"
differ=0
compare() {{
  run=$1; redo=$2; shift 2
  for f in \"$@\"; do
    cmp -s \"$run/$f\" \"$redo/$f\" || {{ echo \"differs: $redo/$f from $run/$f\"; differ=1; }}
  done
}}
",
            name = scenario.scenario.name,
            seed = scenario.scenario.seed,
            n = self.checks,
        );
        let footer = format!("\nif [ \"$differ\" = 0 ]; then echo \"all {} checks redone: the same files\"; fi\nexit \"$differ\"\n", self.checks);
        let text = header + &self.body + &footer;
        gfs::io::write_atomic(&self.root.join(SCRIPT), |w| std::io::Write::write_all(w, text.as_bytes()))?;
        Ok(())
    }
}

/// `path` quoted for the shell where it needs it (a loaded classifier's path may hold
/// spaces); the run's own names never do.
fn quote(path: &str) -> String {
    if path.chars().all(|c| c.is_ascii_alphanumeric() || "/._-".contains(c)) { path.to_owned() } else { format!("'{}'", path.replace('\'', r"'\''")) }
}
