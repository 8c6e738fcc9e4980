//! The spray nozzle: deposition along a timed TCP path.
//!
//! # Footprint
//! The nozzle (TCP origin) sprays along TCP z. The mass flux through a plane normal to the
//! axis at distance `D` is a circular Gaussian with `sigma = D tan(cone_half_angle) / 2`: the
//! nominal cone edge is at two sigma and holds 86 % of the mass. The footprint on the
//! heightfield is exact for that cone: a cell at height `h` is mapped to the reference plane
//! through the nozzle (central projection, factor `lambda = (z_n - h_ref) / (z_n - h)`), so
//! peaks closer to the nozzle catch a smaller, denser part of the jet and valleys a wider,
//! thinner one; the plane Gaussian is projected along the axis onto the horizontal, which
//! stretches it for a tilted nozzle.
//!
//! # Along-track integral
//! Consecutive poses on a straight, constant-velocity, constant-axis stretch are merged into
//! one segment. Over a segment the footprint centre moves linearly, so the mass per area at a
//! cell is the time integral of a Gaussian along a line, which is closed-form: an
//! `exp(-perpendicular distance^2 / 2)` times a difference of two `erf`s along the track. The
//! mass per area therefore falls as `1 / speed` exactly, and no time stepping is needed.
//!
//! # Rebound
//! The rebound fraction at a cell rises from `rebound_normal` at normal incidence to
//! `rebound_grazing` at 90 deg as `sin^2` of the angle between the incoming ray and the cell
//! normal. ACI 506R reports rebound of 5 to 15 % on flat and vertical surfaces for wet-mix
//! and up to 30 % or more for overhead/inclined work and dry-mix; rebound grows as the nozzle
//! deviates from perpendicular (ACI 506R; Ginouse & Jolin, "Mechanisms of placement in
//! sprayed concrete", Tunnelling and Underground Space Technology 58, 2016). The defaults
//! (10 % normal, 25 % at 45 deg, 40 % grazing) are an assumption within that range.
//!
//! # Flux variations
//! *Pulsation*: the flux is `Q (1 + a_p sin(2 pi f_p t + phi_p) + a_d sin(2 pi t / T_d + phi_d))`
//! with seeded phases: a pump stroke frequency and a slow drift (piston pumps deliver in
//! strokes; the values are assumptions). Across a cell, the footprint's passage averages the
//! modulation: each component is attenuated by `exp(-omega^2 sigma_t^2 / 2)` with `sigma_t`
//! the footprint's passage time, the exact result for a Gaussian window.
//! *Clumps*: lumps arrive as a Poisson process in time; each lands inside the footprint (a
//! draw from the footprint Gaussian) as a paraboloid cap with a log-normal diameter. Lumps are
//! extra to the continuous flux and do not rebound.
//!
//! After deposition, the `runoff` module lets the fresh layer flow where it exceeds the critical
//! thickness on steep slopes. Mass balance: `sprayed = deposited + rebound + off_grid`
//! (`off_grid`: the part of the footprint beyond the grid edge, plus run-off over the edge).

use nalgebra::{Matrix2, Point3, Vector2, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, LogNormal, Poisson, StandardNormal};
use rayon::prelude::*;
use serde::Deserialize;

use crate::error::{ProcessError, check_open_low, check_range};
use crate::grid::GridSpec;
use crate::material::{Layer, LayerMaterial, MaterialState};
use crate::maths::ErfTable;
use crate::noise::Fbm;
use crate::runoff::run_off;
use crate::tool_path::{TimedPose, validate_path};

/// Flux pulsation of the pump and slow drift of the delivery.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PulsationConfig {
    /// Relative amplitude of the pump-stroke modulation, `[0, 0.5]`.
    pub amplitude: f64,
    /// Pump-stroke frequency, Hz.
    pub frequency_hz: f64,
    /// Relative amplitude of the slow drift, `[0, 0.5]`.
    pub drift_amplitude: f64,
    /// Period of the slow drift, seconds.
    pub drift_period_s: f64,
}

impl Default for PulsationConfig {
    /// Assumptions: a twin-piston pump at about 20 strokes per minute per cylinder gives
    /// about 0.7 Hz; amplitudes of a few percent after the pulsation damper.
    fn default() -> Self {
        Self {
            amplitude: 0.08,
            frequency_hz: 0.7,
            drift_amplitude: 0.04,
            drift_period_s: 30.0,
        }
    }
}

/// Lumps in the sprayed stream.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClumpConfig {
    /// Mean number of lumps per second of spraying.
    pub rate_per_s: f64,
    /// Median lump diameter on the surface, metres.
    pub median_diameter_m: f64,
    /// Standard deviation of the natural log of the diameter.
    pub diameter_log_sigma: f64,
    /// Lump height over its diameter, `(0, 1]`.
    pub height_ratio: f64,
}

impl Default for ClumpConfig {
    /// Assumption: a well-mixed premix throws a lump every few seconds, about a centimetre
    /// across and a few millimetres high.
    fn default() -> Self {
        Self {
            rate_per_s: 0.3,
            median_diameter_m: 0.012,
            diameter_log_sigma: 0.35,
            height_ratio: 0.35,
        }
    }
}

