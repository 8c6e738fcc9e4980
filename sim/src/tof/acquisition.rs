//! An acquisition: `N` frames of one camera at one pose, as the driver delivers them
//! (Coord3D_C16 depth, 16-bit intensity and confidence), plus ground truth on the side.
//!
//! The static scene is rendered once per acquisition: every pixel's sub-rays are cast, their
//! direct returns and the interpolated indirect (multipath) light are summed as complex
//! phasors per modulation frequency, and the systematic errors rotate that phasor. Each frame
//! then only draws phasor noise (one random stream per frame and row), demodulates and
//! unwraps (the private `demodulation` module, eight pixels at a time),
//! converts the radial range to depth along the optical axis with the *reported* lens,
//! quantises, and applies the driver's confidence threshold and flying-pixel filter.
//!
//! Confidence is 64 counts per unit of phase SNR (`|Z| / σ`, where `σ` is the per-component
//! phasor noise): the phase sigma is `1 / SNR` radians, so confidence maps directly to the
//! per-frame depth sigma `c / (4π f) / SNR`. Saturated pixels get intensity 65535,
//! confidence 0, and a depth computed from the clipped tap charges (garbage, as a real
//! sensor's), which the confidence threshold then removes.

use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use wide::f32x8;

use super::camera::{Camera, SPEED_OF_LIGHT_M_PER_S};
use super::demodulation::{Demodulator, LANES, phase_of};
use super::multipath::{IndirectField, SurfaceSample};
use super::noise::{phasor_sigma_e, stream_rng, Ziggurat};
use super::raster::SampledRays;
use super::scene::{Hit, Scene};
use super::systematic::ThermalState;
use super::TofError;

/// Confidence counts per unit of phase SNR.
pub const CONFIDENCE_PER_SNR: f64 = 64.0;

/// Farthest range a ray is cast, metres (beyond every mode's unambiguous range).
const MAX_RANGE_M: f64 = 20.0;

/// One frame as the driver delivers it; images are row-major, `width x height`, row 0 at the
/// top.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Coord3D_C16 depth along the optical axis: `depth_m = count · scale + offset`,
    /// 0 = invalid.
    pub depth_c16: Vec<u16>,
    /// Amplitude ("intensity") image, counts.
    pub intensity: Vec<u16>,
    /// Confidence, counts (higher is better; 0 below the threshold or saturated).
    pub confidence: Vec<u16>,
}

/// The camera pose in the world, as `meta.json` writes it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseMeta {
    /// Position of the optical centre, metres, world frame.
    pub position_m: [f64; 3],
    /// Orientation of the optical frame in the world, unit quaternion `[w, x, y, z]`.
    pub quaternion_wxyz: [f64; 4],
}

impl PoseMeta {
    /// The meta record of `world_from_camera`.
    pub fn from_isometry(world_from_camera: &Isometry3<f64>) -> Self {
        let q = world_from_camera.rotation;
        let t = world_from_camera.translation.vector;
        Self {
            position_m: [t.x, t.y, t.z],
            quaternion_wxyz: [q.w, q.i, q.j, q.k],
        }
    }
}

/// Camera metadata with exactly the flat keys of `meta.json` (ARCHITECTURE.md): the
/// *reported* intrinsics, mode, exposure, frame count, C16 scale and offset, and the pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraMeta {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length x, pixels.
    pub fx: f64,
    /// Focal length y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// `[k1, k2, p1, p2, k3]`, OpenCV order.
    pub distortion: [f64; 5],
    /// Operating mode name, e.g. `"1250mm"`.
    pub mode: String,
    /// Modulation frequencies, MHz.
    pub modulation_mhz: Vec<f64>,
    /// Exposure time, microseconds.
    pub exposure_us: f64,
    /// Number of frames in the acquisition.
    pub frames: usize,
    /// Metres per C16 count.
    pub depth_scale_m_per_count: f64,
    /// Metres added to `count · scale`.
    pub depth_offset_m: f64,
    /// World from camera optical frame (present in sim renders, absent in a real cell).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub pose: Option<PoseMeta>,
}

