//! Profile (ISO 4287 style) features of a neighbourhood: the roughness parameters of the
//! residual heights left when the neighbourhood's form is removed, computed by the same
//! [`ResidualMoments`] as `gfs roughness`.
//!
//! Heights are measured along the normal `n` of the neighbourhood's least-squares plane
//! (centroid `c`): `h = n · (q − c)`, at in-plane coordinates `(u, v)`. The form is the
//! least-squares second-order polynomial `h ≈ a + b u + c v + d u² + e uv + f v²` of those
//! heights (the F-operator of ISO 25178-2 with a polynomial of order 2, as profilometer
//! software removes form before computing roughness): without it, the curvature of a
//! moulded relief reads as roughness (a 15 mm neighbourhood on a bump of 60 mm radius of
//! curvature deviates from its plane by about 0.5 mm RMS, as much as a rough GFRC finish).
//! Where the points do not determine a second-order form (fewer than six, or all on a
//! line), the plane is the form. `RΔq` is the RMS slope between horizontally adjacent
//! pixels that are both in the neighbourhood: the residual difference over their distance
//! along the plane.

use nalgebra::{Matrix6, Vector6};

use crate::roughness::ResidualMoments;

/// Number of profile features.
pub const PROFILE_COUNT: usize = 8;

/// Names of the profile features (heights in metres, `rsk`, `rku`, `rdq` dimensionless).
pub const PROFILE_NAMES: [&str; PROFILE_COUNT] = ["ra", "rq", "rsk", "rku", "rp", "rv", "rz", "rdq"];

/// A point in the plane's frame: in-plane coordinates and height, metres.
#[derive(Clone, Copy)]
struct Local {
    u: f64,
    v: f64,
    h: f64,
}

/// Collects a neighbourhood's points and adjacent pairs in the frame of its plane, then
/// removes the form and computes the roughness of the residuals.
pub struct FormProfile {
    normal: [f64; 3],
    axes: [[f64; 3]; 2],
    centroid: [f64; 3],
    points: Vec<Local>,
    pairs: Vec<(Local, Local)>,
}

impl FormProfile {
    /// The frame of the plane through `centroid` with unit `normal`.
    pub fn new(normal: [f64; 3], centroid: [f64; 3]) -> Self {
        let n = nalgebra::Vector3::from(normal);
        // Any unit vector square to the normal, then the third axis.
        let seed = if n.x.abs() < 0.9 { nalgebra::Vector3::x() } else { nalgebra::Vector3::y() };
        let a = n.cross(&seed).normalize();
        let b = n.cross(&a);
        Self {
            normal,
            axes: [a.into(), b.into()],
            centroid,
            points: Vec::new(),
            pairs: Vec::new(),
        }
    }

    fn local(&self, q: [f64; 3]) -> Local {
        let d = [q[0] - self.centroid[0], q[1] - self.centroid[1], q[2] - self.centroid[2]];
        let dot = |a: [f64; 3]| a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
        Local { u: dot(self.axes[0]), v: dot(self.axes[1]), h: dot(self.normal) }
    }

    /// Adds a neighbourhood point.
    #[inline]
    pub fn add_point(&mut self, q: [f64; 3]) {
        let p = self.local(q);
        self.points.push(p);
    }

    /// Adds the slope between `q` and its right-hand neighbour `r` (both in the
    /// neighbourhood). Pairs closer than 1e-12 m along the plane are skipped.
    #[inline]
    pub fn add_pair(&mut self, q: [f64; 3], r: [f64; 3]) {
        let pair = (self.local(q), self.local(r));
        self.pairs.push(pair);
    }

    /// The second-order form's coefficients, `None` where the points do not determine it.
    fn quadric(&self) -> Option<Vector6<f64>> {
        if self.points.len() < 6 {
            return None;
        }
        // Coordinates scaled by the neighbourhood's extent keep the normal equations
        // well conditioned at millimetre scales.
        let scale = self.points.iter().map(|p| p.u.abs().max(p.v.abs())).fold(0.0, f64::max);
        if scale <= 0.0 {
            return None;
        }
        let mut ata = Matrix6::zeros();
        let mut atb = Vector6::zeros();
        for p in &self.points {
            let x = basis(p.u / scale, p.v / scale);
            ata += x * x.transpose();
            atb += x * p.h;
        }
        let c = ata.cholesky()?.solve(&atb);
        // Back to metres: the coefficients of u, v and of the squares carry the scale.
        let s2 = scale * scale;
        Some(Vector6::new(c[0], c[1] / scale, c[2] / scale, c[3] / s2, c[4] / s2, c[5] / s2))
    }

