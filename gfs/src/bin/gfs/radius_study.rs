//! `gfs radius-study`: held-out accuracy of the random forest, kNN and SVM against the
//! search radius, from labelled scans (CSV, JSON and a PNG plot), to pick the working
//! radius of a step.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use gfs::classifiers::ClassifierKind;
use gfs::features::Method;
use gfs::features::radii::study_radii_m;
use gfs::radius_study::{LabelledScan, RadiusStudyOptions, radius_study};
use gfs::steps::CheckedStep;
use gfs::training::TrainingOptions;

use crate::scan_files::{self, parse_length_m, read_labels, scans_and_labels};

/// Arguments of `gfs radius-study`.
#[derive(Args)]
pub struct RadiusStudyArgs {
    /// Production step: I, II or IV.
    #[arg(long, value_parser = |s: &str| CheckedStep::parse(s))]
    step: CheckedStep,
    /// Comma-separated scan directories, each with depth.npy, reflectance.npy, meta.json.
    #[arg(long)]
    images: String,
    /// Comma-separated label images (8-bit PNG or u8 NPY: 0 ignore, 1 desired, 2
    /// undesired), one per scan, in the same order.
    #[arg(long)]
    labels: String,
    /// Comma-separated radii (metres, or with a unit: 2mm,5mm); default the study's 13
    /// radii, 2 mm to 200 mm log-spaced.
    #[arg(long)]
    radii: Option<String>,
    /// Neighbourhood method: fast or exact.
    #[arg(long, default_value = "fast", value_parser = ["fast", "exact"])]
    method: String,
    /// Seed of the split, the search, the forest and the kNN/SVM subsets.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hyper-parameter sets tried per radius for the forest (0: default settings).
    #[arg(long, default_value_t = 0)]
    iterations: usize,
    /// Output directory (created if missing): radius_study.csv, .json, .png.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `gfs radius-study`.
pub fn run(args: RadiusStudyArgs) -> anyhow::Result<()> {
    let (images, labels) = scans_and_labels(&args.images, &args.labels)?;
    let radii_m = match &args.radii {
        None => study_radii_m(),
        Some(text) => text.split(',').filter(|s| !s.trim().is_empty()).map(parse_length_m).collect::<Result<Vec<_>, _>>().map_err(anyhow::Error::msg).context("--radii")?,
    };
    let files: Vec<gfs::features::SurfaceScanBuf> = images.iter().map(|dir| scan_files::read_dir(dir)).collect::<anyhow::Result<_>>()?;
    let label_images = labels.iter().map(|p| read_labels(p)).collect::<anyhow::Result<Vec<_>>>()?;
    let scans: Vec<LabelledScan> = files.iter().zip(&label_images).map(|(f, l)| LabelledScan { scan: f.as_scan(), labels: l }).collect();
    let method = if args.method == "exact" { Method::Exact } else { Method::Fast };
    let options = RadiusStudyOptions {
        radii_m,
        method,
        training: TrainingOptions { seed: args.seed, search_iterations: args.iterations, ..TrainingOptions::default() },
    };
    let study = radius_study(args.step, &scans, &options).map_err(|e| anyhow::anyhow!("{e} (scans: {}; label images: {})", args.images, args.labels))?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    study.write(&args.out)?;
    let best: serde_json::Map<String, serde_json::Value> = ClassifierKind::ALL
        .iter()
        .map(|&k| {
            let v = study.best_radius_m(k).map_or(serde_json::Value::Null, |(r, a)| serde_json::json!({"radius_m": r, "accuracy": a}));
            (k.name().to_string(), v)
        })
        .collect();
    let skipped: Vec<_> = study.results.iter().filter_map(|r| r.skipped.as_ref().map(|s| serde_json::json!({"radius_m": r.radius_m, "reason": s}))).collect();
    let summary = serde_json::json!({
        "step": args.step,
        "out": args.out.display().to_string(),
        "best": best,
        "skipped": skipped,
    });
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}
