//! Camera intrinsics: pinhole with Brown–Conrady lens distortion (OpenCV's model and
//! parameter order), read from the camera metadata JSON (see ARCHITECTURE.md).
//!
//! Pixel coordinates follow OpenCV: the centre of the top-left pixel is `(u, v) = (0, 0)`,
//! u to the right, v down. Points are in the camera optical frame (x right, y down, z forward).

use std::path::{Path, PathBuf};

use nalgebra::{Matrix2, Point2, Point3, Unit, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Why intrinsics could not be read or used.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// The file could not be read.
    #[error("cannot read camera intrinsics {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The JSON is malformed or misses a key.
    #[error("invalid camera intrinsics {origin}: {source}")]
    Json {
        /// The file, or `<string>`.
        origin: String,
        /// The parse error (names the key).
        source: serde_json::Error,
    },
    /// A value is out of range.
    #[error("invalid camera intrinsics {origin}: `{key}` is {value}, expected {valid}")]
    Value {
        /// The file, or `<string>`.
        origin: String,
        /// The key.
        key: &'static str,
        /// The offending value.
        value: f64,
        /// The valid range, in words.
        valid: &'static str,
    },
}

/// Brown–Conrady distortion coefficients in OpenCV order `[k1, k2, p1, p2, k3]`
/// (radial k1, k2, k3; tangential p1, p2), on normalised image coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(from = "[f64; 5]", into = "[f64; 5]")]
pub struct BrownConrady {
    /// Radial, r².
    pub k1: f64,
    /// Radial, r⁴.
    pub k2: f64,
    /// Tangential.
    pub p1: f64,
    /// Tangential.
    pub p2: f64,
    /// Radial, r⁶.
    pub k3: f64,
}

impl From<[f64; 5]> for BrownConrady {
    fn from([k1, k2, p1, p2, k3]: [f64; 5]) -> Self {
        Self { k1, k2, p1, p2, k3 }
    }
}

impl From<BrownConrady> for [f64; 5] {
    fn from(d: BrownConrady) -> Self {
        [d.k1, d.k2, d.p1, d.p2, d.k3]
    }
}

impl BrownConrady {
    /// Distorts normalised coordinates `(x, y) = (X/Z, Y/Z)`.
    pub fn distort(&self, p: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Jacobian of [`Self::distort`] with respect to `(x, y)`.
    fn distort_jacobian(&self, p: Vector2<f64>) -> Matrix2<f64> {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d(radial)/d(r2)
        let dradial = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let dxdx = radial + 2.0 * x * x * dradial + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let dxdy = 2.0 * x * y * dradial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dydx = 2.0 * x * y * dradial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dydy = radial + 2.0 * y * y * dradial + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        Matrix2::new(dxdx, dxdy, dydx, dydy)
    }

    /// Inverts [`Self::distort`] by Newton's method; `None` if it does not converge
    /// (a point far outside the lens's valid field).
    pub fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        let mut p = distorted;
        for _ in 0..30 {
            let residual = self.distort(p) - distorted;
            if residual.norm() < 1e-14 {
                return Some(p);
            }
            let step = self.distort_jacobian(p).try_inverse()? * residual;
            p -= step;
        }
        (self.distort(p) - distorted).norm().lt(&1e-10).then_some(p)
    }
}

/// Pinhole intrinsics with Brown–Conrady distortion, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// Lens distortion `[k1, k2, p1, p2, k3]`.
    pub distortion: BrownConrady,
}

impl Intrinsics {
    /// Reads intrinsics from a camera metadata JSON file (extra keys are allowed: the same
    /// file carries mode, exposure and pose).
    pub fn from_json_file(path: impl AsRef<Path>) -> Result<Self, CameraError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| CameraError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Reads intrinsics from a JSON string.
    pub fn from_json_str(text: &str) -> Result<Self, CameraError> {
        Self::parse(text, "<string>")
    }

    fn parse(text: &str, origin: &str) -> Result<Self, CameraError> {
        let intrinsics: Self = serde_json::from_str(text).map_err(|source| CameraError::Json {
            origin: origin.to_owned(),
            source,
        })?;
        intrinsics.validate(origin)?;
        Ok(intrinsics)
    }