/// The spray nozzle and its delivery.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NozzleConfig {
    /// Mean material flux leaving the nozzle, kg/s.
    pub flux_kg_per_s: f64,
    /// Half angle of the spray cone (two footprint sigmas), radians.
    pub cone_half_angle_rad: f64,
    /// Stand-off the mix's as-sprayed texture refers to, metres.
    pub nominal_standoff_m: f64,
    /// Smallest valid stand-off, metres.
    pub min_standoff_m: f64,
    /// Largest valid stand-off, metres.
    pub max_standoff_m: f64,
    /// Largest valid nozzle speed, m/s.
    pub max_speed_m_per_s: f64,
    /// Largest angle of the spray axis from straight down, degrees (the heightfield model).
    pub max_axis_tilt_deg: f64,
    /// Pump pulsation.
    pub pulsation: PulsationConfig,
    /// Lumps.
    pub clumps: ClumpConfig,
}

impl Default for NozzleConfig {
    /// Assumptions for a robot-held GFRC spray gun: 9 kg/min, 0.2 rad cone (a footprint sigma
    /// of 40 mm at 0.4 m stand-off).
    fn default() -> Self {
        Self {
            flux_kg_per_s: 0.15,
            cone_half_angle_rad: 0.2,
            nominal_standoff_m: 0.4,
            min_standoff_m: 0.1,
            max_standoff_m: 1.2,
            max_speed_m_per_s: 1.5,
            max_axis_tilt_deg: 60.0,
            pulsation: PulsationConfig::default(),
            clumps: ClumpConfig::default(),
        }
    }
}

impl NozzleConfig {
    /// Checks every parameter against its valid range.
    pub fn validate(&self) -> Result<(), ProcessError> {
        check_open_low("nozzle.flux_kg_per_s", self.flux_kg_per_s, 0.0, 5.0, "(0, 5] kg/s")?;
        check_range("nozzle.cone_half_angle_rad", self.cone_half_angle_rad, 0.01, 0.8, "[0.01, 0.8] rad")?;
        check_range("nozzle.min_standoff_m", self.min_standoff_m, 0.02, 3.0, "[0.02, 3] m")?;
        check_range("nozzle.max_standoff_m", self.max_standoff_m, self.min_standoff_m, 3.0, "[min_standoff_m, 3] m")?;
        check_range(
            "nozzle.nominal_standoff_m",
            self.nominal_standoff_m,
            self.min_standoff_m,
            self.max_standoff_m,
            "[min_standoff_m, max_standoff_m]",
        )?;
        check_open_low("nozzle.max_speed_m_per_s", self.max_speed_m_per_s, 0.0, 5.0, "(0, 5] m/s")?;
        check_range("nozzle.max_axis_tilt_deg", self.max_axis_tilt_deg, 0.0, 75.0, "[0, 75] deg")?;
        let p = &self.pulsation;
        check_range("nozzle.pulsation.amplitude", p.amplitude, 0.0, 0.5, "[0, 0.5]")?;
        check_open_low("nozzle.pulsation.frequency_hz", p.frequency_hz, 0.0, 100.0, "(0, 100] Hz")?;
        check_range("nozzle.pulsation.drift_amplitude", p.drift_amplitude, 0.0, 0.5, "[0, 0.5]")?;
        check_open_low("nozzle.pulsation.drift_period_s", p.drift_period_s, 0.0, 1e5, "(0, 1e5] s")?;
        let c = &self.clumps;
        check_range("nozzle.clumps.rate_per_s", c.rate_per_s, 0.0, 100.0, "[0, 100] per s")?;
        check_range("nozzle.clumps.median_diameter_m", c.median_diameter_m, 1e-3, 0.1, "[0.001, 0.1] m")?;
        check_range("nozzle.clumps.diameter_log_sigma", c.diameter_log_sigma, 0.0, 1.5, "[0, 1.5]")?;
        check_open_low("nozzle.clumps.height_ratio", c.height_ratio, 0.0, 1.0, "(0, 1]")?;
        Ok(())
    }

    /// Footprint sigma (in the plane normal to the axis) at stand-off `standoff_m`, metres.
    pub fn footprint_sigma_m(&self, standoff_m: f64) -> f64 {
        0.5 * standoff_m * self.cone_half_angle_rad.tan()
    }
}

/// What a spray call did (masses in kg).
#[derive(Debug, Clone, PartialEq)]
pub struct SprayReport {
    /// Mass that left the nozzle (continuous flux plus lumps).
    pub sprayed_kg: f64,
    /// Mass that stayed on the grid (after run-off).
    pub deposited_kg: f64,
    /// Mass that rebounded.
    pub rebound_kg: f64,
    /// Mass that missed the grid (footprint beyond the edge, run-off over the edge).
    pub off_grid_kg: f64,
    /// Mass moved by run-off on steep slopes.
    pub runoff_moved_kg: f64,
    /// Number of lumps.
    pub clump_count: usize,
    /// Mass of the lumps.
    pub clump_kg: f64,
    /// Number of straight segments the path was merged into.
    pub segments: usize,
    /// Spraying time, seconds.
    pub duration_s: f64,
    /// Path length of the nozzle divided by the duration, m/s.
    pub mean_speed_m_per_s: f64,
    /// Mean stand-off over the poses, metres.
    pub mean_standoff_m: f64,
}

