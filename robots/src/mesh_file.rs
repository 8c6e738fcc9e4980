//! Collision meshes read from their files into the convex hull the checks use
//! ([`ConvexHull`]): STL (binary or ASCII) and Wavefront OBJ. Other formats are refused by
//! name; COLLADA (`.dae`), which ROS packages use mostly for their visual meshes, would need
//! its own reader.

use std::path::Path;

use nalgebra::{Point3, Vector3};

use crate::geometry::ConvexHull;

/// The convex hull of the mesh in `path`, its vertices scaled by `scale` along x, y, z; the
/// error says what is wrong with the file (the caller names it).
pub(crate) fn read_hull(path: &Path, scale: &Vector3<f64>) -> Result<ConvexHull, String> {
    let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let vertices = match extension.as_deref() {
        Some("stl") => stl_vertices(path)?,
        Some("obj") => obj_vertices(path)?,
        _ => return Err("is not an STL or OBJ file (the collision meshes read); convert it, e.g. with meshlab or blender".to_owned()),
    };
    if vertices.is_empty() {
        return Err("has no vertices".to_owned());
    }
    let scaled: Vec<Point3<f64>> = vertices.iter().map(|p| Point3::from(p.coords.component_mul(scale))).collect();
    ConvexHull::of_points(&scaled).ok_or_else(|| {
        format!("{} vertices span no volume, or one is not finite: no convex hull to check", vertices.len())
    })
}

fn stl_vertices(path: &Path) -> Result<Vec<Point3<f64>>, String> {
    let mut file = std::fs::File::open(path).map_err(|e| format!("cannot be read: {e}"))?;
    let mesh = stl_io::read_stl(&mut file).map_err(|e| format!("is not a valid STL file: {e}"))?;
    Ok(mesh.vertices.iter().map(|v| Point3::new(f64::from(v.0[0]), f64::from(v.0[1]), f64::from(v.0[2]))).collect())
}

fn obj_vertices(path: &Path) -> Result<Vec<Point3<f64>>, String> {
    let (models, _materials) = tobj::load_obj(path, &tobj::LoadOptions::default()).map_err(|e| match e {
        tobj::LoadError::OpenFileFailed | tobj::LoadError::ReadError => format!("cannot be read: {e}"),
        other => format!("is not a valid OBJ file: {other}"),
    })?;
    Ok(models
        .iter()
        .flat_map(|m| m.mesh.positions.chunks_exact(3))
        .map(|c| Point3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])))
        .collect())
}