/// Ground truth per pixel, from the ray through the pixel centre and the camera's true lens
/// and pose. NaN (or `u32::MAX` for the cell id) where the ray hits nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruth {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Radial range from the optical centre, metres.
    pub range_m: Vec<f32>,
    /// Depth along the true optical axis, metres.
    pub depth_m: Vec<f32>,
    /// Hit point, world frame, metres.
    pub point_world_m: Vec<[f32; 3]>,
    /// Unit surface normal, world frame (facing the camera).
    pub normal_world: Vec<[f32; 3]>,
    /// [`SurfaceGrid`](crate::surface::SurfaceGrid) cell id, `u32::MAX` for primitives and
    /// misses.
    pub cell_id: Vec<u32>,
    /// Incidence angle between the ray and the surface normal, radians.
    pub incidence_rad: Vec<f32>,
    /// Whether the pixel saturated (its noiseless tap charge exceeded the full well).
    pub saturated: Vec<bool>,
}

/// `N` frames of one camera at one pose, its metadata and the ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Acquisition {
    /// What the driver reports (reported intrinsics, mode, ...); `pose` is the true pose.
    pub meta: CameraMeta,
    /// The frames, in capture order.
    pub frames: Vec<Frame>,
    /// Ground truth.
    pub truth: GroundTruth,
}

impl Acquisition {
    /// Depth along the optical axis averaged over the frames in which the pixel is valid,
    /// metres; NaN where it is valid in none.
    pub fn mean_depth_m(&self) -> Vec<f32> {
        let (scale, offset) = (self.meta.depth_scale_m_per_count, self.meta.depth_offset_m);
        let n = self.truth.range_m.len();
        (0..n)
            .map(|p| {
                let (sum, count) = self.frames.iter().fold((0.0f64, 0u32), |(s, c), f| {
                    let v = f.depth_c16[p];
                    if v == 0 { (s, c) } else { (s + f64::from(v) * scale + offset, c + 1) }
                });
                if count == 0 { f32::NAN } else { (sum / f64::from(count)) as f32 }
            })
            .collect()
    }

    /// Intensity averaged over all frames, counts.
    pub fn mean_intensity(&self) -> Vec<f32> {
        self.mean_of(|f| &f.intensity)
    }

    /// Confidence averaged over all frames, counts.
    pub fn mean_confidence(&self) -> Vec<f32> {
        self.mean_of(|f| &f.confidence)
    }

    fn mean_of(&self, image: impl Fn(&Frame) -> &Vec<u16>) -> Vec<f32> {
        let n = self.truth.range_m.len();
        let mut sum = vec![0.0f64; n];
        for f in &self.frames {
            for (s, &v) in sum.iter_mut().zip(image(f)) {
                *s += f64::from(v);
            }
        }
        let frames = self.frames.len().max(1) as f64;
        sum.into_iter().map(|s| (s / frames) as f32).collect()
    }
}

/// The noiseless state of one pixel for the whole acquisition.
#[derive(Debug, Clone, Copy, Default)]
struct StaticPixel {
    /// Demodulated phasor `c_d · A · e^{iθ}` `[re, im]` per frequency, electrons.
    phasor: [[f32; 2]; 2],
    /// Noise sigma per quadrature component, electrons.
    sigma: f32,
    /// Confidence counts per electron of measured amplitude (`64 / σ`).
    confidence_per_e: f32,
    saturated: bool,
}

impl Camera {
    /// The `meta.json` record of an acquisition of `frames` frames at `world_from_camera`.
    pub fn meta(&self, frames: usize, world_from_camera: Option<&Isometry3<f64>>) -> CameraMeta {
        let cfg = self.config();
        let k = &cfg.reported;
        CameraMeta {
            width: k.width,
            height: k.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            distortion: k.distortion.as_array(),
            mode: cfg.mode.name().into(),
            modulation_mhz: cfg.mode.modulation_hz().iter().map(|f| f / 1e6).collect(),
            exposure_us: cfg.exposure.micros(),
            frames,
            depth_scale_m_per_count: cfg.driver.depth_scale_m_per_count,
            depth_offset_m: cfg.driver.depth_offset_m,
            pose: world_from_camera.map(PoseMeta::from_isometry),
        }
    }