/// Cut-off of the footprint in sigmas (a line deposit loses 5e-4 of its mass beyond 3.5 sigma).
/// The weights are evaluated in single precision (the thickness is stored as f32).
const CUTOFF_SIGMA: f64 = 3.5;
/// The cut-off as a squared Mahalanobis distance.
const CUTOFF_E: f32 = (CUTOFF_SIGMA * CUTOFF_SIGMA) as f32;
/// Samples of the flux modulation table per segment.
const FLUX_TABLE: usize = 33;
/// Smallest straightness tolerance for merging poses into a segment, metres.
const MERGE_MIN_TOLERANCE_M: f64 = 2e-4;
/// Straightness tolerance for merging as a fraction of the footprint sigma (a footprint placed
/// 5 % of sigma off changes the deposit by well under 1 %).
const MERGE_SIGMA_FRACTION: f64 = 0.05;
/// Axis tolerance for merging poses, radians (bounds the error of the footprint's shape).
const MERGE_AXIS_RAD: f64 = 0.05;
/// Largest number of poses merged into one segment.
const MERGE_MAX_POSES: usize = 256;

struct Segment {
    t0: f64,
    duration: f64,
    n0: Point3<f64>,
    n1: Point3<f64>,
    /// Mean nozzle height (world z) for the central projection.
    nz: f64,
    /// Reference plane height (world z) and axial distance to it.
    h_ref: f64,
    d_ref: f64,
    axis_xy: Vector2<f64>,
    a_inv: Matrix2<f64>,
    norm: f64,
    /// Nozzle displacement over the segment, xy.
    w: Vector2<f64>,
    /// Mass of the continuous flux over the segment (kg) times the modulation factor, tabulated
    /// over the segment's fraction `tau`.
    flux_table: [f64; FLUX_TABLE],
    iy: (usize, usize),
    ix: (usize, usize),
    /// Single-precision constants of the per-cell kernel (positions relative to `n0`, heights
    /// relative to the grid datum).
    kernel: Kernel,
}

/// The per-cell constants of a segment in single precision.
#[derive(Default)]
struct Kernel {
    nz: f32,
    height: f32,
    inv_height: f32,
    off_x: f32,
    off_y: f32,
    a00: f32,
    a01: f32,
    a11: f32,
    aw_x: f32,
    aw_y: f32,
    inv_a1: f32,
    k1: f32,
    moving: bool,
    scale: f32,
    w_x: f32,
    w_y: f32,
    dz: f32,
    d_ref: f32,
    t0: f32,
    duration: f32,
}

impl Segment {
    fn flux_at(&self, tau: f32) -> f32 {
        let f = tau.clamp(0.0, 1.0) * (FLUX_TABLE - 1) as f32;
        let k = (f as usize).min(FLUX_TABLE - 2);
        let u = f - k as f32;
        (self.flux_table[k] * f64::from(1.0 - u) + self.flux_table[k + 1] * f64::from(u)) as f32
    }

    fn kernel(&self, datum: f64) -> Kernel {
        let a1 = self.w.dot(&(self.a_inv * self.w));
        let aw = self.a_inv * self.w;
        Kernel {
            nz: (self.nz - datum) as f32,
            height: (self.nz - self.h_ref) as f32,
            inv_height: (1.0 / (self.nz - self.h_ref)) as f32,
            off_x: (self.axis_xy.x * self.d_ref) as f32,
            off_y: (self.axis_xy.y * self.d_ref) as f32,
            a00: self.a_inv[(0, 0)] as f32,
            a01: self.a_inv[(0, 1)] as f32,
            a11: self.a_inv[(1, 1)] as f32,
            aw_x: aw.x as f32,
            aw_y: aw.y as f32,
            inv_a1: if a1 > 1e-12 { (1.0 / a1) as f32 } else { 0.0 },
            k1: (0.5 * a1).sqrt() as f32,
            moving: a1 > 1e-12,
            scale: (self.norm * if a1 > 1e-12 { (std::f64::consts::PI / (2.0 * a1)).sqrt() } else { 1.0 }) as f32,
            w_x: self.w.x as f32,
            w_y: self.w.y as f32,
            dz: (self.n1.z - self.n0.z) as f32,
            d_ref: self.d_ref as f32,
            t0: self.t0 as f32,
            duration: self.duration as f32,
        }
    }
}

/// What the footprint of a segment meets on the grid: the surface snapshot (heights and
/// slopes) and the material's rebound, with the `erf` table the per-cell loop reads.
struct FootprintCells<'a> {
    grid: &'a GridSpec,
    base: &'a [f32],
    slope_x: &'a [f32],
    slope_y: &'a [f32],
    erf: ErfTable,
    inv_rho: f32,
    rebound_normal: f32,
    rebound_grazing: f32,
}

