//! One-bounce multipath correction from the measured surface itself.
//!
//! A ToF pixel measures the phase of the sum of the direct return and of light that reached
//! its surface point via another lit part of the scene; the longer path pulls the range long,
//! most in concave parts (valleys, inner corners). After Fuchs 2010 ("Multipath interference
//! compensation in time-of-flight camera images", ICPR) and Jiménez et al. 2014 ("Modeling
//! and correction of multipath interference in time of flight cameras", Image and Vision
//! Computing 32), the measured surface stands in for the scene: every `source_stride_px`-th
//! pixel is a Lambertian patch lit by the camera (its solid angle `Ω_j = stride² Ω_px`, its
//! measured reflectance `ρ_j`), and the indirect-to-direct phasor ratio at a receiver `x` is,
//! per modulation frequency `f` (`k = 2π f / c`),
//!
//! `q_f(x) = Σ_j ρ_j Ω_j cos θ_j cos θ_x / (π d²) · r_x² / cos θ_x0 · exp(i k (r_j + d − r_x))`
//!
//! (`d = |x − x_j|`, `θ_j`, `θ_x` the angles of the patch-to-receiver direction to the two
//! normals, `θ_x0` the receiver's incidence, `r` ranges; the receiver's reflectance cancels).
//! The range of frequency `f` is long by `arg(1 + q_f) / (2k)`; a two-frequency camera
//! combines its ranges with weights `f²` (inverse phase-noise variance), which is assumed
//! here of the camera's firmware. The bias is computed every `receiver_stride_px` pixels and
//! interpolated bilinearly.
//!
//! Stated limits: one bounce, Lambertian, no visibility test between patch and receiver
//! (exact for one concave valley, an overestimate behind occluders), `d²` clamped to the
//! patch's area; the normals come from points a receiver stride apart, so relief narrower
//! than that (8 px, about 6 mm at 0.4 m) does not light itself here. The simulator's
//! multipath model is the same physics, so in the twin this correction shows its best
//! case; on real hardware the residual is larger.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::camera::Intrinsics;

/// Speed of light, m/s.
const SPEED_OF_LIGHT_M_PER_S: f64 = 299_792_458.0;

/// Settings of the multipath correction of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct MultipathCorrection {
    /// The camera's modulation frequencies, Hz (one or two, from its operating mode).
    pub modulation_hz: Vec<f64>,
    /// Pixel stride of the receivers (the bias is interpolated in between). Default 8, as
    /// the simulator's multipath renderer; an assumption that indirect light varies little
    /// over 8 px (about 6 mm at 0.4 m).
    pub receiver_stride_px: usize,
    /// Pixel stride of the source patches. Default 16 (1200 patches at 640 × 480), as the
    /// simulator's; an assumption that balances cost (receivers × patches) and detail.
    pub source_stride_px: usize,
}

impl MultipathCorrection {
    /// The correction for a camera with these modulation frequencies, default strides.
    pub fn new(modulation_hz: Vec<f64>) -> Self {
        Self { modulation_hz, receiver_stride_px: 8, source_stride_px: 16 }
    }

    /// Whether `modulation_hz` are frequencies a ToF camera's mode can have here: one or two
    /// (the unwrapping modes), each positive and finite.
    pub fn valid_frequencies(modulation_hz: &[f64]) -> bool {
        (1..=2).contains(&modulation_hz.len()) && modulation_hz.iter().all(|f| f.is_finite() && *f > 0.0)
    }