    /// Renders an acquisition of `frames` frames of `scene` with the camera's optical frame
    /// at `world_from_camera` (the *true* pose), at sensor temperature `thermal`, drawing the
    /// temporal noise from `noise_seed`. The result is bit-identical for the same inputs
    /// whatever the number of threads.
    pub fn acquire(
        &self,
        scene: &Scene<'_>,
        world_from_camera: &Isometry3<f64>,
        frames: usize,
        thermal: &ThermalState,
        noise_seed: u64,
    ) -> Result<Acquisition, TofError> {
        if !(1..=10_000).contains(&frames) {
            return Err(TofError::range("frames", frames as f64, "1 to 10000"));
        }
        if !thermal.sensor_temperature_c.is_finite() {
            return Err(TofError::range("sensor_temperature_c", thermal.sensor_temperature_c, "a finite temperature"));
        }
        let (w, h) = (self.config().reported.width as usize, self.config().reported.height as usize);
        let centre_hits = self.cast_centre_rays(scene, world_from_camera);
        let truth = self.ground_truth(&centre_hits, world_from_camera);
        let statics = self.render_static(scene, world_from_camera, &centre_hits, thermal);
        let mut truth = truth;
        truth.saturated = statics.iter().map(|s| s.saturated).collect();
        let frames: Vec<Frame> = (0..frames)
            .into_par_iter()
            .map(|f| self.render_frame(&statics, w, h, noise_seed, f as u64))
            .collect();
        Ok(Acquisition {
            meta: self.meta(frames.len(), Some(world_from_camera)),
            frames,
            truth,
        })
    }

    fn cast_centre_rays(&self, scene: &Scene<'_>, world_from_camera: &Isometry3<f64>) -> Vec<Option<(Hit, Vector3<f64>)>> {
        let sampled = SampledRays::new(scene, self.true_intrinsics(), world_from_camera, 1, &self.centre_rays, MAX_RANGE_M);
        (0..self.centre_rays.len())
            .into_par_iter()
            .map(|i| {
                let (hit, dir) = sampled.hit(i);
                hit.map(|h| (h, dir))
            })
            .collect()
    }

    fn ground_truth(&self, hits: &[Option<(Hit, Vector3<f64>)>], world_from_camera: &Isometry3<f64>) -> GroundTruth {
        let k = &self.config().reported;
        let n = hits.len();
        let mut t = GroundTruth {
            width: k.width,
            height: k.height,
            range_m: vec![f32::NAN; n],
            depth_m: vec![f32::NAN; n],
            point_world_m: vec![[f32::NAN; 3]; n],
            normal_world: vec![[f32::NAN; 3]; n],
            cell_id: vec![u32::MAX; n],
            incidence_rad: vec![f32::NAN; n],
            saturated: vec![false; n],
        };
        for (p, hit) in hits.iter().enumerate() {
            let Some((hit, dir)) = hit else { continue };
            let in_camera = world_from_camera.inverse_transform_point(&hit.point_world);
            t.range_m[p] = hit.range_m as f32;
            t.depth_m[p] = in_camera.z as f32;
            t.point_world_m[p] = hit.point_world.coords.map(|c| c as f32).into();
            t.normal_world[p] = hit.normal_world.map(|c| c as f32).into();
            t.cell_id[p] = hit.cell_id;
            t.incidence_rad[p] = hit.cos_incidence(dir).acos() as f32;
        }
        t
    }

