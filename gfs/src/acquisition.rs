//! Acquisition processing: N raw frames of one pose become one averaged depth image.
//!
//! Per pixel, the samples of the frames where the depth count is valid (non-zero) and the
//! confidence reaches the threshold are robustly averaged: samples farther than `outlier_k`
//! robust standard deviations (1.4826 x MAD, with a floor) from the median are rejected,
//! the rest are averaged, and the standard error of that mean is kept as the pixel's depth
//! uncertainty. A pixel needs a minimum fraction of valid frames. Flying (mixed) pixels at
//! depth edges are removed afterwards. There is deliberately **no** spatial low-pass
//! filter: the study keeps the finest surface features (DESIGN.md, pipeline step a).

use rayon::prelude::*;
use thiserror::Error;

use crate::camera::Intrinsics;
use crate::frame::RawFrame;
use crate::image::Image;

/// Errors of acquisition processing.
#[derive(Debug, Error, PartialEq)]
pub enum AcquisitionError {
    /// No frames were given.
    #[error("no frames to average")]
    NoFrames,
    /// A frame differs in size from the intrinsics.
    #[error("frame {index} is {size:?} (width, height) but the intrinsics are {expected:?}")]
    SizeMismatch {
        /// Index of the frame.
        index: usize,
        /// Its size.
        size: (usize, usize),
        /// The intrinsics' size.
        expected: (usize, usize),
    },
    /// A configuration value is out of range.
    #[error("acquisition parameter {name} = {value} is invalid (expected {valid})")]
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The valid range.
        valid: &'static str,
    },
    /// No pixel survived.
    #[error("all {pixels} pixels are invalid after averaging {frames} frames (confidence threshold {min_confidence}, {min_valid_frames} valid frames needed per pixel)")]
    AllInvalid {
        /// Pixels per frame.
        pixels: usize,
        /// Frames given.
        frames: usize,
        /// The confidence threshold.
        min_confidence: u16,
        /// Frames needed per pixel.
        min_valid_frames: usize,
    },
}

/// Parameters of acquisition processing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AcquisitionConfig {
    /// Samples with a confidence below this are invalid.
    pub min_confidence: u16,
    /// Fraction of the frames that must be valid for a pixel to be kept, in (0, 1].
    pub min_valid_fraction: f64,
    /// Samples beyond this many robust standard deviations from the median are outliers.
    pub outlier_k: f64,
    /// Floor of the robust standard deviation, metres (keeps quantised, nearly constant
    /// samples from being rejected as outliers: 2 counts of 0.25 mm).
    pub outlier_floor_m: f64,
    /// Flying-pixel test: a depth step to a neighbour counts as a jump when the surface
    /// between them would be inclined more than this to the pixel's line of sight, degrees.
    /// `None` disables flying-pixel removal.
    pub flying_max_view_angle_deg: Option<f64>,
}

impl Default for AcquisitionConfig {
    fn default() -> Self {
        AcquisitionConfig {
            min_confidence: 1,
            min_valid_fraction: 0.5,
            outlier_k: 3.0,
            outlier_floor_m: 0.5e-3,
            flying_max_view_angle_deg: Some(80.0),
        }
    }
}

/// What acquisition processing removed, in pixels (or samples).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct AcquisitionStats {
    /// Frames averaged.
    pub frames: usize,
    /// Valid pixels in the result.
    pub valid_pixels: usize,
    /// Pixels with too few valid samples (invalid count or low confidence).
    pub too_few_samples: usize,
    /// Samples rejected as temporal outliers.
    pub outlier_samples: usize,
    /// Pixels removed as flying pixels.
    pub flying_pixels: usize,
}

/// One averaged acquisition of one camera at one pose.
#[derive(Debug, Clone, PartialEq)]
pub struct AveragedFrame {
    /// Mean depth along the optical axis, metres, NaN where invalid.
    pub depth_m: Image<f32>,
    /// Standard error of the mean depth, metres (NaN where invalid).
    pub depth_sigma_m: Image<f32>,
    /// Mean intensity of the kept samples (NaN where invalid).
    pub intensity: Image<f32>,
    /// Mean confidence of the kept samples (NaN where invalid).
    pub confidence: Image<f32>,
    /// Number of samples averaged per pixel.
    pub samples: Image<u16>,
    /// What was removed.
    pub stats: AcquisitionStats,
}

