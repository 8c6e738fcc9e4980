//! `spraycell`: the command-line front end of the simulated cell.
//!
//! The binary is glue: it parses arguments, sets up logging, calls the libraries and maps the
//! result to an exit code with one readable error line. The work lives in the crates.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod render;
mod robot;
mod run;
mod sweep;
mod validate;

/// Hardware-in-the-loop cell simulator and digital twin for robotic concrete spraying.
#[derive(Parser)]
#[command(name = "spraycell", version, about, propagate_version = true)]
struct Cli {
    /// More log output on stderr (-v info, -vv debug, -vvv trace). `RUST_LOG` overrides it.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a production in the simulated cell (the built-in quickstart without a file).
    Run(run::RunArgs),
    /// Robot kinematics and motion: forward/inverse kinematics and a raster-pass demo.
    Robot(robot::RobotArgs),
    /// Parameter sweeps: run a sweep here, or plan, run and collect it on a cluster.
    Sweep(sweep::SweepArgs),
    /// Render one ToF acquisition of a scene file: depth, intensity, confidence, truth.
    Render(render::RenderArgs),
    /// Hold the ToF twin against real captures (reference data): print the comparison table.
    Validate(validate::ValidateArgs),
}

/// mimalloc keeps freed pages for reuse: the GFS allocates tens of megabytes of tables per
/// image, which glibc's allocator unmaps and faults in again each time (about an eighth of
/// the feature time in `cargo bench -p gfs --bench surface_quality`).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    let cli = Cli::parse();
    gfs::cli::init_logging(cli.verbose);
    let result = match cli.command {
        Command::Run(args) => run::run(args),
        Command::Robot(args) => robot::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Render(args) => render::run(args),
        Command::Validate(args) => validate::run(args),
    };
    gfs::cli::exit(result)
}