    fn render_static(
        &self,
        scene: &Scene<'_>,
        world_from_camera: &Isometry3<f64>,
        centre_hits: &[Option<(Hit, Vector3<f64>)>],
        thermal: &ThermalState,
    ) -> Vec<StaticPixel> {
        let cfg = self.config();
        let (w, h) = (cfg.reported.width as usize, cfg.reported.height as usize);
        let window_t = cfg.window.map_or(1.0, |win| win.transmittance);
        let model = cfg.radiometry.at(cfg.exposure.seconds(), window_t);
        let freqs = cfg.mode.modulation_hz();
        let k_f: Vec<f64> = freqs.iter().map(|f| 2.0 * std::f64::consts::PI * f / SPEED_OF_LIGHT_M_PER_S).collect();
        let lens = self.true_intrinsics();
        let field = cfg.multipath.enabled.then(|| {
            let samples: Vec<Option<SurfaceSample>> = centre_hits
                .iter()
                .zip(&self.centre_rays)
                .map(|(hit, ray_cam)| {
                    hit.map(|(hit, dir)| {
                        let cos = hit.cos_incidence(&dir);
                        SurfaceSample {
                            point: hit.point_world.coords.map(|c| c as f32).into(),
                            normal: hit.normal_world.map(|c| c as f32).into(),
                            range_m: hit.range_m as f32,
                            albedo_eff: model.evaluate(f64::from(hit.albedo), f64::from(hit.water_film), cos, hit.range_m).albedo_eff as f32,
                            solid_angle_sr: (f64::from(ray_cam[2]).powi(3) / (lens.fx * lens.fy)) as f32,
                        }
                    })
                })
                .collect();
            IndirectField::compute(&samples, w, h, &cfg.multipath, freqs)
        });
        let n_sub = (cfg.sub_rays_per_axis * cfg.sub_rays_per_axis) as usize;
        let sampled = SampledRays::new(
            scene,
            lens,
            world_from_camera,
            cfg.sub_rays_per_axis as usize,
            &self.sub_rays,
            MAX_RANGE_M,
        );
        let rad = &cfg.radiometry;
        let sys = &cfg.systematic;
        let thermal_m = sys.thermal_bias_m(thermal.sensor_temperature_c);
        let mut out = vec![StaticPixel::default(); w * h];
        out.par_chunks_mut(w).enumerate().for_each(|(row, out_row)| {
            for (col, px) in out_row.iter_mut().enumerate() {
                let p = row * w + col;
                let indirect = field.as_ref().map(|f| f.at(col, row));
                let mut phasor = [[0.0f64; 2]; 2];
                let (mut active, mut background) = (0.0f64, 0.0f64);
                for i in p * n_sub..(p + 1) * n_sub {
                    let (hit, dir) = sampled.hit(i);
                    let Some(hit) = hit else { continue };
                    let cos = hit.cos_incidence(&dir);
                    let ret = model.evaluate(f64::from(hit.albedo), f64::from(hit.water_film), cos, hit.range_m);
                    let direct = ret.active_e;
                    active += direct;
                    background += model.ambient_electrons(ret.albedo_eff);
                    let ind_scale = model.active_scale * ret.albedo_eff;
                    for (f, kf) in k_f.iter().enumerate() {
                        // f32 trigonometry: the phase k r is below 50 rad within 20 m, so its
                        // f32 rounding stays under 4e-6 rad (1 µm).
                        let (s1, c1) = ((kf * hit.range_m) as f32).sin_cos();
                        let (s1, c1) = (f64::from(s1), f64::from(c1));
                        // Direct: e^{i 2 k r}; indirect: G · e^{i k r}.
                        let (c2, s2) = (c1 * c1 - s1 * s1, 2.0 * s1 * c1);
                        phasor[f][0] += direct * c2;
                        phasor[f][1] += direct * s2;
                        if let Some((g, _)) = indirect {
                            let (gr, gi) = (f64::from(g[f][0]), f64::from(g[f][1]));
                            phasor[f][0] += ind_scale * (gr * c1 - gi * s1);
                            phasor[f][1] += ind_scale * (gr * s1 + gi * c1);
                        }
                    }
                    if let Some((_, m)) = indirect {
                        active += ind_scale * f64::from(m);
                    }
                }
                let norm = 1.0 / n_sub as f64;
                active *= norm;
                background *= norm;
                for ph in &mut phasor {
                    ph[0] *= norm;
                    ph[1] *= norm;
                }
                // Systematic errors as a phase rotation per frequency.
                let amplitude = (phasor[0][0] * phasor[0][0] + phasor[0][1] * phasor[0][1]).sqrt();
                let offset_m = f64::from(self.fixed_pattern_m[p]) + sys.amplitude_bias_m(amplitude) + thermal_m;
                let mut saturated = false;
                for (f, kf) in k_f.iter().enumerate() {
                    let ph = &mut phasor[f];
                    let mag = (ph[0] * ph[0] + ph[1] * ph[1]).sqrt();
                    if mag == 0.0 {
                        continue;
                    }
                    let theta = f64::from(phase_of(ph[1] as f32, ph[0] as f32));
                    let theta = theta + 2.0 * kf * offset_m + sys.wiggling_rad(theta);
                    let (s, c) = (theta as f32).sin_cos();
                    *ph = [mag * f64::from(c), mag * f64::from(s)];
                    // Tap charges of four-phase sampling; clip at the full well.
                    let cd = rad.demodulation_contrast;
                    let mean = (active + background) / 4.0;
                    if mean + cd * mag / 2.0 > rad.tap_full_well_e {
                        saturated = true;
                        let q = |k: f64| (mean + cd * mag / 2.0 * (theta - k * std::f64::consts::FRAC_PI_2).cos()).min(rad.tap_full_well_e);
                        *ph = [(q(0.0) - q(2.0)) / cd, (q(1.0) - q(3.0)) / cd];
                    }
                }
                let sigma = phasor_sigma_e(active, background, rad.read_noise_e);
                *px = StaticPixel {
                    phasor: phasor.map(|p| p.map(|v| (v * rad.demodulation_contrast) as f32)),
                    sigma: sigma as f32,
                    confidence_per_e: (CONFIDENCE_PER_SNR / sigma) as f32,
                    saturated,
                };
            }
        });
        out
    }

