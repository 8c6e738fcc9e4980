//! Tool paths over surfaces: serpentine raster passes over a rectangular patch at a stand-off,
//! over the whole patch or a sub-region of it, and their planning into a trajectory.
//!
//! The patch frame has its origin at the patch centre, z along the surface normal (out of the
//! material, towards the tool) and x along the passes. The TCP keeps one orientation over the
//! whole raster: z = -patch z (pointing at the surface), x = patch x, so the wrist does not
//! turn at the turnarounds. Lines are spread evenly across the region, at most
//! `line_spacing_m` apart and half a spacing in from its edges; every pass runs `run_up_m`
//! beyond the region on both ends so that the tool moves at constant speed over the region
//! (accelerations happen outside it).
//!
//! [`follow_surface`] bends a raster onto a curved surface: each pass becomes one move
//! through poses a few millimetres apart that keep the stand-off along the surface's normal
//! and point the tool along it, as a spray nozzle is held square to a relief.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use crate::motion::{MotionError, SegmentRole, TrajectoryBuilder};

/// Errors of raster construction.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PathError {
    /// A parameter is out of its valid range.
    #[error("{name} is {value}, expected {expected}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The value.
        value: f64,
        /// The valid range.
        expected: &'static str,
    },
    /// The region does not overlap the patch.
    #[error("region x [{min_x_m}, {max_x_m}] m, y [{min_y_m}, {max_y_m}] m does not overlap the patch of {size_x_m} m x {size_y_m} m")]
    EmptyRegion {
        /// Region bounds.
        min_x_m: f64,
        /// Region bounds.
        max_x_m: f64,
        /// Region bounds.
        min_y_m: f64,
        /// Region bounds.
        max_y_m: f64,
        /// Patch size.
        size_x_m: f64,
        /// Patch size.
        size_y_m: f64,
    },
    /// A pass bent onto a surface turns back: the surface curves more tightly than the
    /// stand-off along its normals (a concave radius below the stand-off).
    #[error("the tool's poses along the surface normals fold back at {position_m:?} m: the surface curves more tightly than the {standoff_m} m stand-off (smooth it more)")]
    Folds {
        /// TCP position where the pass turns back.
        position_m: [f64; 3],
        /// The stand-off.
        standoff_m: f64,
    },
}

/// A rectangular surface patch and how to raster it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RasterSpec {
    /// Patch frame in the base frame (see the module docs).
    pub base_from_patch: Isometry3<f64>,
    /// Patch extent along patch x (m).
    pub size_x_m: f64,
    /// Patch extent along patch y (m).
    pub size_y_m: f64,
    /// Distance from the surface to the TCP along the normal (m).
    pub standoff_m: f64,
    /// Largest distance between neighbouring passes (m).
    pub line_spacing_m: f64,
    /// Extra travel beyond the region at both ends of each pass (m).
    pub run_up_m: f64,
}

/// A rectangle in patch coordinates (m), e.g. an area the GFS asks to re-spray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatchRegion {
    /// Lower x bound.
    pub min_x_m: f64,
    /// Upper x bound.
    pub max_x_m: f64,
    /// Lower y bound.
    pub min_y_m: f64,
    /// Upper y bound.
    pub max_y_m: f64,
}

/// One pass: TCP poses at its two ends (`base_from_tcp`) and, on a curved surface, between.
#[derive(Clone, Debug, PartialEq)]
pub struct Pass {
    /// Start of the pass (including the run-up).
    pub start: Isometry3<f64>,
    /// Poses the pass runs through between its ends, in order (none on a plane).
    pub via: Vec<Isometry3<f64>>,
    /// End of the pass (including the run-up).
    pub end: Isometry3<f64>,
}

/// Serpentine passes in execution order.
#[derive(Clone, Debug, PartialEq)]
pub struct RasterPath {
    /// The passes; pass i + 1 starts beside the end of pass i.
    pub passes: Vec<Pass>,
    /// Distance along the TCP's z axis of the point that moves at the passes' speed: 0 on a
    /// plane, where the TCP and the point it works move alike; the stand-off on a bent
    /// raster, where the worked point keeps the speed and the TCP swings faster over
    /// convex parts and slower over concave ones.
    pub speed_point_m: f64,
}