impl<'a> FootprintCells<'a> {
    fn new(grid: &'a GridSpec, base: &'a [f32], slope_x: &'a [f32], slope_y: &'a [f32], mat: &LayerMaterial) -> Self {
        Self {
            grid,
            base,
            slope_x,
            slope_y,
            erf: ErfTable::new(),
            inv_rho: (1.0 / mat.density_kg_per_m3) as f32,
            rebound_normal: mat.rebound_normal as f32,
            rebound_grazing: mat.rebound_grazing as f32,
        }
    }

    /// Adds segment `s`'s deposit to row `iy`: thickness to `row`, deposit-weighted time to
    /// `row_t` and deposit-weighted stand-off to `row_d`. Returns the rebounded mass per unit
    /// area summed over the row's cells.
    fn deposit_row(&self, s: &Segment, iy: usize, row: &mut [f32], row_t: &mut [f32], row_d: &mut [f32]) -> f32 {
        let k = &s.kernel;
        let dy = (self.grid.y_m(iy) - s.n0.y) as f32;
        let mut seg_rebound = 0.0f32;
        for ix in s.ix.0..=s.ix.1 {
            let i = iy * self.grid.nx + ix;
            let dx = (self.grid.x_m(ix) - s.n0.x) as f32;
            let h = self.base[i];
            let denom = k.nz - h;
            if denom < 0.05 * k.height {
                continue;
            }
            // Central projection onto the reference plane; the along-track
            // quadratic form in tau is a tau^2 - 2 b tau + c with a = lambda^2 a1.
            let lambda = k.height / denom;
            let inv_lambda = denom * k.inv_height;
            let (rx, ry) = (dx * lambda - k.off_x, dy * lambda - k.off_y);
            let c = k.a00 * rx * rx + 2.0 * k.a01 * rx * ry + k.a11 * ry * ry;
            let (mass_area, tau) = if k.moving {
                let bw = k.aw_x * rx + k.aw_y * ry;
                let e = c - bw * bw * k.inv_a1;
                if e > CUTOFF_E {
                    continue;
                }
                let m = bw * k.inv_a1 * inv_lambda;
                let kk = lambda * k.k1;
                let (lo, hi) = (-kk * m, kk * (1.0 - m));
                let span = if lo > 3.9 || hi < -3.9 {
                    continue;
                } else if lo < -3.9 && hi > 3.9 {
                    2.0
                } else {
                    self.erf.at(hi) - self.erf.at(lo)
                };
                let tau = m.clamp(0.0, 1.0);
                // lambda^2 (area scaling) / lambda (sqrt(pi / 2a)) = lambda.
                (lambda * k.scale * (-0.5 * e).exp() * span * s.flux_at(tau), tau)
            } else {
                if c > CUTOFF_E {
                    continue;
                }
                (lambda * lambda * k.scale * (-0.5 * c).exp() * s.flux_at(0.5), 0.5)
            };
            // Incidence: ray from the nozzle at closest approach to the cell.
            let (px, py, pz) = (dx - k.w_x * tau, dy - k.w_y * tau, h - k.nz - k.dz * tau);
            let (gx, gy) = (self.slope_x[i], self.slope_y[i]);
            let n_dot = pz - gx * px - gy * py;
            let cos2 = n_dot * n_dot / ((1.0 + gx * gx + gy * gy) * (px * px + py * py + pz * pz));
            let rebound_frac = self.rebound_normal + (self.rebound_grazing - self.rebound_normal) * (1.0 - cos2);
            seg_rebound += mass_area * rebound_frac;
            let dt = mass_area * (1.0 - rebound_frac) * self.inv_rho;
            row[ix] += dt;
            row_t[ix] += dt * (k.t0 + tau * k.duration);
            row_d[ix] += dt * k.d_ref * inv_lambda;
        }
        seg_rebound
    }
}

struct Modulation {
    comps: [(f64, f64, f64); 2], // (amplitude, omega, phase)
}

impl Modulation {
    fn integral(&self, t0: f64, t1: f64) -> f64 {
        let mut m = t1 - t0;
        for &(a, w, phi) in &self.comps {
            m += a * ((w * t0 + phi).cos() - (w * t1 + phi).cos()) / w;
        }
        m
    }
}