    fn render_frame(&self, statics: &[StaticPixel], w: usize, h: usize, noise_seed: u64, frame: u64) -> Frame {
        let cfg = self.config();
        let freqs = cfg.mode.modulation_hz();
        let per_count = (1.0 / cfg.radiometry.electrons_per_count) as f32;
        let driver = &cfg.driver;
        let demodulator = Demodulator::new(freqs);
        let n_freq = freqs.len();
        let counts_per_m = (1.0 / driver.depth_scale_m_per_count) as f32;
        let offset_counts = (driver.depth_offset_m / driver.depth_scale_m_per_count) as f32;
        let threshold = if driver.confidence_threshold_enable { driver.confidence_threshold } else { 0 };
        let mut depth = vec![0u16; w * h];
        let mut intensity = vec![0u16; w * h];
        let mut confidence = vec![0u16; w * h];
        depth
            .par_chunks_mut(w)
            .zip(intensity.par_chunks_mut(w))
            .zip(confidence.par_chunks_mut(w))
            .enumerate()
            .for_each(|(row, ((d_row, i_row), c_row))| {
                let mut rng = stream_rng(noise_seed, "tof.frame_noise", frame, row as u64);
                let zig = Ziggurat::get();
                let statics = &statics[row * w..(row + 1) * w];
                let z_over_r = &self.z_over_r[row * w..(row + 1) * w];
                // The row's phasor noise, pixel by pixel and frequency by frequency.
                let noise: Vec<[f32; 2]> = (0..w * n_freq).map(|_| zig.pair(&mut rng)).collect();
                for start in (0..w).step_by(LANES) {
                    let lanes = LANES.min(w - start);
                    // Noisy demodulated phasors per frequency; lanes past the row's end stay 0.
                    let noisy = |f: usize, part: usize| {
                        f32x8::new(std::array::from_fn(|l| {
                            if l >= lanes || f >= n_freq {
                                return 0.0;
                            }
                            let s = &statics[start + l];
                            s.phasor[f][part] + s.sigma * noise[(start + l) * n_freq + f][part]
                        }))
                    };
                    let (re, im) = ([noisy(0, 0), noisy(1, 0)], [noisy(0, 1), noisy(1, 1)]);
                    let (range, amp) = demodulator.range_and_amplitude(&re, &im);
                    for l in 0..lanes {
                        let (col, s, range_m, amp) = (start + l, &statics[start + l], range[l], amp[l]);
                        // Casts saturate: negative counts become 0 (invalid), large ones 65535.
                        let z_counts = range_m * z_over_r[col] * counts_per_m - offset_counts;
                        let mut count = if z_counts >= 0.5 { (z_counts + 0.5) as u16 } else { 0 };
                        let (inten, mut conf) = if s.saturated {
                            (u16::MAX, 0u16)
                        } else {
                            ((amp * per_count + 0.5) as u16, (amp * s.confidence_per_e + 0.5) as u16)
                        };
                        if conf < threshold {
                            count = 0;
                            conf = 0;
                        }
                        d_row[col] = count;
                        i_row[col] = inten;
                        c_row[col] = conf;
                    }
                }
            });
        if driver.flying_pixels_removal_enable {
            let threshold = driver.flying_pixels_distance_threshold_m / driver.depth_scale_m_per_count;
            depth = remove_flying_pixels(&depth, w, h, threshold);
        }
        Frame {
            depth_c16: depth,
            intensity,
            confidence,
        }
    }
}

