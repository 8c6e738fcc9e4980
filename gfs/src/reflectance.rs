//! Intensity to reflectance, calibrated on a target of known reflectance.
//!
//! A ToF camera's active-light intensity of a Lambertian surface grows with reflectance
//! `rho`, the cosine of the incidence angle and the exposure, and falls with the square of
//! the range (DESIGN.md, ToF camera model). Real optics, vignetting and the sensor response
//! bend that ideal law, so the calibration fits, on a target of known reflectance,
//!
//! ```text
//! ln I = ln rho + e ln(t / 1 ms) + b0 + b1 ln r + b2 ln cos(theta)
//!        + b3 (ln r)^2 + b4 (ln cos(theta))^2 + b5 ln r ln cos(theta)
//! ```
//!
//! by least squares (the ideal law is `b1 = -2`, `b2 = 1`, `e = 1`, the other terms 0),
//! and inverts it: `rho = I / exp(model)`. The exposure exponent `e` is fitted only when
//! the captures use more than one exposure; otherwise it is 1 (intensity proportional to
//! integration time, an assumption). The source study calibrates intensity to reflectance
//! as a function of distance and incidence angle (pipeline step a). Incidence is the angle
//! between the viewing ray and the target plane fitted to the capture's own points.

use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::camera::Intrinsics;
use crate::cloud::OrganizedCloud;
use crate::image::Image;

/// Largest incidence angle used in the fit and in the inversion, radians (85 deg): beyond
/// it `ln cos` diverges and the measurement is dominated by the edge of the footprint.
const MAX_INCIDENCE_RAD: f64 = 85.0 * std::f64::consts::PI / 180.0;
/// Every how many pixels along a row and column the fit samples.
const FIT_STRIDE: usize = 2;

/// Errors of fitting or applying a reflectance calibration.
#[derive(Debug, Error, PartialEq)]
pub enum ReflectanceError {
    /// Too few usable captures or pixels.
    #[error("reflectance calibration needs captures that vary distance and incidence ({reason})")]
    TooLittleData {
        /// Why.
        reason: String,
    },
    /// An image differs in size from the intrinsics.
    #[error("reflectance capture {index}: image is {size:?} (width, height) but the intrinsics are {expected:?}")]
    SizeMismatch {
        /// Capture index.
        index: usize,
        /// Its size.
        size: (usize, usize),
        /// Expected size.
        expected: (usize, usize),
    },
    /// A value is out of range.
    #[error("reflectance {name} = {value} is invalid (expected {valid})")]
    BadParameter {
        /// Name.
        name: String,
        /// Value.
        value: f64,
        /// Valid range.
        valid: &'static str,
    },
}

/// One calibration capture of a flat target of known reflectance.
#[derive(Debug, Clone, PartialEq)]
pub struct ReflectanceCapture {
    /// Depth along the optical axis, metres (compensated), NaN invalid.
    pub depth_m: Image<f32>,
    /// Averaged intensity.
    pub intensity: Image<f32>,
    /// Exposure time, microseconds.
    pub exposure_us: f64,
    /// The target's known reflectance, in (0, 1].
    pub reflectance: f64,
    /// Pixels on the target (non-zero), or `None` for the whole image.
    pub mask: Option<Image<u8>>,
}

/// Options of the fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReflectanceFitConfig {
    /// Intensities at or above this are saturated and skipped.
    pub saturation: f32,
    /// Intensities at or below this are too dark to use.
    pub min_intensity: f32,
}

impl Default for ReflectanceFitConfig {
    fn default() -> Self {
        ReflectanceFitConfig { saturation: 65000.0, min_intensity: 1.0 }
    }
}

/// A fitted intensity model (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReflectanceCalibration {
    /// `[b0, b1, b2, b3, b4, b5]`.
    pub coefficients: [f64; 6],
    /// Exposure exponent `e`.
    pub exposure_exponent: f64,
    /// Range of distances fitted, metres.
    pub fitted_range_m: (f64, f64),
    /// Largest incidence fitted, radians.
    pub fitted_max_incidence_rad: f64,
    /// RMS of the residual of `ln I`.
    pub rms_log_residual: f64,
    /// Pixels used.
    pub samples: usize,
}

fn row(range_m: f64, incidence_rad: f64) -> [f64; 6] {
    let lr = range_m.ln();
    let lc = incidence_rad.min(MAX_INCIDENCE_RAD).cos().ln();
    [1.0, lr, lc, lr * lr, lc * lc, lr * lc]
}

