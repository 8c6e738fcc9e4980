//! `gfs train`: a surface model for one production step from labelled scans.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use gfs::features::{Method, compute_features};
use gfs::quality::{QualityOptions, held_out_confusion};
use gfs::steps::CheckedStep;
use gfs::training::{LabelledImage, TrainingOptions, train_surface_model};

use crate::scan_files::{self, parse_length_m, read_labels, scans_and_labels};

/// Arguments of `gfs train`.
#[derive(Args)]
pub struct TrainArgs {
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
    /// Search radius: metres, or with a unit.
    #[arg(long, value_parser = parse_length_m, default_value = "15mm")]
    radius: f64,
    /// Seed of the split, search and forest.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hyper-parameter sets tried (0: the default settings, no search).
    #[arg(long, default_value_t = 8)]
    iterations: usize,
    /// Also fit smartcore kNN and SVM on the same rows and report all three classifiers
    /// (the model keeps the forest).
    #[arg(long)]
    compare: bool,
    /// Output model file.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `gfs train`.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let (images, labels) = scans_and_labels(&args.images, &args.labels)?;
    let mut features = Vec::new();
    let mut label_images = Vec::new();
    for (dir, label_path) in images.iter().zip(&labels) {
        let files = scan_files::read_dir(dir)?;
        features.push(compute_features(&files.as_scan(), &[args.radius], Method::Fast).with_context(|| format!("features of {}", dir.display()))?.remove(0));
        label_images.push(read_labels(label_path)?);
    }
    let labelled: Vec<LabelledImage> = features.iter().zip(&label_images).map(|(f, l)| LabelledImage { features: f, labels: l }).collect();
    let options = TrainingOptions { seed: args.seed, search_iterations: args.iterations, compare: args.compare, ..TrainingOptions::default() };
    let outcome = train_surface_model(args.step, &labelled, &options).map_err(|e| {
        // Name the files for the errors that carry an image index.
        anyhow::anyhow!("{e} (scans: {}; label images: {})", args.images, args.labels)
    })?;
    outcome.model.save(&args.out)?;
    // The surface check's bilateral filter on the held-out pixels (with its defaults).
    let [_, filtered] = held_out_confusion(&outcome.model, &labelled, &outcome.held_out, &QualityOptions::default())
        .context("scoring the held-out pixels after the bilateral filter")?;
    let report = serde_json::json!({
        "model": args.out.display().to_string(),
        "step": args.step,
        "training_pixels": outcome.pixels.0,
        "test_pixels": outcome.pixels.1,
        "labelled_without_features": outcome.labelled_without_features,
        "selected_features": outcome.model.selected.iter().map(|&i| outcome.model.feature_names[i].clone()).collect::<Vec<_>>(),
        "anova_f": outcome.anova_f,
        "search": outcome.search.iter().map(|(p, s)| serde_json::json!({"params": p, "validation_accuracy": s})).collect::<Vec<_>>(),
        "test": outcome.model.validation,
        "test_accuracy_after_bilateral_filter": filtered.balanced_accuracy(),
        "comparison": outcome.comparison,
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
