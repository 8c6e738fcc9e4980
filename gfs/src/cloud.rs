//! Organized point clouds: one 3D point per pixel of a depth image, NaN where invalid.

use nalgebra::{Isometry3, Point3};

use crate::camera::{Intrinsics, NormalisedGrid};
use crate::image::Image;

/// Why a cloud could not be built.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CloudError {
    /// The depth image does not match the intrinsics.
    #[error("depth image is {depth:?} pixels but the intrinsics are for {intrinsics:?} (width, height)")]
    SizeMismatch {
        /// Depth image size.
        depth: (usize, usize),
        /// Intrinsics size.
        intrinsics: (usize, usize),
    },
}

/// A point per pixel, row-major like the image it came from; invalid pixels are NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct OrganizedCloud {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Points, row-major; NaN coordinates where the pixel has no valid depth.
    pub points: Vec<Point3<f32>>,
}

impl OrganizedCloud {
    /// Unprojects a depth image (metres along the optical axis, NaN invalid) into the
    /// camera optical frame.
    pub fn from_depth(depth: &Image<f32>, intrinsics: &Intrinsics) -> Result<Self, CloudError> {
        Self::check_size(depth, (intrinsics.width, intrinsics.height))?;
        Self::from_depth_on(depth, &intrinsics.normalised_grid())
    }

    /// [`from_depth`](Self::from_depth) with the lens's grid computed once by the caller:
    /// for many images of one camera.
    pub fn from_depth_on(depth: &Image<f32>, grid: &NormalisedGrid) -> Result<Self, CloudError> {
        Self::check_size(depth, (grid.width, grid.height))?;
        let points = depth
            .data
            .iter()
            .zip(grid)
            .map(|(&z, &[nx, ny])| {
                if z.is_finite() {
                    Point3::new(nx * z, ny * z, z)
                } else {
                    Point3::new(f32::NAN, f32::NAN, f32::NAN)
                }
            })
            .collect();
        Ok(Self {
            width: depth.width,
            height: depth.height,
            points,
        })
    }

    fn check_size(depth: &Image<f32>, lens: (usize, usize)) -> Result<(), CloudError> {
        if (depth.width, depth.height) != lens {
            return Err(CloudError::SizeMismatch {
                depth: (depth.width, depth.height),
                intrinsics: lens,
            });
        }
        Ok(())
    }

    /// The same cloud expressed in another frame: `target_from_source * point`.
    pub fn transformed(&self, target_from_source: &Isometry3<f64>) -> Self {
        let t = target_from_source.cast::<f32>();
        Self {
            width: self.width,
            height: self.height,
            points: self.points.iter().map(|p| t * p).collect(),
        }
    }

    /// Whether the point at index `i` is valid.
    pub fn is_valid(&self, i: usize) -> bool {
        self.points[i].x.is_finite()
    }

    /// Number of valid points.
    pub fn valid_count(&self) -> usize {
        self.points.iter().filter(|p| p.x.is_finite()).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::BrownConrady;

    #[test]
    fn plane_unprojects_to_constant_z_and_nan_stays_invalid() {
        let k = Intrinsics {
            width: 4,
            height: 3,
            fx: 100.0,
            fy: 100.0,
            cx: 1.5,
            cy: 1.0,
            distortion: BrownConrady::default(),
        };
        let mut depth = Image::filled(4, 3, 0.5f32);
        *depth.get_mut(0, 0) = f32::NAN;
        let cloud = OrganizedCloud::from_depth(&depth, &k).expect("sizes agree");
        assert_eq!(cloud.valid_count(), 11);
        let p = cloud.points[2 * 4 + 3];
        assert!((p.x - 0.0075).abs() < 1e-7 && (p.y - 0.005).abs() < 1e-7 && p.z == 0.5);
        let wrong = Image::filled(3, 3, 0.5f32);
        assert!(OrganizedCloud::from_depth(&wrong, &k).is_err());
    }
}