impl MaterialState {
    /// Sprays `layer` along `poses` (true TCP poses, nozzle at the TCP origin, spraying along
    /// TCP z), drawing pulsation phases, texture and lumps from `rng`. Moves the clock to the
    /// last pose.
    pub fn spray(&mut self, layer: Layer, nozzle: &NozzleConfig, poses: &[TimedPose], rng: &mut ChaCha8Rng) -> Result<SprayReport, ProcessError> {
        nozzle.validate()?;
        validate_path(poses, nozzle.max_axis_tilt_deg, nozzle.max_speed_m_per_s)?;
        self.check_path_start(poses)?;
        let grid = *self.grid();
        let n = grid.len();
        let mat = self.config().layer(layer).clone();
        let base: Vec<f32> = (0..n).into_par_iter().map(|i| self.smooth_height(i)).collect();
        let datum = grid.origin_m.z;

        // Stand-off of every pose (ray to the heightfield, fixed-point on the local height).
        let mut standoffs = Vec::with_capacity(poses.len());
        for (index, p) in poses.iter().enumerate() {
            let standoff_m = impact_distance(&grid, &base, p);
            if !(standoff_m >= nozzle.min_standoff_m && standoff_m <= nozzle.max_standoff_m) {
                return Err(ProcessError::StandOff {
                    index,
                    standoff_m,
                    min_m: nozzle.min_standoff_m,
                    max_m: nozzle.max_standoff_m,
                });
            }
            standoffs.push(standoff_m);
        }

        let puls = &nozzle.pulsation;
        let modulation = Modulation {
            comps: [
                (puls.amplitude, std::f64::consts::TAU * puls.frequency_hz, rng.random::<f64>() * std::f64::consts::TAU),
                (puls.drift_amplitude, std::f64::consts::TAU / puls.drift_period_s, rng.random::<f64>() * std::f64::consts::TAU),
            ],
        };
        let texture_seed: u64 = rng.random();

        let (hmin, hmax) = base
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), h| (a.min(*h), b.max(*h)));
        let (hmin, hmax) = (datum + f64::from(hmin), datum + f64::from(hmax));
        let segments = merge_segments(poses, &standoffs, nozzle)
            .into_iter()
            .map(|(i0, i1)| build_segment(&grid, nozzle, &poses[i0], &poses[i1], standoffs[i0], &modulation, (hmin, hmax)))
            .collect::<Vec<_>>();
        let sprayed_flux_kg: f64 = segments
            .iter()
            .map(|s| nozzle.flux_kg_per_s * modulation.integral(s.t0, s.t0 + s.duration))
            .sum();

        // Surface slopes of the snapshot, for the incidence angle.
        let (mut slope_x, mut slope_y) = (vec![0.0f32; n], vec![0.0f32; n]);
        slope_x
            .par_chunks_mut(grid.nx)
            .zip(slope_y.par_chunks_mut(grid.nx))
            .enumerate()
            .for_each(|(iy, (sx, sy))| {
                for ix in 0..grid.nx {
                    (sx[ix], sy[ix]) = grid.gradient(&base, ix, iy);
                }
            });

        // Per-row deposition: thickness, deposit-weighted time and stand-off.
        let cells = FootprintCells::new(&grid, &base, &slope_x, &slope_y, &mat);
        let mut fresh = vec![0.0f32; n];
        let mut acc_t = vec![0.0f32; n];
        let mut acc_d = vec![0.0f32; n];
        let cell_area = grid.cell_area_m2();
        let rebound_kg: f64 = fresh
            .par_chunks_mut(grid.nx)
            .zip(acc_t.par_chunks_mut(grid.nx))
            .zip(acc_d.par_chunks_mut(grid.nx))
            .enumerate()
            .map(|(iy, ((row, row_t), row_d))| {
                segments
                    .iter()
                    .filter(|s| iy >= s.iy.0 && iy <= s.iy.1)
                    .map(|s| f64::from(cells.deposit_row(s, iy, row, row_t, row_d)) * cell_area)
                    .sum::<f64>()
            })
            .collect::<Vec<f64>>()
            .into_iter()
            .sum();

        let runoff = run_off(&grid, &base, &mut fresh, mat.yield_depth_m());

        // Lumps: Poisson in time, placed in the footprint.
        let duration_s: f64 = segments.iter().map(|s| s.duration).sum();
        let mut clump_count = 0usize;
        let mut clump_kg = 0.0f64;
        let mut clump_height = vec![0.0f32; 0];
        let cl = &nozzle.clumps;
        if cl.rate_per_s > 0.0 && duration_s > 0.0 {
            let count = Poisson::new(cl.rate_per_s * duration_s)
                .map(|p| p.sample(rng) as usize)
                .unwrap_or(0);
            let size = LogNormal::new(cl.median_diameter_m.ln(), cl.diameter_log_sigma.max(1e-9))
                .map_err(|_| ProcessError::Parameter {
                    name: "nozzle.clumps.diameter_log_sigma",
                    value: cl.diameter_log_sigma,
                    valid: "[0, 1.5]",
                })?;
            clump_height = vec![0.0f32; n];
            for _ in 0..count {
                let t = rng.random::<f64>() * duration_s;
                let (offset_a, offset_b): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
                let diameter: f64 = size.sample(rng).min(0.1);
                let (seg, tau) = locate(&segments, t);
                let centre = footprint_point(seg, tau, offset_a, offset_b);
                let radius = 0.5 * diameter;
                let height = cl.height_ratio * diameter;
                let mass = mat.density_kg_per_m3 * 0.5 * std::f64::consts::PI * radius * radius * height;
                clump_count += 1;
                clump_kg += mass;
                let t_abs = (seg.t0 + tau * seg.duration) as f32;
                stamp_clump(&grid, centre, radius, height, &mut fresh, &mut clump_height, &mut acc_t, &mut acc_d, t_abs, seg.d_ref as f32);
            }
        }

        self.merge_deposit(layer, nozzle, &fresh, &acc_t, &acc_d, &clump_height, texture_seed);
        let deposited_kg: f64 = fresh.iter().map(|v| f64::from(*v)).sum::<f64>() * cell_area * mat.density_kg_per_m3;
        let sprayed_kg = sprayed_flux_kg + clump_kg;
        let path_len: f64 = poses.windows(2).map(|w| (w[1].position() - w[0].position()).norm()).sum();
        let report = SprayReport {
            sprayed_kg,
            deposited_kg,
            rebound_kg,
            off_grid_kg: sprayed_kg - deposited_kg - rebound_kg,
            runoff_moved_kg: runoff.moved_m3 * mat.density_kg_per_m3,
            clump_count,
            clump_kg,
            segments: segments.len(),
            duration_s,
            mean_speed_m_per_s: path_len / duration_s,
            mean_standoff_m: standoffs.iter().sum::<f64>() / standoffs.len() as f64,
        };
        self.finish_path(poses);
        Ok(report)
    }

    /// Adds a fresh deposit to `layer` and updates the surface condition of the skin.
    #[allow(clippy::too_many_arguments)]
    fn merge_deposit(&mut self, layer: Layer, nozzle: &NozzleConfig, fresh: &[f32], acc_t: &[f32], acc_d: &[f32], clumps: &[f32], texture_seed: u64) {
        let grid = *self.grid();
        let cfg = self.config().clone();
        let mat = cfg.layer(layer).clone();
        let depth = cfg.surface_memory_depth_m as f32;
        let min_layer = cfg.min_layer_m as f32;
        let fbm = Fbm::new(texture_seed, mat.spray_texture_scale_m, 2);
        let nominal = nozzle.nominal_standoff_m as f32;
        let k = mat.standoff_exponent as f32;
        let sprayed_fibre = mat.sprayed_fibre_exposure as f32;
        let print_through = mat.fibre_print_through_m as f32;
        // Fibres of a fresh skin: the sprayed fraction, more where the layer is too thin to
        // cover them (see `LayerMaterial::fibre_print_through_m`).
        let fibre_target = |thickness: f32| {
            if print_through > 0.0 {
                sprayed_fibre + (1.0 - sprayed_fibre) * (1.0 - thickness / print_through).max(0.0)
            } else {
                sprayed_fibre
            }
        };
        let t = &mut self.truth;
        let (thick, time) = match layer {
            Layer::Gfrc => (&mut t.gfrc_m, &mut t.gfrc_time_s),
            Layer::Concrete => (&mut t.concrete_m, &mut t.concrete_time_s),
        };
        let nx = grid.nx;
        thick
            .par_chunks_mut(nx)
            .zip(time.par_chunks_mut(nx))
            .zip(t.texture_m.par_chunks_mut(nx))
            .zip(t.compaction.par_chunks_mut(nx))
            .zip(t.fibre_exposure.par_chunks_mut(nx))
            .zip(t.voids.par_chunks_mut(nx))
            .zip(t.mark_m.par_chunks_mut(nx))
            .zip(t.torn.par_chunks_mut(nx))
            .zip(t.finish.par_chunks_mut(nx))
            .zip(t.wet_time_s.par_chunks_mut(nx))
            .zip(t.clump_m.par_chunks_mut(nx))
            .enumerate()
            .for_each(|(iy, ((((((((((th, tm), tex), comp), fib), voi), mark), torn), fin), wet), clump))| {
                let mut texture = fbm.row(grid.y_m(iy));
                for ix in 0..nx {
                    let i = iy * nx + ix;
                    let d = fresh[i];
                    if d <= 0.0 {
                        continue;
                    }
                    let t_dep = acc_t[i] / d;
                    let standoff = (acc_d[i] / d).max(1e-3);
                    if th[ix] <= min_layer && th[ix] + d > min_layer {
                        tm[ix] = t_dep;
                    }
                    th[ix] += d;
                    let m = 1.0 - (-d / depth).exp();
                    let s = if k == 1.0 { standoff / nominal } else { (standoff / nominal).powf(k) };
                    let new_tex = mat.spray_rq_m as f32 * s * texture.at(grid.x_m(ix));
                    tex[ix] += m * (new_tex - tex[ix]);
                    comp[ix] += m * ((mat.sprayed_compaction as f32 / s).min(1.0) - comp[ix]);
                    voi[ix] += m * ((mat.sprayed_voids as f32 * s).min(1.0) - voi[ix]);
                    fib[ix] += m * (fibre_target(th[ix]) - fib[ix]);
                    mark[ix] *= 1.0 - m;
                    torn[ix] *= 1.0 - m;
                    fin[ix] *= 1.0 - m;
                    if m > 0.3 {
                        wet[ix] = wet[ix].max(t_dep);
                    }
                    if let Some(c) = clumps.get(i) {
                        clump[ix] += c;
                    }
                }
            });
    }
}

