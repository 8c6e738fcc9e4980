//! The design model: the target surface as a CAD export would give it to the GFS.
//!
//! The target after step I is the mould offset by the GFRC design thickness, after step III by
//! the GFRC plus the concrete thickness, both measured along the design's *thickness
//! direction*: the normal of the mould, or, with `normal_smoothing_m` set, the normal of the
//! mould smoothed by a Gaussian of that standard deviation. The second is for moulds whose
//! face carries a texture finer than the layer: the texture's own normal is no thickness
//! direction for a layer thicker than its wavelength (offsets along it fold over), and a
//! thickness gauge pushed square to the panel measures across the relief, not across every
//! grain of the texture (an assumption about the design convention, stated in the README).
//! On the heightfield the offset is applied vertically as `t / cos(slope)`, the exact offset
//! of a locally planar surface, with the cosine clamped at 0.3 (73 deg) so that the offset
//! stays a heightfield (a true normal offset folds over in valleys narrower than the
//! thickness). The true thickness that scenarios score is measured along the same direction
//! ([`DesignModel::thickness_cosines`]).
//!
//! The mesh is in the world frame, faces counter-clockwise seen from above, so normals point
//! away from the mould (ARCHITECTURE.md). Export with [`TriangleMesh::write_stl`] or
//! [`TriangleMesh::write_obj`].

use nalgebra::Point3;
use serde::Deserialize;

use crate::error::{ProcessError, check_range};
use crate::mesh_io::TriangleMesh;
use crate::mould::Mould;

/// Smallest slope cosine used for the vertical offset.
const MIN_COS: f32 = 0.3;

/// Which target surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DesignStage {
    /// Mould plus GFRC (the target checked after step I).
    Gfrc,
    /// Mould plus GFRC plus concrete (the target checked after step III).
    Total,
}

/// Design thickness per layer, metres (along the mould normal).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DesignModel {
    /// GFRC face layer thickness.
    pub gfrc_thickness_m: f64,
    /// Concrete back-up layer thickness.
    pub concrete_thickness_m: f64,
    /// Standard deviation of the Gaussian the mould is smoothed with before its normal is
    /// taken as the thickness direction, metres; 0 (the default) takes the mould's own normal.
    pub normal_smoothing_m: f64,
}

impl Default for DesignModel {
    /// GFRC face layers are typically 10 to 15 mm thick (PCI MNL-130, GRCA); assumed 12 mm
    /// GFRC and 25 mm concrete.
    fn default() -> Self {
        Self {
            gfrc_thickness_m: 0.012,
            concrete_thickness_m: 0.025,
            normal_smoothing_m: 0.0,
        }
    }
}

impl DesignModel {
    /// Checks the thicknesses.
    pub fn validate(&self) -> Result<(), ProcessError> {
        check_range("design.gfrc_thickness_m", self.gfrc_thickness_m, 1e-3, 0.1, "[0.001, 0.1] m")?;
        check_range("design.concrete_thickness_m", self.concrete_thickness_m, 0.0, 0.3, "[0, 0.3] m")?;
        check_range("design.normal_smoothing_m", self.normal_smoothing_m, 0.0, 0.5, "[0, 0.5] m")?;
        Ok(())
    }

    /// Design thickness of the stage (along the normal), metres.
    pub fn thickness_m(&self, stage: DesignStage) -> f64 {
        match stage {
            DesignStage::Gfrc => self.gfrc_thickness_m,
            DesignStage::Total => self.gfrc_thickness_m + self.concrete_thickness_m,
        }
    }

    /// At every cell, the cosine between the thickness direction and the vertical: a vertical
    /// thickness `h` is `h * cos` along the thickness direction.
    pub fn thickness_cosines(&self, mould: &Mould) -> Vec<f32> {
        let g = mould.grid();
        let smoothed;
        let h = if self.normal_smoothing_m > 0.0 {
            smoothed = mould.smoothed_height_m(self.normal_smoothing_m);
            &smoothed[..]
        } else {
            mould.height_m()
        };
        (0..g.len())
            .map(|i| {
                let (gx, gy) = g.gradient(h, i % g.nx, i / g.nx);
                1.0 / (1.0 + gx * gx + gy * gy).sqrt()
            })
            .collect()
    }

    /// Target surface height at every cell, metres above the grid datum.
    pub fn target_height_m(&self, mould: &Mould, stage: DesignStage) -> Vec<f32> {
        let t = self.thickness_m(stage) as f32;
        let cosines = self.thickness_cosines(mould);
        mould.height_m().iter().zip(&cosines).map(|(&h, &cos)| h + t / cos.max(MIN_COS)).collect()
    }

