//! `spraycell run [SCENARIO.toml]`: one production in the simulated cell, driven by the GFS.

use std::path::PathBuf;

use anyhow::Result;
use scenarios::overrides::Override;
use scenarios::scenario::Scenario;

/// Arguments of `spraycell run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// The scenario file; without it, the built-in quickstart scenario runs.
    scenario: Option<PathBuf>,
    /// Output directory for report.json, maps (PNG) and clouds (PLY).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Overrides the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Sets a scenario key for this run, over the file's value or its default (repeatable):
    /// `--set scan.frames=10 --set mould.size_m=[1.0,1.0]`. VALUE is TOML; a bare word is a
    /// string. An existing key keeps its type; the report records the keys set.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<Override>,
    /// Also write a Rerun recording to this file (open it with the rerun 0.36.3 viewer).
    #[arg(long, value_name = "FILE.rrd")]
    rerun: Option<PathBuf>,
}

/// Runs `spraycell run`.
pub fn run(args: RunArgs) -> Result<()> {
    let mut scenario = Scenario::load(args.scenario.as_deref(), &args.set)?;
    if let Some(seed) = args.seed {
        scenario.scenario.seed = seed;
    }
    let report = scenarios::runner::run_to_dir(&scenario, &args.out, true, args.rerun.as_deref())?;
    print!("{}", report.summary());
    println!("  report: {}", args.out.join("report.json").display());
    Ok(())
}