/// Builds the serpentine raster over the patch, or over `region` clipped to the patch.
pub fn raster(spec: &RasterSpec, region: Option<&PatchRegion>) -> Result<RasterPath, PathError> {
    positive("size_x_m", spec.size_x_m)?;
    positive("size_y_m", spec.size_y_m)?;
    positive("line_spacing_m", spec.line_spacing_m)?;
    non_negative("standoff_m", spec.standoff_m)?;
    non_negative("run_up_m", spec.run_up_m)?;
    let (half_x, half_y) = (spec.size_x_m / 2.0, spec.size_y_m / 2.0);
    let whole = PatchRegion { min_x_m: -half_x, max_x_m: half_x, min_y_m: -half_y, max_y_m: half_y };
    let r = region.unwrap_or(&whole);
    for (name, value) in [("region.min_x_m", r.min_x_m), ("region.max_x_m", r.max_x_m), ("region.min_y_m", r.min_y_m), ("region.max_y_m", r.max_y_m)] {
        if !value.is_finite() {
            return Err(PathError::InvalidParameter { name, value, expected: "a finite number" });
        }
    }
    let (x0, x1) = (r.min_x_m.max(-half_x), r.max_x_m.min(half_x));
    let (y0, y1) = (r.min_y_m.max(-half_y), r.max_y_m.min(half_y));
    if x0 >= x1 || y0 >= y1 {
        return Err(PathError::EmptyRegion {
            min_x_m: r.min_x_m,
            max_x_m: r.max_x_m,
            min_y_m: r.min_y_m,
            max_y_m: r.max_y_m,
            size_x_m: spec.size_x_m,
            size_y_m: spec.size_y_m,
        });
    }
    let lines = ((y1 - y0) / spec.line_spacing_m).ceil().max(1.0) as usize;
    let spacing = (y1 - y0) / lines as f64;
    // TCP orientation in the patch frame: x along the passes, z into the surface.
    let patch_from_tcp_rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        Matrix3::from_columns(&[Vector3::x(), -Vector3::y(), -Vector3::z()]),
    ));
    let pose = |x: f64, y: f64| {
        spec.base_from_patch
            * Isometry3::from_parts(Translation3::new(x, y, spec.standoff_m), patch_from_tcp_rotation)
    };
    let (start_x, end_x) = (x0 - spec.run_up_m, x1 + spec.run_up_m);
    let passes = (0..lines)
        .map(|i| {
            let y = y0 + (i as f64 + 0.5) * spacing;
            let (a, b) = if i % 2 == 0 { (start_x, end_x) } else { (end_x, start_x) };
            Pass { start: pose(a, y), via: Vec::new(), end: pose(b, y) }
        })
        .collect();
    Ok(RasterPath { passes, speed_point_m: 0.0 })
}

