//! `gfs classify`: the surface quality map of one scan with a trained model.

use std::path::PathBuf;

use clap::Args;
use gfs::model_file::SurfaceModel;
use gfs::quality::{QualityOptions, check_surface};

use crate::scan_files;

/// Arguments of `gfs classify`.
#[derive(Args)]
pub struct ClassifyArgs {
    /// Model file from `gfs train`.
    #[arg(long)]
    model: PathBuf,
    /// Depth image (NPY f32).
    #[arg(long)]
    depth: PathBuf,
    /// Reflectance image (NPY f32).
    #[arg(long)]
    reflectance: PathBuf,
    /// Camera metadata (meta.json).
    #[arg(long)]
    meta: PathBuf,
    /// Tool footprint in mm² (patches smaller than this are removed).
    #[arg(long, default_value_t = 2500.0)]
    footprint_mm2: f64,
    /// Spatial sigma of the bilateral filter of the probabilities, pixels.
    #[arg(long, default_value_t = QualityOptions::default().bilateral_sigma_px)]
    bilateral_sigma_px: f64,
    /// Output directory: p_desired.npy, label.png, label_filtered.png, quality.png,
    /// quality.ply, summary.json.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `gfs classify`.
pub fn run(args: ClassifyArgs) -> anyhow::Result<()> {
    let model = SurfaceModel::load(&args.model, None)?;
    let files = scan_files::read(&args.depth, &args.reflectance, &args.meta)?;
    if !(args.bilateral_sigma_px.is_finite() && args.bilateral_sigma_px > 0.0) {
        anyhow::bail!("--bilateral-sigma-px {} must be a positive number", args.bilateral_sigma_px);
    }
    let options = QualityOptions { footprint_m2: args.footprint_mm2 * 1e-6, bilateral_sigma_px: args.bilateral_sigma_px, ..QualityOptions::default() };
    let map = check_surface(&model, &files.as_scan(), &options)?;
    let cloud = match files.world_from_camera {
        Some(t) => files.cloud_in_camera.transformed(&t),
        None => files.cloud_in_camera.clone(),
    };
    let summary = serde_json::json!({
        "step": model.step,
        "desired_fraction": map.desired_fraction(),
        "footprint": map.footprint,
        "frame": if files.world_from_camera.is_some() { "world" } else { "camera_optical" },
    });
    let text = serde_json::to_string_pretty(&summary)?;
    let names = ["p_desired.npy", "label.png", "label_filtered.png", "quality.png", "quality.ply", "summary.json"];
    // All six appear together or none does.
    gfs::io::write_together(&args.out, &names, |dir| {
        gfs::io::npy::write_image(&dir.join(names[0]), &map.p_desired)?;
        gfs::io::png16::write_u8(&dir.join(names[1]), &map.label)?;
        gfs::io::png16::write_u8(&dir.join(names[2]), &map.label_filtered)?;
        gfs::io::png16::write_rgb8(&dir.join(names[3]), &map.to_rgb())?;
        gfs::io::ply::write_binary(&dir.join(names[4]), &map.to_point_cloud(&cloud))?;
        gfs::io::write_atomic(&dir.join(names[5]), |w| std::io::Write::write_all(w, text.as_bytes()))
    })?;
    println!("{text}");
    Ok(())
}