impl ReflectanceCalibration {
    /// Checks a calibration read from a file: finite coefficients, a fitted range of
    /// distances and incidences that a camera can have, and a model whose intensity for a
    /// unit reflectance is a positive finite number over that range (at the reference
    /// exposure of 1 ms), so that every reflectance it gives there is finite.
    pub fn validate(&self) -> Result<(), ReflectanceError> {
        let bad = |name: &str, value: f64, valid: &'static str| Err(ReflectanceError::BadParameter { name: name.to_owned(), value, valid });
        for (k, &b) in self.coefficients.iter().enumerate() {
            if !b.is_finite() {
                return bad(&format!("coefficients[{k}]"), b, "a finite number");
            }
        }
        if !self.exposure_exponent.is_finite() {
            return bad("exposure_exponent", self.exposure_exponent, "a finite number");
        }
        let (near, far) = self.fitted_range_m;
        if !(near.is_finite() && near > 0.0) {
            return bad("fitted_range_m[0]", near, "a positive distance, metres");
        }
        if !(far.is_finite() && far >= near) {
            return bad("fitted_range_m[1]", far, "a finite distance not below fitted_range_m[0], metres");
        }
        if !(self.fitted_max_incidence_rad.is_finite() && (0.0..=std::f64::consts::FRAC_PI_2).contains(&self.fitted_max_incidence_rad)) {
            return bad("fitted_max_incidence_rad", self.fitted_max_incidence_rad, "an angle from 0 to pi/2, radians");
        }
        for range_m in [near, far] {
            for incidence_rad in [0.0, self.fitted_max_incidence_rad] {
                let unit = 1.0 / self.reflectance(1.0, range_m, incidence_rad, 1000.0);
                if !(unit.is_finite() && unit > 0.0) {
                    return bad("coefficients", unit, "a model whose intensity for a unit reflectance is positive and finite over the fitted range");
                }
            }
        }
        Ok(())
    }

    /// Reflectance of one observation.
    pub fn reflectance(&self, intensity: f64, range_m: f64, incidence_rad: f64, exposure_us: f64) -> f64 {
        let r = row(range_m, incidence_rad);
        let model: f64 = r.iter().zip(&self.coefficients).map(|(a, b)| a * b).sum::<f64>()
            + self.exposure_exponent * (exposure_us / 1000.0).ln();
        intensity / model.exp()
    }

    /// A reflectance image from intensity, range and incidence images (NaN where any is
    /// invalid or the incidence exceeds 85 deg).
    pub fn reflectance_image(
        &self,
        intensity: &Image<f32>,
        range_m: &Image<f32>,
        incidence_rad: &Image<f32>,
        exposure_us: f64,
    ) -> Image<f32> {
        let data = intensity
            .data
            .iter()
            .zip(&range_m.data)
            .zip(&incidence_rad.data)
            .map(|((&i, &r), &a)| {
                if i.is_finite() && r.is_finite() && a.is_finite() && f64::from(a) <= MAX_INCIDENCE_RAD {
                    self.reflectance(f64::from(i), f64::from(r), f64::from(a), exposure_us) as f32
                } else {
                    f32::NAN
                }
            })
            .collect();
        Image { width: intensity.width, height: intensity.height, data }
    }