/// Bends a raster onto a surface. Every pass is sampled at most `step_m` apart along its
/// planar line; at each sample the surface point below it, `(x, y, z)` with `z` and the
/// upward unit normal `n` from `surface(x, y)` (base frame), gets the TCP at `standoff_m`
/// along `n`, its z axis along `-n` and its x axis the planar pose's, made square to `n`.
/// So the tool keeps its stand-off and meets the surface square wherever the surface is
/// smooth on the scale of `step_m`; `surface` should be smoothed to the scale the tool can
/// follow (a spray footprint, not a texture). The passes run at their speed where the tool
/// works, on the surface ([`RasterPath::speed_point_m`]).
pub fn follow_surface(
    path: &RasterPath,
    standoff_m: f64,
    step_m: f64,
    surface: impl Fn(f64, f64) -> (f64, Vector3<f64>),
) -> Result<RasterPath, PathError> {
    non_negative("standoff_m", standoff_m)?;
    positive("step_m", step_m)?;
    let on_surface = |planar: &Isometry3<f64>, p: Vector3<f64>| -> Result<Isometry3<f64>, PathError> {
        let (z, n) = surface(p.x, p.y);
        let unit = n.norm();
        if !(z.is_finite() && unit.is_finite() && n.z > 0.0) {
            return Err(PathError::InvalidParameter { name: "surface normal z", value: n.z / unit, expected: "a finite upward normal" });
        }
        let n = n / unit;
        let axis = -n;
        let along = planar.rotation * Vector3::x();
        let x = (along - n * along.dot(&n)).normalize();
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, axis.cross(&x), axis])));
        Ok(Isometry3::from_parts(Translation3::from(Vector3::new(p.x, p.y, z) + n * standoff_m), rotation))
    };
    let passes = path
        .passes
        .iter()
        .map(|pass| {
            let (a, b) = (pass.start.translation.vector, pass.end.translation.vector);
            let samples = ((b - a).norm() / step_m).ceil().max(1.0) as usize;
            let mut poses = (0..=samples)
                .map(|k| on_surface(&pass.start, a.lerp(&b, k as f64 / samples as f64)))
                .collect::<Result<Vec<_>, _>>()?;
            // Where the relief curves more tightly than the stand-off, the poses along its
            // normals fold back on themselves: the path cannot follow it.
            let along = b - a;
            if let Some(k) = poses.windows(2).position(|w| (w[1].translation.vector - w[0].translation.vector).dot(&along) <= 0.0) {
                let at = poses[k].translation.vector;
                return Err(PathError::Folds { position_m: [at.x, at.y, at.z], standoff_m });
            }
            let end = poses.pop().expect("a pass has two ends");
            let start = poses.remove(0);
            Ok(Pass { start, via: poses, end })
        })
        .collect::<Result<Vec<_>, PathError>>()?;
    Ok(RasterPath { passes, speed_point_m: standoff_m })
}

/// Appends a raster to a trajectory: a joint move to `approach_m` above the first pass, a
/// linear approach, the passes (each one move through its poses) and turnarounds as linear
/// moves at `speed_m_per_s`, and a linear retract of `approach_m` after the last pass.
pub fn plan_raster(
    builder: &mut TrajectoryBuilder,
    path: &RasterPath,
    speed_m_per_s: f64,
    approach_m: f64,
) -> Result<(), MotionError> {
    if !(approach_m.is_finite() && approach_m >= 0.0) {
        return Err(MotionError::InvalidParameter { name: "approach_m", value: approach_m, expected: "finite and >= 0" });
    }
    let (Some(first), Some(last)) = (path.passes.first(), path.passes.last()) else {
        return Ok(());
    };
    // Backing off along -z of the TCP moves away from the surface.
    let back_off = Isometry3::translation(0.0, 0.0, -approach_m);
    builder.joint_move_to_pose(&(first.start * back_off), SegmentRole::Approach)?;
    builder.linear_move(&first.start, speed_m_per_s, SegmentRole::Approach)?;
    for (i, pass) in path.passes.iter().enumerate() {
        let through: Vec<Isometry3<f64>> = pass.via.iter().chain(std::iter::once(&pass.end)).copied().collect();
        builder.path_move(&through, speed_m_per_s, path.speed_point_m, SegmentRole::Pass(i))?;
        if let Some(next) = path.passes.get(i + 1) {
            builder.linear_move(&next.start, speed_m_per_s, SegmentRole::Turnaround)?;
        }
    }
    builder.linear_move(&(last.end * back_off), speed_m_per_s, SegmentRole::Retract)?;
    Ok(())
}

fn positive(name: &'static str, value: f64) -> Result<(), PathError> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(PathError::InvalidParameter { name, value, expected: "finite and > 0" }) }
}

fn non_negative(name: &'static str, value: f64) -> Result<(), PathError> {
    if value.is_finite() && value >= 0.0 { Ok(()) } else { Err(PathError::InvalidParameter { name, value, expected: "finite and >= 0" }) }
}