    /// The target surface as a triangle mesh sampled every `stride` cells (the last row and
    /// column are always included), world frame, normals away from the mould.
    pub fn mesh(&self, mould: &Mould, stage: DesignStage, stride: usize) -> Result<TriangleMesh, ProcessError> {
        self.validate()?;
        let g = mould.grid();
        if stride == 0 || stride >= g.nx.min(g.ny) {
            return Err(ProcessError::Parameter {
                name: "design.stride",
                value: stride as f64,
                valid: "1 to one less than the smaller grid dimension",
            });
        }
        let h = self.target_height_m(mould, stage);
        let axis = |n: usize| {
            let mut v: Vec<usize> = (0..n).step_by(stride).collect();
            if v.last() != Some(&(n - 1)) {
                v.push(n - 1);
            }
            v
        };
        let (xs, ys) = (axis(g.nx), axis(g.ny));
        let mut vertices = Vec::with_capacity(xs.len() * ys.len());
        for &iy in &ys {
            for &ix in &xs {
                vertices.push(Point3::new(g.x_m(ix), g.y_m(iy), g.origin_m.z + f64::from(h[iy * g.nx + ix])));
            }
        }
        let w = xs.len();
        let mut triangles = Vec::with_capacity(2 * (xs.len() - 1) * (ys.len() - 1));
        for r in 0..ys.len() - 1 {
            for c in 0..w - 1 {
                let (v00, v10, v01, v11) = (r * w + c, r * w + c + 1, (r + 1) * w + c, (r + 1) * w + c + 1);
                triangles.push([v00, v10, v11]);
                triangles.push([v00, v11, v01]);
            }
        }
        Ok(TriangleMesh { vertices, triangles })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridSpec;
    use crate::mesh_io::LengthUnit;
    use nalgebra::Vector3;

    #[test]
    fn flat_design_mesh_is_offset_and_faces_up() {
        let g = GridSpec::centred(Vector3::new(1.3, 0.0, 0.5), [0.1, 0.06], 0.001).expect("grid");
        let mould = Mould::flat(g);
        let d = DesignModel::default();
        let mesh = d.mesh(&mould, DesignStage::Total, 7).expect("mesh");
        for p in &mesh.vertices {
            assert!((p.z - (0.5 + 0.037)).abs() < 1e-6);
        }
        for t in 0..mesh.triangles.len() {
            assert!(mesh.triangle_normal(t).z > 0.999, "normal away from the mould");
        }
        let (lo, hi) = mesh.bounds();
        assert!((lo.x - g.x_m(0)).abs() < 1e-12 && (hi.y - g.y_m(g.ny - 1)).abs() < 1e-12);
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("design.stl");
        mesh.write_stl(&p).expect("write");
        let back = TriangleMesh::from_file(&p, LengthUnit::Metre).expect("read");
        assert_eq!(back.triangles.len(), mesh.triangles.len());
        assert!(d.mesh(&mould, DesignStage::Gfrc, 0).is_err());
    }

    #[test]
    fn sloped_mould_offset_is_normal_thickness() {
        let g = GridSpec::new(Vector3::zeros(), 0.001, 50, 20).expect("grid");
        let slope = 0.5f32; // 26.6 deg
        let heights = (0..g.len()).map(|i| slope * (i % g.nx) as f32 * 0.001).collect();
        let mould = Mould::from_heights(g, heights).expect("mould");
        let d = DesignModel::default();
        let target = d.target_height_m(&mould, DesignStage::Gfrc);
        let i = 10 * g.nx + 25;
        let vertical = target[i] - mould.height_m()[i];
        let normal = vertical / (1.0 + slope * slope).sqrt();
        assert!((f64::from(normal) - 0.012).abs() < 1e-6, "normal thickness {normal}");
    }

    #[test]
    fn smoothed_thickness_direction_follows_the_relief_not_the_texture() {
        // A 20 % ramp with a 4 mm, 25 mm-wavelength texture (slopes up to 45 deg) on it.
        let g = GridSpec::new(Vector3::zeros(), 0.001, 300, 40).expect("grid");
        let heights = (0..g.len())
            .map(|i| {
                let x = (i % g.nx) as f32 * 0.001;
                0.2 * x + 0.004 * (2.0 * std::f32::consts::PI * x / 0.025).sin()
            })
            .collect();
        let mould = Mould::from_heights(g, heights).expect("mould");
        let ramp_cos = 1.0 / (1.0f32 + 0.04).sqrt();
        let own = DesignModel::default();
        let smoothed = DesignModel { normal_smoothing_m: 0.02, ..DesignModel::default() };
        let (c_own, c_smooth) = (own.thickness_cosines(&mould), smoothed.thickness_cosines(&mould));
        let row: Vec<usize> = (80..220).map(|ix| 20 * g.nx + ix).collect();
        assert!(row.iter().any(|&i| c_own[i] < 0.75), "the texture's own normal tilts by up to 45 deg");
        for &i in &row {
            assert!((c_smooth[i] - ramp_cos).abs() < 1e-3, "cell {i}: {} vs the ramp's {ramp_cos}", c_smooth[i]);
        }
        // The target is the mould, texture included, raised by t / cos along the smoothed normal.
        let target = smoothed.target_height_m(&mould, DesignStage::Total);
        for &i in &row {
            let raised = target[i] - mould.height_m()[i];
            assert!((raised * c_smooth[i] - 0.037).abs() < 1e-6);
        }
        assert!(DesignModel { normal_smoothing_m: -0.01, ..DesignModel::default() }.validate().is_err());
    }
}
