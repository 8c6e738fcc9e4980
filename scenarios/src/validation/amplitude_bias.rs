//! The amplitude-dependent range error of continuous-wave ToF cameras, measured on a plane
//! with a binary reflectance pattern (a printed checkerboard).
//!
//! Method (the same for real and simulated captures): in a region of interest, fit a
//! quadratic surface to the depth and keep the residuals; split the pixels into dark and
//! bright by Otsu's threshold on the amplitude (IR) image; erode both classes so that the
//! mixed pixels at the square borders do not count; report the mean residual of each class
//! (dark minus bright is the bias) and the temporal-noise proxy of each class, the standard
//! deviation of depth minus its 3x3 median.

use gfs::image::Image;

use super::image_ops::{Roi, erode, median_filter, otsu_threshold, QuadraticFit};

/// Why the analysis could not be done.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AmplitudeBiasError {
    /// Depth and amplitude differ in size, or the region does not fit the image.
    #[error("depth {depth:?} and amplitude {amplitude:?} images (width, height) do not fit region {roi:?}")]
    Size {
        /// Depth image size.
        depth: (usize, usize),
        /// Amplitude image size.
        amplitude: (usize, usize),
        /// The region.
        roi: Roi,
    },
    /// Too few valid pixels, or no two amplitude classes.
    #[error("the region holds no usable plane with dark and bright pixels: {0}")]
    Unusable(&'static str),
}

/// Dark–bright statistics of a checkerboard plane.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AmplitudeBias {
    /// Mean depth in the region, metres.
    pub mean_depth_m: f64,
    /// Depth gradient of the fitted surface at the region's centre along columns and rows,
    /// metres per pixel: the board's tilt. Under rounding to whole millimetres it decides
    /// how many rounding steps the region spans, and so how the noise proxy samples them.
    pub depth_gradient_m_per_px: (f64, f64),
    /// Standard deviation of the residuals from the quadratic fit, metres.
    pub residual_std_m: f64,
    /// Mean residual of the dark class minus that of the bright class, metres (positive:
    /// dark reads farther).
    pub dark_minus_bright_m: f64,
    /// Noise proxy (std of depth minus 3x3 median) on dark pixels, metres.
    pub noise_dark_m: f64,
    /// Noise proxy on bright pixels, metres.
    pub noise_bright_m: f64,
    /// Mean amplitude of dark over bright pixels.
    pub amplitude_ratio: f64,
    /// Dark pixels used after erosion.
    pub dark_pixels: usize,
    /// Bright pixels used after erosion.
    pub bright_pixels: usize,
}

impl AmplitudeBias {
    /// The noise proxy of the dark squares over that of the bright ones (the issue's
    /// "noise ratio dark/bright").
    pub fn noise_ratio(&self) -> f64 {
        self.noise_dark_m / self.noise_bright_m
    }
}

/// Analyses `depth_m` (NaN invalid) and `amplitude` within `roi`, eroding each class by
/// `erosion_px` pixels.
pub fn analyse(
    depth_m: &Image<f64>,
    amplitude: &Image<f64>,
    roi: Roi,
    erosion_px: usize,
) -> Result<AmplitudeBias, AmplitudeBiasError> {
    if !depth_m.same_size(amplitude)
        || roi.x0 + roi.width > depth_m.width
        || roi.y0 + roi.height > depth_m.height
    {
        return Err(AmplitudeBiasError::Size {
            depth: (depth_m.width, depth_m.height),
            amplitude: (amplitude.width, amplitude.height),
            roi,
        });
    }
    let depth = roi.crop(depth_m);
    let amp = roi.crop(amplitude);
    let fit = QuadraticFit::new(&depth).ok_or(AmplitudeBiasError::Unusable("too few valid pixels"))?;
    let residuals = &fit.residuals;
    let threshold = otsu_threshold(&amp.data)
        .ok_or(AmplitudeBiasError::Unusable("the amplitude is uniform"))?;
    let valid = depth.map(|d| d.is_finite());
    let class = |dark: bool| {
        let raw = Image {
            width: amp.width,
            height: amp.height,
            data: amp
                .data
                .iter()
                .zip(&valid.data)
                .map(|(&a, &v)| v && ((a < threshold) == dark))
                .collect(),
        };
        erode(&raw, erosion_px)
    };
    let (dark, bright) = (class(true), class(false));
    let high_pass = {
        let med = median_filter(&depth, 1);
        Image {
            width: depth.width,
            height: depth.height,
            data: depth.data.iter().zip(&med.data).map(|(d, m)| d - m).collect(),
        }
    };
    let stats = |mask: &Image<bool>, values: &Image<f64>| mean_std(mask, values);
    let (dark_mean, _, n_dark) = stats(&dark, residuals);
    let (bright_mean, _, n_bright) = stats(&bright, residuals);
    if n_dark < 10 || n_bright < 10 {
        return Err(AmplitudeBiasError::Unusable(
            "fewer than 10 dark or bright pixels remain after erosion",
        ));
    }
    let (_, noise_dark, _) = stats(&dark, &high_pass);
    let (_, noise_bright, _) = stats(&bright, &high_pass);
    let (amp_dark, _, _) = stats(&dark, &amp);
    let (amp_bright, _, _) = stats(&bright, &amp);
    let (mean_depth, _, _) = stats(&valid, &depth);
    let (_, residual_std, _) = stats(&valid, residuals);
    Ok(AmplitudeBias {
        mean_depth_m: mean_depth,
        depth_gradient_m_per_px: fit.centre_gradient(),
        residual_std_m: residual_std,
        dark_minus_bright_m: dark_mean - bright_mean,
        noise_dark_m: noise_dark,
        noise_bright_m: noise_bright,
        amplitude_ratio: amp_dark / amp_bright,
        dark_pixels: n_dark,
        bright_pixels: n_bright,
    })
}

/// Mean, standard deviation and count of the finite `values` where `mask` is set.
fn mean_std(mask: &Image<bool>, values: &Image<f64>) -> (f64, f64, usize) {
    let selected: Vec<f64> = mask
        .data
        .iter()
        .zip(&values.data)
        .filter(|(m, v)| **m && v.is_finite())
        .map(|(_, v)| *v)
        .collect();
    let n = selected.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let mean = selected.iter().sum::<f64>() / n as f64;
    let var = selected.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    (mean, var.sqrt(), n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tilted plane with 8-px squares whose dark ones read 1 mm long.
    #[test]
    fn recovers_a_planted_dark_offset() {
        let (w, h) = (64, 48);
        let dark = |x: usize, y: usize| ((x / 8) + (y / 8)).is_multiple_of(2);
        let depth = Image {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    0.25 + 1e-4 * x as f64 + if dark(x, y) { 1e-3 } else { 0.0 }
                })
                .collect(),
        };
        let amp = Image {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| if dark(i % w, i / w) { 1000.0 } else { 5000.0 })
                .collect(),
        };
        let r = analyse(&depth, &amp, Roi::centred(w, h, 64, 48), 2).expect("analysis");
        // The quadratic fit absorbs part of the pattern's mean, not its contrast.
        assert!((r.dark_minus_bright_m - 1e-3).abs() < 2e-5, "{r:?}");
        assert!((r.amplitude_ratio - 0.2).abs() < 1e-12);
        assert!(r.noise_dark_m < 1e-9 && r.noise_bright_m < 1e-9);
    }
}