    /// Fits the model to captures of targets of known reflectance.
    pub fn fit(
        captures: &[ReflectanceCapture],
        intrinsics: &Intrinsics,
        config: &ReflectanceFitConfig,
    ) -> Result<Self, ReflectanceError> {
        let expected = (intrinsics.width, intrinsics.height);
        let exposures: Vec<f64> = captures.iter().map(|c| c.exposure_us).collect();
        let vary_exposure = exposures.iter().any(|e| (e / exposures[0] - 1.0).abs() > 0.01);
        let mut rows: Vec<([f64; 7], f64)> = Vec::new();
        let (mut r_lo, mut r_hi, mut max_incidence) = (f64::INFINITY, 0f64, 0f64);
        for (index, c) in captures.iter().enumerate() {
            for size in [(c.depth_m.width, c.depth_m.height), (c.intensity.width, c.intensity.height)] {
                if size != expected {
                    return Err(ReflectanceError::SizeMismatch { index, size, expected });
                }
            }
            if let Some(m) = &c.mask
                && (m.width, m.height) != expected {
                    return Err(ReflectanceError::SizeMismatch { index, size: (m.width, m.height), expected });
                }
            if !(c.reflectance > 0.0 && c.reflectance <= 1.0) {
                return Err(ReflectanceError::BadParameter {
                    name: format!("captures[{index}].reflectance"),
                    value: c.reflectance,
                    valid: "a reflectance in (0, 1]",
                });
            }
            if !(c.exposure_us.is_finite() && c.exposure_us > 0.0) {
                return Err(ReflectanceError::BadParameter {
                    name: format!("captures[{index}].exposure_us"),
                    value: c.exposure_us,
                    valid: "an exposure > 0 us",
                });
            }
            let cloud = OrganizedCloud::from_depth(&c.depth_m, intrinsics).map_err(|_| ReflectanceError::SizeMismatch {
                index,
                size: (c.depth_m.width, c.depth_m.height),
                expected,
            })?;
            let on_target = |i: usize| c.mask.as_ref().is_none_or(|m| m.data[i] != 0) && cloud.is_valid(i);
            let normal = fit_plane_normal(&cloud, &on_target).ok_or_else(|| ReflectanceError::TooLittleData {
                reason: format!("capture {index} has fewer than 3 valid target pixels"),
            })?;
            for y in (0..expected.1).step_by(FIT_STRIDE) {
                for x in (0..expected.0).step_by(FIT_STRIDE) {
                    let i = y * expected.0 + x;
                    let intensity = c.intensity.data[i];
                    if !on_target(i) || intensity.is_nan() || intensity <= config.min_intensity || intensity >= config.saturation {
                        continue;
                    }
                    let p = cloud.points[i].coords.cast::<f64>();
                    let range = p.norm();
                    let incidence = (p.dot(&normal).abs() / range).clamp(-1.0, 1.0).acos();
                    if incidence > MAX_INCIDENCE_RAD {
                        continue;
                    }
                    r_lo = r_lo.min(range);
                    r_hi = r_hi.max(range);
                    max_incidence = max_incidence.max(incidence);
                    let b = row(range, incidence);
                    let lt = (c.exposure_us / 1000.0).ln();
                    let target = f64::from(intensity).ln() - c.reflectance.ln();
                    if vary_exposure {
                        rows.push(([b[0], b[1], b[2], b[3], b[4], b[5], lt], target));
                    } else {
                        rows.push(([b[0], b[1], b[2], b[3], b[4], b[5], 0.0], target - lt));
                    }
                }
            }
        }
        let n = if vary_exposure { 7 } else { 6 };
        if rows.len() < 10 * n {
            return Err(ReflectanceError::TooLittleData { reason: format!("{} usable pixels", rows.len()) });
        }
        // Solve on scaled columns for conditioning.
        let mut ata = DMatrix::<f64>::zeros(n, n);
        let mut atb = DVector::<f64>::zeros(n);
        for (r, t) in &rows {
            let v = DVector::from_column_slice(&r[..n]);
            ata.ger(1.0, &v, &v, 1.0);
            atb.axpy(*t, &v, 1.0);
        }
        let scale = DVector::from_iterator(n, (0..n).map(|i| ata[(i, i)].sqrt().max(1e-300)));
        let scaled = DMatrix::from_fn(n, n, |i, j| ata[(i, j)] / (scale[i] * scale[j]));
        let rhs = DVector::from_fn(n, |i, _| atb[i] / scale[i]);
        // Nearly collinear terms (a single distance, or a single angle) make the system
        // ill-conditioned: refuse rather than extrapolate wildly.
        let eigen = scaled.clone().symmetric_eigen();
        let (min_ev, max_ev) = eigen.eigenvalues.iter().fold((f64::INFINITY, 0f64), |(lo, hi), &e| (lo.min(e), hi.max(e)));
        if min_ev <= 1e-12 * max_ev {
            return Err(ReflectanceError::TooLittleData {
                reason: format!("distances {r_lo:.3}-{r_hi:.3} m and incidences up to {:.1} deg do not constrain all terms", max_incidence.to_degrees()),
            });
        }
        let y = scaled.cholesky().map(|c| c.solve(&rhs)).ok_or_else(|| ReflectanceError::TooLittleData {
            reason: "singular system".into(),
        })?;
        let x = DVector::from_fn(n, |i, _| y[i] / scale[i]);
        let rms = (rows.iter().map(|(r, t)| (DVector::from_column_slice(&r[..n]).dot(&x) - t).powi(2)).sum::<f64>()
            / rows.len() as f64)
            .sqrt();
        Ok(ReflectanceCalibration {
            coefficients: [x[0], x[1], x[2], x[3], x[4], x[5]],
            exposure_exponent: if vary_exposure { x[6] } else { 1.0 },
            fitted_range_m: (r_lo, r_hi),
            fitted_max_incidence_rad: max_incidence,
            rms_log_residual: rms,
            samples: rows.len(),
        })
    }
}