/// Distance along the working axis from the TCP to the heightfield `base` (relative heights),
/// found by fixed-point iteration on the local height (clamped at the grid edge).
pub(crate) fn impact_distance(grid: &crate::grid::GridSpec, base: &[f32], p: &TimedPose) -> f64 {
    let o = p.position();
    let d = p.working_axis();
    let mut h = grid.origin_m.z + grid.sample(base, o.x, o.y);
    let mut s = (o.z - h) / -d.z;
    for _ in 0..8 {
        let q = o + d * s;
        h = grid.origin_m.z + grid.sample(base, q.x, q.y);
        s = (o.z - h) / -d.z;
    }
    s
}

/// Greedy merge of consecutive poses into straight constant-velocity segments: a pose joins
/// the segment while every interior pose's nozzle position and footprint centre (impact point)
/// lie within `max(MERGE_MIN_TOLERANCE_M, MERGE_SIGMA_FRACTION * sigma)` of the segment's
/// linear interpolation in time, and its axis within `MERGE_AXIS_RAD`.
fn merge_segments(poses: &[TimedPose], standoffs: &[f64], nozzle: &NozzleConfig) -> Vec<(usize, usize)> {
    let cos_tol = MERGE_AXIS_RAD.cos();
    let impact: Vec<Point3<f64>> = poses.iter().zip(standoffs).map(|(p, s)| p.position() + p.working_axis() * *s).collect();
    let mut out = Vec::new();
    let mut i0 = 0;
    while i0 + 1 < poses.len() {
        let tol = (MERGE_SIGMA_FRACTION * nozzle.footprint_sigma_m(standoffs[i0])).max(MERGE_MIN_TOLERANCE_M);
        let mut i1 = i0 + 1;
        while i1 + 1 < poses.len() && i1 + 1 - i0 <= MERGE_MAX_POSES {
            let j = i1 + 1;
            let (p0, pj) = (&poses[i0], &poses[j]);
            let a0 = p0.working_axis();
            let span = pj.time_s - p0.time_s;
            let ok = a0.dot(&pj.working_axis()) >= cos_tol
                && (i0 + 1..j).all(|k| {
                    let f = (poses[k].time_s - p0.time_s) / span;
                    let nozzle_at = p0.position() + (pj.position() - p0.position()) * f;
                    let impact_at = impact[i0] + (impact[j] - impact[i0]) * f;
                    (poses[k].position() - nozzle_at).norm() <= tol && (impact[k] - impact_at).norm() <= tol
                });
            if !ok {
                break;
            }
            i1 = j;
        }
        out.push((i0, i1));
        i0 = i1;
    }
    out
}

