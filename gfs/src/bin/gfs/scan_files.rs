//! Reading a scan from files: `depth.npy` (metres along the optical axis, f32, NaN
//! invalid), `reflectance.npy` (f32) and `meta.json` (ARCHITECTURE.md: intrinsics and,
//! from a simulator or a georeferenced capture, `pose` = world from camera optical).
//!
//! A training or classification *image* on disk is a directory holding these three
//! files under exactly these names.

use std::path::{Path, PathBuf};

use anyhow::Context;
use gfs::camera::Intrinsics;
use gfs::cloud::OrganizedCloud;
use gfs::features::SurfaceScanBuf;
use gfs::image::Image;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// Reads a scan from its three files.
pub fn read(depth: &Path, reflectance: &Path, meta: &Path) -> anyhow::Result<SurfaceScanBuf> {
    let depth_image: Image<f32> = gfs::io::npy::read_image(depth)?;
    let reflectance: Image<f32> = gfs::io::npy::read_image(reflectance)?;
    let intrinsics = Intrinsics::from_json_file(meta)?;
    let cloud = OrganizedCloud::from_depth(&depth_image, &intrinsics).with_context(|| format!("depth {}", depth.display()))?;
    let text = std::fs::read_to_string(meta).with_context(|| format!("cannot read {}", meta.display()))?;
    let value: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{} is not JSON", meta.display()))?;
    let world_from_camera = match value.get("pose") {
        None => None,
        Some(pose) => Some(parse_pose(pose).with_context(|| format!("key \"pose\" of {}", meta.display()))?),
    };
    Ok(SurfaceScanBuf { cloud_in_camera: cloud, reflectance, intrinsics, world_from_camera })
}

/// Reads the scan directory `dir` (`depth.npy`, `reflectance.npy`, `meta.json`).
pub fn read_dir(dir: &Path) -> anyhow::Result<SurfaceScanBuf> {
    read(&dir.join("depth.npy"), &dir.join("reflectance.npy"), &dir.join("meta.json")).with_context(|| format!("scan directory {}", dir.display()))
}

fn parse_pose(pose: &serde_json::Value) -> anyhow::Result<Isometry3<f64>> {
    let numbers = |key: &str, n: usize| -> anyhow::Result<Vec<f64>> {
        let v: Vec<f64> = pose
            .get(key)
            .and_then(|v| v.as_array())
            .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
            .unwrap_or_default();
        anyhow::ensure!(v.len() == n, "\"{key}\" must be a list of {n} numbers");
        Ok(v)
    };
    let t = numbers("position_m", 3)?;
    let q = numbers("quaternion_wxyz", 4)?;
    let quaternion = Quaternion::new(q[0], q[1], q[2], q[3]);
    anyhow::ensure!((quaternion.norm() - 1.0).abs() < 1e-6, "\"quaternion_wxyz\" has norm {}, not 1", quaternion.norm());
    Ok(Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_quaternion(quaternion)))
}

/// Parses a length: a bare number in metres, or with a unit (`15mm`, `0.015m`, `468um`).
pub fn parse_length_m(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let (number, scale) = if let Some(v) = t.strip_suffix("um") {
        (v, 1e-6)
    } else if let Some(v) = t.strip_suffix("mm") {
        (v, 1e-3)
    } else if let Some(v) = t.strip_suffix('m') {
        (v, 1.0)
    } else {
        (t, 1.0)
    };
    let value: f64 = number.trim().parse().map_err(|_| format!("{text:?} is not a length (metres, or with a unit: 15mm)"))?;
    if !(value.is_finite() && value > 0.0) {
        return Err(format!("{text:?} must be a positive length"));
    }
    Ok(value * scale)
}

/// Splits a comma-separated list of paths.
pub fn path_list(text: &str) -> Vec<PathBuf> {
    text.split(',').filter(|s| !s.trim().is_empty()).map(|s| PathBuf::from(s.trim())).collect()
}

/// The scans and their label images from `--images` and `--labels`: one label image per
/// scan, at least one of each.
pub fn scans_and_labels(images: &str, labels: &str) -> anyhow::Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    let (images, labels) = (path_list(images), path_list(labels));
    if images.is_empty() || images.len() != labels.len() {
        anyhow::bail!("--images lists {} scans and --labels {} label images: give one label image per scan", images.len(), labels.len());
    }
    Ok((images, labels))
}

/// Reads an 8-bit label image, PNG or NPY by extension.
pub fn read_labels(path: &Path) -> anyhow::Result<Image<u8>> {
    let is_npy = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    Ok(if is_npy { gfs::io::npy::read_image(path)? } else { gfs::io::png16::read_u8(path)? })
}