/// Least-squares plane normal of the selected points (smallest eigenvector of their
/// covariance), oriented towards the camera.
fn fit_plane_normal(cloud: &OrganizedCloud, select: &impl Fn(usize) -> bool) -> Option<Vector3<f64>> {
    let pts: Vec<Vector3<f64>> = (0..cloud.points.len()).filter(|&i| select(i)).map(|i| cloud.points[i].coords.cast()).collect();
    if pts.len() < 3 {
        return None;
    }
    let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let cov = pts.iter().map(|p| (p - mean) * (p - mean).transpose()).sum::<nalgebra::Matrix3<f64>>();
    let eigen = cov.symmetric_eigen();
    let k = eigen.eigenvalues.imin();
    let n = eigen.eigenvectors.column(k).into_owned();
    Some(if n.dot(&mean) > 0.0 { -n } else { n })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::BrownConrady;

    fn intrinsics() -> Intrinsics {
        Intrinsics { width: 80, height: 60, fx: 70.0, fy: 70.0, cx: 40.0, cy: 30.0, distortion: BrownConrady::default() }
    }

    /// A non-ideal sensor: I = 5e4 rho t^0.9 cos^1.2 / r^2.1 (t in ms), plus vignetting-free.
    fn sensor(rho: f64, r: f64, cos: f64, t_us: f64) -> f64 {
        5.0e4 * rho * (t_us / 1000.0).powf(0.9) * cos.powf(1.2) / r.powf(2.1)
    }

    fn capture(distance: f64, tilt_rad: f64, rho: f64, t_us: f64) -> ReflectanceCapture {
        let k = intrinsics();
        let n = Vector3::new(tilt_rad.sin(), 0.0, tilt_rad.cos());
        let grid = k.normalised_grid();
        let mut depth = Vec::new();
        let mut intensity = Vec::new();
        for &[x, y] in &grid {
            let ray = Vector3::new(f64::from(x), f64::from(y), 1.0);
            let z = distance / n.dot(&ray);
            let p = ray * z;
            let cos = n.dot(&p).abs() / p.norm();
            depth.push(z as f32);
            intensity.push(sensor(rho, p.norm(), cos, t_us) as f32);
        }
        ReflectanceCapture {
            depth_m: Image::new(k.width, k.height, depth).expect("size"),
            intensity: Image::new(k.width, k.height, intensity).expect("size"),
            exposure_us: t_us,
            reflectance: rho,
            mask: None,
        }
    }

    #[test]
    fn calibration_inverts_a_non_ideal_sensor() {
        let mut caps = Vec::new();
        for d in [0.3, 0.45, 0.6, 0.8] {
            for tilt in [0.0f64, 25.0, 50.0, 65.0] {
                for t in [250.0, 1000.0] {
                    caps.push(capture(d, tilt.to_radians(), 0.6, t));
                }
            }
        }
        let cal = ReflectanceCalibration::fit(&caps, &intrinsics(), &ReflectanceFitConfig::default()).expect("fit");
        assert!((cal.exposure_exponent - 0.9).abs() < 0.01, "{cal:?}");
        // Another reflectance, distance and angle than calibrated.
        for (rho, r, angle) in [(0.3, 0.5, 30.0f64), (0.9, 0.7, 10.0), (0.15, 0.35, 55.0)] {
            let i = sensor(rho, r, angle.to_radians().cos(), 500.0);
            let got = cal.reflectance(i, r, angle.to_radians(), 500.0);
            assert!((got / rho - 1.0).abs() < 0.01, "rho {rho} r {r} angle {angle}: got {got}");
        }
        // A fitted calibration is valid; one that overflows over its range, or has a
        // fitted range no camera has, is not.
        assert!(cal.validate().is_ok());
        let mut huge = cal.clone();
        huge.coefficients[0] = 1e308;
        assert!(huge.validate().expect_err("overflows").to_string().contains("unit reflectance is positive and finite"));
        let mut behind = cal.clone();
        behind.fitted_range_m = (-0.1, 0.8);
        assert!(behind.validate().expect_err("negative range").to_string().contains("fitted_range_m[0]"));
    }

    #[test]
    fn a_single_distance_and_angle_is_refused() {
        let caps = vec![capture(0.4, 0.0, 0.5, 1000.0)];
        assert!(matches!(
            ReflectanceCalibration::fit(&caps, &intrinsics(), &ReflectanceFitConfig::default()),
            Err(ReflectanceError::TooLittleData { .. })
        ));
        let mut bad = capture(0.4, 0.0, 0.5, 1000.0);
        bad.reflectance = 1.5;
        assert!(matches!(
            ReflectanceCalibration::fit(&[bad], &intrinsics(), &ReflectanceFitConfig::default()),
            Err(ReflectanceError::BadParameter { .. })
        ));
    }
}
