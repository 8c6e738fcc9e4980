//! `gfs features`: per-pixel features of a scan (NPY + JSON names), or areal features of
//! an unorganized PLY cloud (CSV).

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use gfs::features::cloud::{cloud_areal_features, write_csv};
use gfs::features::{Method, compute_features};

use crate::scan_files::{self, parse_length_m};

/// Arguments of `gfs features`.
#[derive(Args)]
pub struct FeaturesArgs {
    /// Depth image (NPY f32, metres along the optical axis, NaN invalid).
    #[arg(long, requires_all = ["reflectance", "meta"], conflicts_with = "cloud")]
    depth: Option<PathBuf>,
    /// Reflectance image aligned with the depth (NPY f32).
    #[arg(long)]
    reflectance: Option<PathBuf>,
    /// Camera metadata (meta.json: intrinsics, optional pose).
    #[arg(long)]
    meta: Option<PathBuf>,
    /// An unorganized point cloud (PLY, binary or ASCII, float or double x y z).
    #[arg(long)]
    cloud: Option<PathBuf>,
    /// Search radius: metres, or with a unit (15mm).
    #[arg(long, value_parser = parse_length_m)]
    radius: f64,
    /// Neighbourhood method (an unorganized cloud has only exact).
    #[arg(long, value_enum, default_value = "fast")]
    method: MethodArg,
    /// Output: F.npy (with F.json naming the features) for a scan, F.csv for a cloud.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Exact,
    Fast,
}

/// Runs `gfs features`.
pub fn run(args: FeaturesArgs) -> anyhow::Result<()> {
    let method = match args.method {
        MethodArg::Exact => Method::Exact,
        MethodArg::Fast => Method::Fast,
    };
    if let Some(cloud_path) = &args.cloud {
        if method != Method::Exact {
            bail!("--cloud needs --method exact: an unorganized cloud has no image windows");
        }
        let cloud = gfs::io::ply::read(cloud_path)?;
        if cloud.points.is_empty() {
            bail!("cloud {} has no points", cloud_path.display());
        }
        let points: Vec<[f64; 3]> = cloud.points.iter().map(|p| [p.x, p.y, p.z]).collect();
        if let Some(i) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            bail!("cloud {} point {i} has a non-finite coordinate", cloud_path.display());
        }
        let features = cloud_areal_features(&points, args.radius);
        gfs::io::write_atomic(&args.out, |w| write_csv(w, &features))?;
        return Ok(());
    }
    let (Some(depth), Some(reflectance), Some(meta)) = (&args.depth, &args.reflectance, &args.meta) else {
        bail!("give either --depth, --reflectance and --meta, or --cloud");
    };
    let files = scan_files::read(depth, reflectance, meta)?;
    let image = compute_features(&files.as_scan(), &[args.radius], method)?.remove(0);
    gfs::io::npy::write_f32_3d(&args.out, image.height, image.width, image.channels(), &image.data)?;
    let names = serde_json::json!({
        "features": image.names,
        "radius_m": image.radius_m,
        "method": image.method,
        "shape": [image.height, image.width, image.channels()],
        "normal_frame": if files.world_from_camera.is_some() { "world" } else { "camera_optical" },
    });
    let json_path = args.out.with_extension("json");
    let text = serde_json::to_string_pretty(&names)?;
    gfs::io::write_atomic(&json_path, |w| std::io::Write::write_all(w, text.as_bytes()))
        .with_context(|| format!("writing {}", json_path.display()))?;
    Ok(())
}