    /// The features in the order of [`PROFILE_NAMES`]; `radius_m` is the length scale
    /// below which a neighbourhood counts as flat.
    pub fn features(&self, radius_m: f64) -> [f64; PROFILE_COUNT] {
        let form = self.quadric();
        let residual = |p: &Local| match &form {
            Some(c) => p.h - basis(p.u, p.v).dot(c),
            None => p.h,
        };
        let mut moments = ResidualMoments::new();
        for p in &self.points {
            moments.add_height(residual(p));
        }
        for (q, r) in &self.pairs {
            let along2 = (r.u - q.u).powi(2) + (r.v - q.v).powi(2);
            if along2 > 1e-24 {
                moments.add_slope((residual(r) - residual(q)) / along2.sqrt());
            }
        }
        match moments.parameters(radius_m) {
            Some(p) => [p.ra_m, p.rq_m, p.rsk, p.rku, p.rp_m, p.rv_m, p.rz_m, p.rdq],
            None => [f64::NAN; PROFILE_COUNT],
        }
    }
}

/// The monomials of the second-order form at `(u, v)`.
fn basis(u: f64, v: f64) -> Vector6<f64> {
    Vector6::new(1.0, u, v, u * u, u * v, v * v)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points of `z = height(x, y)` on a 21 × 21 grid of 1 mm over a horizontal plane.
    fn profile(height: impl Fn(f64, f64) -> f64) -> FormProfile {
        let mut p = FormProfile::new([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]);
        for iy in -10..=10 {
            for ix in -10..=10 {
                let (x, y) = (f64::from(ix) * 1e-3, f64::from(iy) * 1e-3);
                p.add_point([x, y, height(x, y)]);
                if ix < 10 {
                    p.add_pair([x, y, height(x, y)], [x + 1e-3, y, height(x + 1e-3, y)]);
                }
            }
        }
        p
    }

    #[test]
    fn the_curvature_of_the_form_is_not_roughness() {
        // A bump of 60 mm radius of curvature: 0.8 mm of sag over the window, no roughness.
        let curved = profile(|x, y| -(x * x + y * y) / (2.0 * 0.06));
        let [ra, rq, .., rdq] = curved.features(0.01);
        assert!(rq < 1e-12 && ra < 1e-12 && rdq < 1e-9, "a pure quadric leaves no residual: rq {rq}, rdq {rdq}");
    }

    #[test]
    fn roughness_on_a_curved_form_is_that_of_the_texture() {
        // A 4 mm-period ripple of 0.1 mm amplitude (Rq 0.0707 mm at 1 mm samples) on the same bump.
        let ripple = |x: f64| 1e-4 * (std::f64::consts::TAU * x / 4e-3).sin();
        let flat = profile(|x, _| ripple(x)).features(0.01);
        let curved = profile(|x, y| ripple(x) - (x * x + y * y) / (2.0 * 0.06)).features(0.01);
        assert!((flat[1] - 7.07e-5).abs() < 0.5e-5, "flat rq {}", flat[1]);
        assert!((curved[1] - flat[1]).abs() < 0.03 * flat[1], "curved rq {} vs flat {}", curved[1], flat[1]);
    }

    #[test]
    fn too_few_points_keep_the_plane_as_the_form() {
        let mut p = FormProfile::new([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]);
        for (x, z) in [(0.0, 1e-4), (1e-3, -1e-4), (2e-3, 1e-4)] {
            p.add_point([x, 0.0, z]);
        }
        let rq = p.features(0.01)[1];
        assert!((rq - 1e-4).abs() < 1e-12, "residuals above the plane: rq {rq}");
    }
}