fn build_segment(
    grid: &crate::grid::GridSpec,
    nozzle: &NozzleConfig,
    p0: &TimedPose,
    p1: &TimedPose,
    standoff0: f64,
    modulation: &Modulation,
    (hmin, hmax): (f64, f64),
) -> Segment {
    let axis = (p0.working_axis() + p1.working_axis()).normalize();
    let (n0, n1) = (p0.position(), p1.position());
    let nz = 0.5 * (n0.z + n1.z);
    let h_ref = n0.z + axis.z * standoff0;
    let d_ref = (nz - h_ref) / -axis.z;
    let sigma = nozzle.footprint_sigma_m(d_ref);
    // Basis of the plane normal to the axis, projected along the axis onto the horizontal.
    let e1 = axis.cross(&Vector3::x()).try_normalize(1e-9).unwrap_or_else(|| axis.cross(&Vector3::y()).normalize());
    let e2 = axis.cross(&e1);
    let proj = |e: Vector3<f64>| Vector2::new(e.x - axis.x * e.z / axis.z, e.y - axis.y * e.z / axis.z);
    let m = Matrix2::from_columns(&[proj(e1), proj(e2)]);
    let cov = m * m.transpose() * (sigma * sigma);
    let det = cov.determinant().max(1e-30);
    let a_inv = cov.try_inverse().unwrap_or_else(|| Matrix2::identity() / (sigma * sigma));
    let norm = 1.0 / (std::f64::consts::TAU * det.sqrt());
    let w = Vector2::new(n1.x - n0.x, n1.y - n0.y);
    let duration = p1.time_s - p0.time_s;
    let t0 = p0.time_s;
    let a1 = w.dot(&(a_inv * w));
    let q_t = nozzle.flux_kg_per_s * duration;
    let mut flux_table = [0.0f64; FLUX_TABLE];
    if a1 < 1e-12 {
        flux_table = [q_t * modulation.integral(t0, t0 + duration) / duration; FLUX_TABLE];
    } else {
        let sigma_t2 = duration * duration * (1.0 / a1).min(1.0 / 12.0);
        for (j, f) in flux_table.iter_mut().enumerate() {
            let t = t0 + duration * j as f64 / (FLUX_TABLE - 1) as f64;
            let mut factor = 1.0;
            for &(amp, omega, phi) in &modulation.comps {
                factor += amp * (-0.5 * omega * omega * sigma_t2).exp() * (omega * t + phi).sin();
            }
            *f = q_t * factor;
        }
    }
    // Bounding box: footprint capsule on the reference plane (the cut-off along the widest
    // direction), mapped back through the nozzle with the smallest and largest lambda.
    let eig = cov.symmetric_eigenvalues();
    let reach = CUTOFF_SIGMA * eig.max().max(0.0).sqrt();
    let c0 = Vector2::new(n0.x, n0.y) + Vector2::new(axis.x, axis.y) * d_ref;
    let c1 = c0 + w;
    let lo = Vector2::new(c0.x.min(c1.x) - reach, c0.y.min(c1.y) - reach);
    let hi = Vector2::new(c0.x.max(c1.x) + reach, c0.y.max(c1.y) + reach);
    let lambda_of = |h: f64| ((nz - h_ref) / (nz - h).max(0.05 * (nz - h_ref))).clamp(1e-3, 20.0);
    let (l_lo, l_hi) = (lambda_of(hmin), lambda_of(hmax));
    let mut bx = [f64::INFINITY, f64::NEG_INFINITY];
    let mut by = [f64::INFINITY, f64::NEG_INFINITY];
    for n in [n0, n1] {
        for l in [l_lo, l_hi] {
            for q in [lo, hi, Vector2::new(lo.x, hi.y), Vector2::new(hi.x, lo.y)] {
                let x = n.x + (q.x - n.x) / l;
                let y = n.y + (q.y - n.y) / l;
                bx = [bx[0].min(x), bx[1].max(x)];
                by = [by[0].min(y), by[1].max(y)];
            }
        }
    }
    let (fx0, fy0) = grid.cell_coords(bx[0], by[0]);
    let (fx1, fy1) = grid.cell_coords(bx[1], by[1]);
    let clampi = |v: f64, n: usize| v.clamp(0.0, (n - 1) as f64) as usize;
    let (ix, iy) = if fx1 < 0.0 || fy1 < 0.0 || fx0 > (grid.nx - 1) as f64 || fy0 > (grid.ny - 1) as f64 {
        ((1, 0), (1, 0)) // entirely off the grid: empty ranges
    } else {
        (
            (clampi(fx0.floor(), grid.nx), clampi(fx1.ceil(), grid.nx)),
            (clampi(fy0.floor(), grid.ny), clampi(fy1.ceil(), grid.ny)),
        )
    };
    let mut segment = Segment {
        t0,
        duration,
        n0,
        n1,
        nz,
        h_ref,
        d_ref,
        axis_xy: Vector2::new(axis.x, axis.y),
        a_inv,
        norm,
        w,
        flux_table,
        iy,
        ix,
        kernel: Kernel::default(),
    };
    segment.kernel = segment.kernel(grid.origin_m.z);
    segment
}