impl AveragedFrame {
    /// An averaged frame from a single depth image (NPY metres or 16-bit PNG already
    /// scaled), with a given per-pixel depth uncertainty and optional intensity.
    pub fn from_depth(depth_m: Image<f32>, depth_sigma_m: f32, intensity: Option<Image<f32>>) -> Self {
        let valid = |z: &f32| z.is_finite() && *z > 0.0;
        let depth_m = depth_m.map(|z| if valid(z) { *z } else { f32::NAN });
        let depth_sigma = depth_m.map(|z| if z.is_finite() { depth_sigma_m } else { f32::NAN });
        let intensity = intensity.unwrap_or_else(|| depth_m.map(|_| f32::NAN));
        let samples = depth_m.map(|z| u16::from(z.is_finite()));
        let valid_pixels = depth_m.data.iter().filter(|z| z.is_finite()).count();
        AveragedFrame {
            confidence: depth_m.map(|_| f32::NAN),
            depth_sigma_m: depth_sigma,
            intensity,
            samples,
            stats: AcquisitionStats { frames: 1, valid_pixels, ..Default::default() },
            depth_m,
        }
    }

    /// Number of valid pixels.
    pub fn valid_pixels(&self) -> usize {
        self.depth_m.data.iter().filter(|z| z.is_finite()).count()
    }
}

/// [`acquire`] for a view of the part: frames without a single valid pixel (a camera that
/// saw nothing of the part from this pose) give a view whose every pixel is invalid, which
/// adds nothing to a check, instead of [`AcquisitionError::AllInvalid`]. The scan's other
/// views then have to cover the part; a check reports what none of them observed, and the
/// closed loop judges a camera blind when none of its views has usable data. Every other
/// error is [`acquire`]'s.
pub fn acquire_view(
    frames: &[RawFrame],
    intrinsics: &Intrinsics,
    config: &AcquisitionConfig,
) -> Result<AveragedFrame, AcquisitionError> {
    match acquire(frames, intrinsics, config) {
        Err(AcquisitionError::AllInvalid { .. }) => {
            let (w, h) = (intrinsics.width, intrinsics.height);
            Ok(AveragedFrame::from_depth(Image { width: w, height: h, data: vec![f32::NAN; w * h] }, 0.0, None))
        }
        other => other,
    }
}

