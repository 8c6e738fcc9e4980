//! `gfs`: the command-line front end of the geometric feedback system.
//!
//! Each subcommand reads files as a real cell produces them, calls the `gfs` library and
//! writes its outputs; errors are one readable line and a non-zero exit code.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod calibrate;
mod distance;
mod thickness;
mod classify;
mod features;
mod radius_study;
mod roughness;
mod scan_files;
mod surface;
mod train;

/// The geometric feedback system of a robotic concrete spraying cell.
#[derive(Parser)]
#[command(name = "gfs", version, about, propagate_version = true)]
struct Cli {
    /// More log output on stderr (-v info, -vv debug, -vvv trace). `RUST_LOG` overrides it.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fuse scans on the design, check thickness, write thickness.ply/png and summary.json.
    Thickness(thickness::Args),
    /// Surface check of a part from its scans: quality.ply/png and summary.json on the design.
    Surface(surface::Args),
    /// Fit a calibration (depth, reflectance, hand-eye, deposition) and write its file.
    #[command(subcommand)]
    Calibrate(calibrate::Command),
    /// Signed distance (metres) from every point of a PLY cloud to a mesh, as NPY.
    Distance(distance::Args),
    /// ISO 4287 roughness (and ISO 13473-1 MPD) of a measured profile, as JSON.
    Roughness(roughness::RoughnessArgs),
    /// Per-pixel surface features of a scan, or areal features of a point cloud.
    Features(features::FeaturesArgs),
    /// Train the surface-quality model of one production step.
    Train(train::TrainArgs),
    /// Surface quality map of a scan with a trained model.
    Classify(classify::ClassifyArgs),
    /// Accuracy of random forest, kNN and SVM against the search radius (CSV, PNG).
    RadiusStudy(radius_study::RadiusStudyArgs),
}

/// mimalloc keeps freed pages for reuse: the GFS allocates tens of megabytes of tables per
/// image, which glibc's allocator unmaps and faults in again each time (about an eighth of
/// the feature time in `cargo bench -p gfs --bench surface_quality`).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    let cli = Cli::parse();
    gfs::cli::init_logging(cli.verbose);
    let result: anyhow::Result<()> = match cli.command {
        Command::Thickness(args) => thickness::run(args),
        Command::Surface(args) => surface::run(args),
        Command::Calibrate(command) => calibrate::run(command),
        Command::Distance(args) => distance::run(args),
        Command::Roughness(args) => roughness::run(args),
        Command::Features(args) => features::run(args),
        Command::Train(args) => train::run(args),
        Command::Classify(args) => classify::run(args),
        Command::RadiusStudy(args) => radius_study::run(args),
    };
    gfs::cli::exit(result)
}