/// The segment and its fraction at time `t` counted from the start of spraying.
fn locate(segments: &[Segment], mut t: f64) -> (&Segment, f64) {
    for s in segments {
        if t <= s.duration {
            return (s, t / s.duration);
        }
        t -= s.duration;
    }
    let last = &segments[segments.len() - 1];
    (last, 1.0)
}

/// A point of the footprint on the reference plane: centre plus `(a, b)` standard normal
/// offsets along the principal axes of the footprint covariance.
fn footprint_point(s: &Segment, tau: f64, a: f64, b: f64) -> Vector2<f64> {
    let c = Vector2::new(s.n0.x, s.n0.y) + s.axis_xy * s.d_ref + s.w * tau;
    let cov = s.a_inv.try_inverse().unwrap_or_else(Matrix2::identity);
    let l = cov.cholesky().map(|ch| ch.l()).unwrap_or_else(Matrix2::zeros);
    c + l * Vector2::new(a, b)
}

/// Stamps a paraboloid lump onto the fresh deposit and the lump record.
#[allow(clippy::too_many_arguments)]
fn stamp_clump(
    grid: &crate::grid::GridSpec,
    centre: Vector2<f64>,
    radius: f64,
    height: f64,
    fresh: &mut [f32],
    clump: &mut [f32],
    acc_t: &mut [f32],
    acc_d: &mut [f32],
    t: f32,
    standoff: f32,
) {
    let (fx0, fy0) = grid.cell_coords(centre.x - radius, centre.y - radius);
    let (fx1, fy1) = grid.cell_coords(centre.x + radius, centre.y + radius);
    if fx1 < 0.0 || fy1 < 0.0 || fx0 > (grid.nx - 1) as f64 || fy0 > (grid.ny - 1) as f64 {
        return;
    }
    for iy in (fy0.ceil().max(0.0) as usize)..=(fy1.floor().min((grid.ny - 1) as f64) as usize) {
        for ix in (fx0.ceil().max(0.0) as usize)..=(fx1.floor().min((grid.nx - 1) as f64) as usize) {
            let r2 = ((grid.x_m(ix) - centre.x).powi(2) + (grid.y_m(iy) - centre.y).powi(2)) / (radius * radius);
            if r2 < 1.0 {
                let h = (height * (1.0 - r2)) as f32;
                let i = iy * grid.nx + ix;
                fresh[i] += h;
                clump[i] += h;
                acc_t[i] += h * t;
                acc_d[i] += h * standoff;
            }
        }
    }
}