/// The flying-pixel filter: a pixel is invalidated when, for one of the four pairs of
/// opposite neighbours (horizontal, vertical, both diagonals) that are both inside the image
/// and valid, it differs from each of the two by more than `threshold_counts`. It removes
/// mixed pixels that lie between a foreground and a background, and isolated outliers, but
/// keeps the pixels on either side of a true depth edge. (LUCID documents only "invalid when
/// the distance from its surrounding pixels is larger than the threshold"; the pairing is
/// this model's reading of it.)
fn remove_flying_pixels(depth: &[u16], w: usize, h: usize, threshold_counts: f64) -> Vec<u16> {
    // Counts are integers: |a - b| > t  <=>  |a - b| > floor(t).
    let t = threshold_counts.floor().min(f64::from(u16::MAX)) as i32;
    let mut out = depth.to_vec();
    out.par_chunks_mut(w).enumerate().for_each(|(row, out_row)| {
        // Without branches (`&`, `|` on booleans), so that the interior loop vectorises; a
        // pixel of count 0 stays 0 whatever the test says.
        let far = |c: i32, n: u16| (n != 0) & ((c - i32::from(n)).abs() > t);
        if row == 0 || row + 1 >= h || w < 3 {
            // Border rows: only the pairs that lie inside the image.
            let at = |r: isize, k: isize| -> u16 {
                let inside = r >= 0 && k >= 0 && (r as usize) < h && (k as usize) < w;
                if inside { depth[r as usize * w + k as usize] } else { 0 }
            };
            for (col, out_px) in out_row.iter_mut().enumerate() {
                let c = i32::from(depth[row * w + col]);
                let (r, k) = (row as isize, col as isize);
                let pair = |a: u16, b: u16| far(c, a) && far(c, b);
                if c != 0
                    && (pair(at(r, k - 1), at(r, k + 1))
                        || pair(at(r - 1, k), at(r + 1, k))
                        || pair(at(r - 1, k - 1), at(r + 1, k + 1))
                        || pair(at(r - 1, k + 1), at(r + 1, k - 1)))
                {
                    *out_px = 0;
                }
            }
            return;
        }
        let (up, mid, down) = (&depth[(row - 1) * w..row * w], &depth[row * w..(row + 1) * w], &depth[(row + 1) * w..(row + 2) * w]);
        // Left and right columns: the vertical pair only.
        for col in [0, w - 1] {
            let c = i32::from(mid[col]);
            if c != 0 && far(c, up[col]) && far(c, down[col]) {
                out_row[col] = 0;
            }
        }
        for col in 1..w - 1 {
            let c = i32::from(mid[col]);
            let pair = |a: u16, b: u16| far(c, a) & far(c, b);
            let flying = pair(mid[col - 1], mid[col + 1])
                | pair(up[col], down[col])
                | pair(up[col - 1], down[col + 1])
                | pair(up[col + 1], down[col - 1]);
            out_row[col] = if flying { 0 } else { mid[col] };
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flying_pixel_filter_removes_in_between_pixels_only() {
        // Row: foreground 1000, one mixed 1100, background 1200 (counts); threshold 80.
        let (w, h) = (6, 3);
        let row = [1000u16, 1000, 1000, 1100, 1200, 1200];
        let depth: Vec<u16> = (0..h).flat_map(|_| row).collect();
        let out = remove_flying_pixels(&depth, w, h, 80.0);
        assert_eq!(&out[w..2 * w], &[1000, 1000, 1000, 0, 1200, 1200]);
    }
}