/// Averages `frames` of one pose, masks invalid and low-confidence samples, rejects
/// temporal outliers and removes flying pixels. The frames must match `intrinsics` in size.
pub fn acquire(
    frames: &[RawFrame],
    intrinsics: &Intrinsics,
    config: &AcquisitionConfig,
) -> Result<AveragedFrame, AcquisitionError> {
    validate(config)?;
    if frames.is_empty() {
        return Err(AcquisitionError::NoFrames);
    }
    let expected = (intrinsics.width, intrinsics.height);
    for (index, f) in frames.iter().enumerate() {
        if f.size() != expected {
            return Err(AcquisitionError::SizeMismatch { index, size: f.size(), expected });
        }
    }
    let (width, height) = expected;
    let min_valid_frames = ((config.min_valid_fraction * frames.len() as f64).ceil() as usize).max(1);
    let n_frames = frames.len();
    let rows: Vec<(Vec<[f32; 4]>, Vec<u16>, usize)> = (0..height)
        .into_par_iter()
        // The row's valid samples `(z, intensity, confidence)`, pixel by pixel, each pixel's
        // in frame order, and their counts: buffers reused from row to row (a pixel's entries
        // past its count are never read).
        .map_init(
            || (vec![(0f32, 0f32, 0f32); width * n_frames], vec![0usize; width]),
            |(row_samples, valid), y| {
                let mut out = Vec::with_capacity(width);
                let mut counts = Vec::with_capacity(width);
                let mut outliers = 0;
                valid.fill(0);
                // Gathered frame by frame along the row, where the channels are contiguous.
                let span = y * width..(y + 1) * width;
                for f in frames {
                    let (scale, offset) = (f.depth_scale_m_per_count, f.depth_offset_m);
                    let channels = f.depth_c16.data[span.clone()].iter().zip(&f.confidence.data[span.clone()]).zip(&f.intensity.data[span.clone()]);
                    for (x, ((&count, &confidence), &intensity)) in channels.enumerate() {
                        if count != 0 && confidence >= config.min_confidence {
                            let z = (f64::from(count) * scale + offset) as f32;
                            row_samples[x * n_frames + valid[x]] = (z, f32::from(intensity), f32::from(confidence));
                            valid[x] += 1;
                        }
                    }
                }
                let mut keys: Vec<i32> = Vec::with_capacity(n_frames);
                let mut sorted: Vec<f32> = Vec::with_capacity(n_frames);
                for x in 0..width {
                    let samples = &row_samples[x * n_frames..x * n_frames + valid[x]];
                    if samples.len() < min_valid_frames {
                        out.push([f32::NAN; 4]);
                        counts.push(0);
                        continue;
                    }
                    keys.clear();
                    keys.extend(samples.iter().map(|s| order_key(s.0)));
                    keys.sort_unstable();
                    sorted.clear();
                    sorted.extend(keys.iter().map(|&k| from_order_key(k)));
                    let (median, mad) = median_and_mad(&sorted);
                    let limit = config.outlier_k as f32 * (1.4826 * mad).max(config.outlier_floor_m as f32);
                    let (mut n, mut sum_z, mut sum_i, mut sum_c) = (0usize, 0f64, 0f64, 0f64);
                    for s in samples {
                        if (s.0 - median).abs() <= limit {
                            n += 1;
                            sum_z += f64::from(s.0);
                            sum_i += f64::from(s.1);
                            sum_c += f64::from(s.2);
                        }
                    }
                    outliers += samples.len() - n;
                    let mean = sum_z / n as f64;
                    let var = if n > 1 {
                        samples
                            .iter()
                            .filter(|s| (s.0 - median).abs() <= limit)
                            .map(|s| (f64::from(s.0) - mean).powi(2))
                            .sum::<f64>()
                            / (n - 1) as f64
                    } else {
                        0.0
                    };
                    // Quantisation: one count (0.25 mm) has a standard deviation of count/sqrt(12).
                    let quantum = frames[0].depth_scale_m_per_count / 12f64.sqrt();
                    let sigma = (var.max(quantum * quantum) / n as f64).sqrt();
                    out.push([mean as f32, sigma as f32, (sum_i / n as f64) as f32, (sum_c / n as f64) as f32]);
                    counts.push(n as u16);
                }
                (out, counts, outliers)
            },
        )
        .collect();
    let mut depth = Vec::with_capacity(width * height);
    let mut sigma = Vec::with_capacity(width * height);
    let mut intensity = Vec::with_capacity(width * height);
    let mut confidence = Vec::with_capacity(width * height);
    let mut samples = Vec::with_capacity(width * height);
    let mut outlier_samples = 0;
    for (row, counts, outliers) in rows {
        for p in row {
            depth.push(p[0]);
            sigma.push(p[1]);
            intensity.push(p[2]);
            confidence.push(p[3]);
        }
        samples.extend(counts);
        outlier_samples += outliers;
    }
    let too_few_samples = depth.iter().filter(|z| !z.is_finite()).count();
    let image = |data| Image { width, height, data };
    let mut frame = AveragedFrame {
        depth_m: image(depth),
        depth_sigma_m: image(sigma),
        intensity: image(intensity),
        confidence: image(confidence),
        samples: Image { width, height, data: samples },
        stats: AcquisitionStats { frames: frames.len(), too_few_samples, outlier_samples, ..Default::default() },
    };
    if let Some(angle) = config.flying_max_view_angle_deg {
        frame.stats.flying_pixels = remove_flying_pixels(&mut frame, intrinsics, angle.to_radians());
    }
    frame.stats.valid_pixels = frame.valid_pixels();
    if frame.stats.valid_pixels == 0 {
        return Err(AcquisitionError::AllInvalid {
            pixels: width * height,
            frames: frames.len(),
            min_confidence: config.min_confidence,
            min_valid_frames,
        });
    }
    Ok(frame)
}