    /// Checks that every value is usable; `origin` names the source in errors.
    pub fn validate(&self, origin: &str) -> Result<(), CameraError> {
        let bad = |key, value: f64, valid| CameraError::Value {
            origin: origin.to_owned(),
            key,
            value,
            valid,
        };
        for (key, value) in [("width", self.width), ("height", self.height)] {
            if value == 0 {
                return Err(bad(key, 0.0, "a positive number of pixels"));
            }
        }
        for (key, value) in [("fx", self.fx), ("fy", self.fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(key, value, "a positive focal length in pixels"));
            }
        }
        for (key, value) in [("cx", self.cx), ("cy", self.cy)] {
            if !value.is_finite() {
                return Err(bad(key, value, "a finite principal point in pixels"));
            }
        }
        let coeffs: [f64; 5] = self.distortion.into();
        if let Some(value) = coeffs.iter().find(|c| !c.is_finite()) {
            return Err(bad("distortion", *value, "finite coefficients"));
        }
        Ok(())
    }

    /// Projects a point in the camera optical frame to a (distorted) pixel; `None` behind
    /// the camera.
    pub fn project(&self, point_in_camera: &Point3<f64>) -> Option<Point2<f64>> {
        if point_in_camera.z <= 0.0 {
            return None;
        }
        let normalised = Vector2::new(
            point_in_camera.x / point_in_camera.z,
            point_in_camera.y / point_in_camera.z,
        );
        let d = self.distortion.distort(normalised);
        Some(Point2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy))
    }

    /// The undistorted normalised image coordinates `(X/Z, Y/Z)` of pixel `(u, v)`;
    /// `None` where the distortion model cannot be inverted.
    pub fn undistort_pixel(&self, u: f64, v: f64) -> Option<Vector2<f64>> {
        let distorted = Vector2::new((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        self.distortion.undistort(distorted)
    }

    /// The point at depth `depth_z_m` (along the optical axis) seen by pixel `(u, v)`.
    pub fn unproject(&self, u: f64, v: f64, depth_z_m: f64) -> Option<Point3<f64>> {
        let n = self.undistort_pixel(u, v)?;
        Some(Point3::new(n.x * depth_z_m, n.y * depth_z_m, depth_z_m))
    }

    /// The unit viewing ray of pixel `(u, v)` in the camera optical frame.
    pub fn pixel_ray(&self, u: f64, v: f64) -> Option<Unit<Vector3<f64>>> {
        let n = self.undistort_pixel(u, v)?;
        Some(Unit::new_normalize(Vector3::new(n.x, n.y, 1.0)))
    }

    /// The undistorted normalised coordinates of every pixel, computed once per lens so
    /// that unprojecting a whole image is a multiply per pixel (rows in parallel).
    pub fn normalised_grid(&self) -> NormalisedGrid {
        use rayon::prelude::*;
        let coords = (0..self.height)
            .into_par_iter()
            .flat_map_iter(|v| {
                (0..self.width).map(move |u| match self.undistort_pixel(u as f64, v as f64) {
                    Some(n) => [n.x as f32, n.y as f32],
                    None => [f32::NAN; 2],
                })
            })
            .collect();
        NormalisedGrid {
            width: self.width,
            height: self.height,
            coords,
        }
    }
}

/// The undistorted normalised image coordinates `(X/Z, Y/Z)` of every pixel of a lens,
/// row-major; NaN where the distortion cannot be inverted. Iterating it (or indexing it, as
/// a slice) gives the pixels in order.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalisedGrid {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width x height` coordinates, row-major.
    pub coords: Vec<[f32; 2]>,
}

impl std::ops::Deref for NormalisedGrid {
    type Target = [[f32; 2]];
    fn deref(&self) -> &Self::Target {
        &self.coords
    }
}

impl<'a> IntoIterator for &'a NormalisedGrid {
    type Item = &'a [f32; 2];
    type IntoIter = std::slice::Iter<'a, [f32; 2]>;
    fn into_iter(self) -> Self::IntoIter {
        self.coords.iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const META: &str = r#"{"width": 640, "height": 480, "fx": 466.0, "fy": 467.0,
        "cx": 319.2, "cy": 241.7, "distortion": [-0.12, 0.05, 0.0007, -0.0004, -0.01],
        "mode": "1250mm", "frames": 30}"#;

    #[test]
    fn reads_flat_meta_json_with_extra_keys() {
        let k = Intrinsics::from_json_str(META).expect("valid");
        assert_eq!((k.width, k.height), (640, 480));
        assert_eq!(k.distortion.k3, -0.01);
    }

    #[test]
    fn project_unproject_round_trip_over_the_image() {
        let k = Intrinsics::from_json_str(META).expect("valid");
        for &(u, v) in &[(0.0, 0.0), (639.0, 479.0), (320.0, 240.0), (12.5, 400.25)] {
            let p = k.unproject(u, v, 0.4).expect("invertible");
            assert!((p.z - 0.4).abs() < 1e-15);
            let back = k.project(&p).expect("in front");
            assert!((back.x - u).abs() < 1e-9 && (back.y - v).abs() < 1e-9, "{back:?}");
        }
    }

    #[test]
    fn errors_name_the_key() {
        let err = Intrinsics::from_json_str(&META.replace("466.0", "-1.0")).expect_err("bad fx");
        assert!(err.to_string().contains("`fx`"), "{err}");
        let err = Intrinsics::from_json_str(r#"{"width": 640}"#).expect_err("missing keys");
        assert!(err.to_string().contains("height"), "{err}");
    }
}