    /// The estimated range bias of every pixel, metres (positive: measured too long; NaN
    /// where the pixel has no point), from the points in the camera frame, their normals
    /// and reflectance (row-major, `intrinsics`' size).
    pub fn range_bias(
        &self,
        points: &[Vector3<f32>],
        normals: &[Vector3<f32>],
        reflectance: &[f32],
        intrinsics: &Intrinsics,
    ) -> Vec<f32> {
        let (w, h) = (intrinsics.width, intrinsics.height);
        let pixel_sr = 1.0 / (intrinsics.fx * intrinsics.fy);
        let s = self.source_stride_px.max(1);
        // Sources: point, normal, ρ Ω, and the patch area that bounds d².
        let sources: Vec<(Vector3<f64>, Vector3<f64>, f64, f64)> = (0..h)
            .step_by(s)
            .flat_map(|y| (0..w).step_by(s).map(move |x| y * w + x))
            .filter_map(|i| {
                let (p, n, rho) = (points[i], normals[i], reflectance[i]);
                if !(p.x.is_finite() && n.x.is_finite() && rho.is_finite()) {
                    return None;
                }
                let p = p.cast::<f64>();
                let r = p.norm();
                let omega = (s * s) as f64 * pixel_sr * (p.z / r).powi(3);
                Some((p, n.cast::<f64>(), f64::from(rho.clamp(0.0, 1.0)) * omega, omega * r * r))
            })
            .collect();
        let k: Vec<f64> = self.modulation_hz.iter().map(|f| std::f64::consts::TAU * f / SPEED_OF_LIGHT_M_PER_S).collect();
        let weights: f64 = self.modulation_hz.iter().map(|f| f * f).sum();
        let bias_at = |i: usize| -> f32 {
            let (p, n) = (points[i], normals[i]);
            if !(p.x.is_finite() && n.x.is_finite()) {
                return f32::NAN;
            }
            let (p, n) = (p.cast::<f64>(), n.cast::<f64>());
            let r = p.norm();
            let cos0 = (n.dot(&p).abs() / r).max(1e-3);
            let mut q = vec![(0.0f64, 0.0f64); k.len()];
            for (pj, nj, rho_omega, area) in &sources {
                let v = p - pj;
                let d2 = v.norm_squared().max(*area);
                let d = d2.sqrt();
                let (cos_j, cos_x) = (nj.dot(&v) / d, -n.dot(&v) / d);
                if cos_j <= 0.0 || cos_x <= 0.0 {
                    continue;
                }
                let g = rho_omega * cos_j * cos_x / (std::f64::consts::PI * d2) * r * r / cos0;
                let extra = pj.norm() + d - r;
                for (qf, kf) in q.iter_mut().zip(&k) {
                    let (sin, cos) = (kf * extra).sin_cos();
                    qf.0 += g * cos;
                    qf.1 += g * sin;
                }
            }
            let bias: f64 = q
                .iter()
                .zip(&k)
                .zip(&self.modulation_hz)
                .map(|((qf, kf), f)| f * f * qf.1.atan2(1.0 + qf.0) / (2.0 * kf))
                .sum::<f64>()
                / weights;
            bias as f32
        };
        let rs = self.receiver_stride_px.max(1);
        let (gw, gh) = (w.div_ceil(rs) + 1, h.div_ceil(rs) + 1);
        // Receivers on the grid, clamped to the image (the last row and column included).
        let grid: Vec<f32> = (0..gw * gh)
            .into_par_iter()
            .map(|g| bias_at(((g / gw) * rs).min(h - 1) * w + ((g % gw) * rs).min(w - 1)))
            .collect();
        (0..w * h)
            .into_par_iter()
            .map(|i| {
                if !points[i].x.is_finite() {
                    return f32::NAN;
                }
                let (x, y) = (i % w, i / w);
                let (gx, gy) = (x / rs, y / rs);
                let (fx, fy) = ((x % rs) as f32 / rs as f32, (y % rs) as f32 / rs as f32);
                // Bilinear among the finite corners (weights renormalised), else the pixel's own.
                let corners = [(gx, gy, (1.0 - fx) * (1.0 - fy)), (gx + 1, gy, fx * (1.0 - fy)), (gx, gy + 1, (1.0 - fx) * fy), (gx + 1, gy + 1, fx * fy)];
                let (mut sum, mut weight) = (0.0f32, 0.0f32);
                for (cx, cy, wgt) in corners {
                    let v = grid[cy.min(gh - 1) * gw + cx.min(gw - 1)];
                    if v.is_finite() {
                        sum += wgt * v;
                        weight += wgt;
                    }
                }
                if weight > 1e-6 { sum / weight } else { bias_at(i) }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::BrownConrady;

    fn intrinsics(w: usize, h: usize, f: f64) -> Intrinsics {
        Intrinsics { width: w, height: h, fx: f, fy: f, cx: w as f64 / 2.0, cy: h as f64 / 2.0, distortion: BrownConrady::default() }
    }

    /// Points of a camera at the origin looking along z at `surface(x)` (a height z of the
    /// image column's ray), with the analytic normal.
    fn scene(k: &Intrinsics, surface: impl Fn(f64, f64) -> (f64, Vector3<f64>)) -> (Vec<Vector3<f32>>, Vec<Vector3<f32>>) {
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for y in 0..k.height {
            for x in 0..k.width {
                let ray = Vector3::new((x as f64 - k.cx) / k.fx, (y as f64 - k.cy) / k.fy, 1.0);
                // Fixed-point iteration for z = surface(x z, y z).
                let mut z = 0.5;
                for _ in 0..50 {
                    z = surface(ray.x * z, ray.y * z).0;
                }
                let (_, n) = surface(ray.x * z, ray.y * z);
                points.push((ray * z).cast::<f32>());
                normals.push(if n.dot(&ray) > 0.0 { -n } else { n }.cast::<f32>());
            }
        }
        (points, normals)
    }

    #[test]
    fn a_plane_has_no_bias_and_a_valley_reads_long() {
        let k = intrinsics(96, 72, 120.0);
        let correction = MultipathCorrection::new(vec![120e6, 90e6]);
        let rho = vec![0.5f32; k.width * k.height];
        let (points, normals) = scene(&k, |_, _| (0.5, Vector3::z()));
        let bias = correction.range_bias(&points, &normals, &rho, &k);
        assert!(bias.iter().all(|b| b.abs() < 1e-9), "a plane cannot light itself");
        // A V valley 0.1 m deep along y, walls at 45 deg: the walls light each other.
        let valley = |x: f64, _: f64| {
            let z = 0.5 + (0.1 - x.abs()).max(0.0);
            let n = if x.abs() < 0.1 { Vector3::new(x.signum(), 0.0, 1.0).normalize() } else { Vector3::z() };
            (z, n)
        };
        let (points, normals) = scene(&k, valley);
        let bias = correction.range_bias(&points, &normals, &rho, &k);
        let row = k.height / 2 * k.width;
        let at = |x: usize| bias[row + x];
        let (bottom, wall, outside) = (at(k.width / 2 + 1), at(k.width / 2 + 8), at(2));
        eprintln!("valley: bias {:.2} mm near the bottom, {:.2} mm on a wall, {:.3} mm outside", bottom * 1e3, wall * 1e3, outside * 1e3);
        assert!(bottom > 0.0 && wall > 0.0, "the valley reads long");
        assert!(bottom > outside, "more in the valley than on the flat beside it");
    }
}