fn validate(config: &AcquisitionConfig) -> Result<(), AcquisitionError> {
    let bad = |name, value, valid| Err(AcquisitionError::BadParameter { name, value, valid });
    if !(config.min_valid_fraction > 0.0 && config.min_valid_fraction <= 1.0) {
        return bad("min_valid_fraction", config.min_valid_fraction, "a fraction in (0, 1]");
    }
    if !(config.outlier_k.is_finite() && config.outlier_k > 0.0) {
        return bad("outlier_k", config.outlier_k, "a finite value > 0");
    }
    if !(config.outlier_floor_m.is_finite() && config.outlier_floor_m >= 0.0) {
        return bad("outlier_floor_m", config.outlier_floor_m, "a finite value >= 0");
    }
    if let Some(a) = config.flying_max_view_angle_deg
        && !(a > 0.0 && a < 90.0) {
            return bad("flying_max_view_angle_deg", a, "an angle in (0, 90) degrees");
        }
    Ok(())
}

/// An integer that orders as `f32::total_cmp` orders `z` (its bits, the magnitude bits
/// flipped for negative values): integers sort several times faster than floats compared
/// with `total_cmp`, and a pixel's 30 samples are sorted 300 000 times per view.
fn order_key(z: f32) -> i32 {
    let bits = z.to_bits() as i32;
    bits ^ (((bits >> 31) as u32) >> 1) as i32
}

/// The inverse of [`order_key`] (the flip is its own inverse).
fn from_order_key(key: i32) -> f32 {
    f32::from_bits((key ^ (((key >> 31) as u32) >> 1) as i32) as u32)
}

/// The median of ascending `sorted` values and their median absolute deviation from it.
/// The deviations of the values below the median fall and those above rise along `sorted`,
/// so the deviations' median comes from merging the two runs outwards from the median:
/// one sort per pixel instead of two selections. `sorted` is not empty (a pixel needs at
/// least one valid frame).
fn median_and_mad(sorted: &[f32]) -> (f32, f32) {
    let mid = sorted.len() / 2;
    let middle = |values: &mut dyn Iterator<Item = f32>| {
        if sorted.len() % 2 == 1 {
            values.nth(mid).unwrap_or(f32::NAN)
        } else {
            let lower = values.nth(mid - 1).unwrap_or(f32::NAN);
            0.5 * (lower + values.next().unwrap_or(f32::NAN))
        }
    };
    let median = middle(&mut sorted.iter().copied());
    let split = sorted.partition_point(|&z| z < median);
    let (mut below, mut above) = (sorted[..split].iter().rev().peekable(), sorted[split..].iter().peekable());
    let mut deviations = std::iter::from_fn(|| {
        let deviation = |z: &f32| (z - median).abs();
        match (below.peek().map(|z| deviation(z)), above.peek().map(|z| deviation(z))) {
            (Some(b), Some(a)) if b <= a => below.next().map(deviation),
            (Some(_), None) => below.next().map(deviation),
            _ => above.next().map(deviation),
        }
    });
    (median, middle(&mut deviations))
}

/// Removes flying (mixed) pixels in place and returns how many were removed.
///
/// A pixel is flying when, along any of the four directions through it (horizontal,
/// vertical, two diagonals), both neighbours are valid and both differ from it by more than
/// the step a surface inclined `max_view_angle_rad` to the line of sight would make between
/// adjacent pixels (`z * pitch * tan(angle)`): it floats between two surfaces. An isolated
/// pixel with no neighbour within that step is removed too.
pub fn remove_flying_pixels(frame: &mut AveragedFrame, intrinsics: &Intrinsics, max_view_angle_rad: f64) -> usize {
    let (w, h) = (frame.depth_m.width, frame.depth_m.height);
    let depth = &frame.depth_m.data;
    let tan = max_view_angle_rad.tan() as f32;
    let (px, py) = ((1.0 / intrinsics.fx) as f32, (1.0 / intrinsics.fy) as f32);
    let pd = px.hypot(py);
    let directions: [((isize, isize), f32); 4] = [((1, 0), px), ((0, 1), py), ((1, 1), pd), ((1, -1), pd)];
    let flying: Vec<usize> = (0..h)
        .into_par_iter()
        .flat_map_iter(|y| {
            (0..w).filter_map(move |x| {
                let z = depth[y * w + x];
                if !z.is_finite() {
                    return None;
                }
                let at = |dx: isize, dy: isize| {
                    let (nx, ny) = (x as isize + dx, y as isize + dy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        return f32::NAN;
                    }
                    depth[ny as usize * w + nx as usize]
                };
                let mut supported = false;
                let mut any_neighbour = false;
                for ((dx, dy), pitch) in directions {
                    let limit = z * pitch * tan;
                    let (a, b) = (at(dx, dy), at(-dx, -dy));
                    let jump = |n: f32| (n - z).abs() > limit;
                    if a.is_finite() && b.is_finite() && jump(a) && jump(b) {
                        return Some(y * w + x);
                    }
                    for n in [a, b] {
                        if n.is_finite() {
                            any_neighbour = true;
                            supported |= !jump(n);
                        }
                    }
                }
                (any_neighbour && !supported).then_some(y * w + x)
            })
        })
        .collect();
    for &i in &flying {
        frame.depth_m.data[i] = f32::NAN;
        frame.depth_sigma_m.data[i] = f32::NAN;
        frame.intensity.data[i] = f32::NAN;
        frame.confidence.data[i] = f32::NAN;
        frame.samples.data[i] = 0;
    }
    flying.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::BrownConrady;
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Normal};

    fn intrinsics(width: usize, height: usize) -> Intrinsics {
        Intrinsics {
            width,
            height,
            fx: 500.0,
            fy: 500.0,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
            distortion: BrownConrady::default(),
        }
    }

    fn frame_from(depth_m: &[f64], width: usize, height: usize, confidence: u16) -> RawFrame {
        let scale = 0.25e-3;
        let counts = depth_m.iter().map(|z| if z.is_finite() { (z / scale).round() as u16 } else { 0 }).collect();
        RawFrame::new(
            Image::new(width, height, counts).expect("size"),
            Image::filled(width, height, 1000),
            Image::filled(width, height, confidence),
            scale,
            0.0,
        )
        .expect("frame")
    }

    #[test]
    fn averaging_reduces_noise_and_rejects_outliers() {
        let (w, h) = (40, 30);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let noise = Normal::new(0.0, 1.0e-3).expect("normal");
        let frames: Vec<RawFrame> = (0..30)
            .map(|k| {
                let depth: Vec<f64> = (0..w * h)
                    .map(|i| {
                        // Frame 3 has a gross outlier (multipath-like) everywhere.
                        if k == 3 { 0.45 } else { 0.4 + noise.sample(&mut rng) + if i % 7 == 0 && rng.random_bool(0.1) { 0.02 } else { 0.0 } }
                    })
                    .collect();
                frame_from(&depth, w, h, 100)
            })
            .collect();
        let avg = acquire(&frames, &intrinsics(w, h), &AcquisitionConfig::default()).expect("acquire");
        assert_eq!(avg.stats.valid_pixels, w * h);
        let rms = (avg.depth_m.data.iter().map(|z| (f64::from(*z) - 0.4).powi(2)).sum::<f64>() / (w * h) as f64).sqrt();
        // 1 mm single-frame noise, ~29 samples: about 0.19 mm; the outliers must not bias it.
        assert!(rms < 0.3e-3, "rms {rms}");
        assert!(avg.stats.outlier_samples >= w * h, "{:?}", avg.stats);
        let mean_sigma = avg.depth_sigma_m.data.iter().map(|s| f64::from(*s)).sum::<f64>() / (w * h) as f64;
        assert!((mean_sigma - 1.0e-3 / 29f64.sqrt()).abs() < 0.06e-3, "sigma {mean_sigma}");
    }

    #[test]
    fn median_and_mad_from_one_sort_match_their_definitions() {
        fn median(mut v: Vec<f32>) -> f32 {
            v.sort_by(f32::total_cmp);
            let n = v.len();
            if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in 1..40 {
            for _ in 0..50 {
                // Quantised depths (ties are common in real counts) with the odd outlier.
                let mut v: Vec<f32> = (0..n)
                    .map(|_| 0.4 + 0.25e-3 * rng.random_range(0..8) as f32 + if rng.random_bool(0.1) { 0.03 } else { 0.0 })
                    .collect();
                let m = median(v.clone());
                let mad = median(v.iter().map(|z| (z - m).abs()).collect());
                v.sort_by(f32::total_cmp);
                assert_eq!(median_and_mad(&v), (m, mad), "{v:?}");
            }
        }
        // The integer keys order as total_cmp does, negative values and zeros included.
        let values = [-3.5f32, -1e-30, -0.0, 0.0, 1e-30, 0.4, 0.4001, 7.0e5];
        for (a, b) in values.iter().zip(&values[1..]) {
            assert!(order_key(*a) < order_key(*b), "{a} {b}");
        }
        assert!(values.iter().all(|z| from_order_key(order_key(*z)).to_bits() == z.to_bits()));
    }

    #[test]
    fn low_confidence_and_invalid_frames_are_masked() {
        let (w, h) = (8, 6);
        let good = frame_from(&vec![0.5; w * h], w, h, 50);
        let low = frame_from(&vec![0.6; w * h], w, h, 2);
        let config = AcquisitionConfig { min_confidence: 10, ..Default::default() };
        let avg = acquire(&[good.clone(), low.clone(), good.clone()], &intrinsics(w, h), &config).expect("acquire");
        assert!(avg.depth_m.data.iter().all(|z| (z - 0.5).abs() < 1e-6));
        let err = acquire(&[low.clone(), low], &intrinsics(w, h), &config);
        assert!(matches!(err, Err(AcquisitionError::AllInvalid { .. })));
        let invalid = frame_from(&vec![f64::NAN; w * h], w, h, 50);
        assert!(matches!(acquire(&[invalid], &intrinsics(w, h), &config), Err(AcquisitionError::AllInvalid { .. })));
        assert_eq!(
            acquire(&[good], &intrinsics(w + 1, h), &config),
            Err(AcquisitionError::SizeMismatch { index: 0, size: (w, h), expected: (w + 1, h) })
        );
        assert_eq!(acquire(&[], &intrinsics(w, h), &config), Err(AcquisitionError::NoFrames));
    }

    #[test]
    fn flying_pixels_between_surfaces_are_removed_but_slopes_are_kept() {
        let (w, h) = (30, 20);
        // Left half a plane at 0.40 m, right half at 0.45 m, a column of mixed pixels at
        // x = 15 halfway between; a gentle slope in y everywhere.
        let depth: Vec<f64> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let base = if x < 15 { 0.40 } else if x == 15 { 0.425 } else { 0.45 };
                base + 0.0005 * y as f64
            })
            .collect();
        let frames = vec![frame_from(&depth, w, h, 100); 3];
        let avg = acquire(&frames, &intrinsics(w, h), &AcquisitionConfig::default()).expect("acquire");
        assert_eq!(avg.stats.flying_pixels, h);
        for y in 0..h {
            assert!(avg.depth_m.get(15, y).is_nan());
            assert!(avg.depth_m.get(14, y).is_finite() && avg.depth_m.get(16, y).is_finite());
        }
    }
}
