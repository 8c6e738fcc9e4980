//! Moulds: the heightfield the material is sprayed on.
//!
//! A [`Mould`] is a [`GridSpec`] and the mould surface height at every cell centre (metres
//! above the grid's datum `origin_m.z`). Three kinds are built here:
//! - flat ([`Mould::flat`]), as for the study's manual training samples;
//! - irregular ([`Mould::irregular`]): a Gaussian random surface by spectral synthesis with a
//!   power-law spectrum between two wavelengths, plus a few sharp cone peaks and V-shaped
//!   valleys, as the study's irregular mould had "sharp peaks and deep valleys";
//! - from a mesh ([`Mould::from_mesh`], [`Mould::from_mesh_file`]): the top surface of an
//!   OBJ/STL mesh rasterised onto the grid (the highest triangle over each cell centre).

use std::path::Path;
use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::Deserialize;

use crate::error::{ProcessError, check_range};
use crate::grid::{GridError, GridSpec};
use crate::mesh_io::{LengthUnit, MeshError, TriangleMesh};

/// Why a mould could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MouldError {
    /// The grid is invalid.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// The mesh could not be read or is invalid.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// A mould parameter is out of range.
    #[error(transparent)]
    Parameter(#[from] ProcessError),
    /// Some grid cells are not under any triangle of the mesh.
    #[error(
        "mesh {source_name}: {uncovered} of {total} grid cells are not under any triangle (first at cell {first:?}); the mould mesh must cover its bounding rectangle"
    )]
    MeshHoles {
        /// File name or description of the mesh.
        source_name: String,
        /// Number of uncovered cells.
        uncovered: usize,
        /// Number of grid cells.
        total: usize,
        /// First uncovered cell `(ix, iy)`.
        first: (usize, usize),
    },
    /// A height field has the wrong length or a non-finite value.
    #[error("mould heights: {message}")]
    Heights {
        /// What is wrong.
        message: String,
    },
}

/// Parameters of an irregular mould (all lengths in metres).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IrregularMouldConfig {
    /// RMS height of the random (spectral) part of the surface.
    pub rms_height_m: f64,
    /// Exponent `beta` of the power spectral density `S(f) ~ f^-beta` (2 to 4 is typical of
    /// natural and machined rough surfaces; 3 gives a Hurst exponent of 0.5 in 2D).
    pub spectral_exponent: f64,
    /// Shortest wavelength in the spectrum.
    pub min_wavelength_m: f64,
    /// Longest wavelength in the spectrum.
    pub max_wavelength_m: f64,
    /// Number of sharp cone-shaped peaks.
    pub peak_count: usize,
    /// Nominal peak height (each peak draws 0.7 to 1.3 times it).
    pub peak_height_m: f64,
    /// Nominal peak base radius (each peak draws 0.7 to 1.3 times it).
    pub peak_radius_m: f64,
    /// Number of V-shaped valleys (grooves along a random segment).
    pub valley_count: usize,
    /// Nominal valley depth.
    pub valley_depth_m: f64,
    /// Nominal valley half width at the surface.
    pub valley_half_width_m: f64,
    /// Nominal valley length.
    pub valley_length_m: f64,
}

impl Default for IrregularMouldConfig {
    /// Assumed values for a panel mould with features of centimetre to decimetre scale, slopes
    /// up to about 50 deg at the sharp features (the study gives no numbers for its mould).
    fn default() -> Self {
        Self {
            rms_height_m: 0.008,
            spectral_exponent: 3.0,
            min_wavelength_m: 0.02,
            max_wavelength_m: 0.4,
            peak_count: 6,
            peak_height_m: 0.04,
            peak_radius_m: 0.05,
            valley_count: 4,
            valley_depth_m: 0.03,
            valley_half_width_m: 0.025,
            valley_length_m: 0.25,
        }
    }
}

impl IrregularMouldConfig {
    /// Checks every parameter against its valid range.
    pub fn validate(&self) -> Result<(), ProcessError> {
        check_range("mould.rms_height_m", self.rms_height_m, 0.0, 0.1, "[0, 0.1] m")?;
        check_range("mould.spectral_exponent", self.spectral_exponent, 0.0, 6.0, "[0, 6]")?;
        check_range("mould.min_wavelength_m", self.min_wavelength_m, 1e-3, 1.0, "[0.001, 1] m")?;
        check_range(
            "mould.max_wavelength_m",
            self.max_wavelength_m,
            self.min_wavelength_m,
            10.0,
            "[min_wavelength_m, 10] m",
        )?;
        check_range("mould.peak_count", self.peak_count as f64, 0.0, 1000.0, "0 to 1000")?;
        check_range("mould.peak_height_m", self.peak_height_m, 0.0, 0.3, "[0, 0.3] m")?;
        check_range("mould.peak_radius_m", self.peak_radius_m, 1e-3, 1.0, "[0.001, 1] m")?;
        check_range("mould.valley_count", self.valley_count as f64, 0.0, 1000.0, "0 to 1000")?;
        check_range("mould.valley_depth_m", self.valley_depth_m, 0.0, 0.3, "[0, 0.3] m")?;
        check_range("mould.valley_half_width_m", self.valley_half_width_m, 1e-3, 1.0, "[0.001, 1] m")?;
        check_range("mould.valley_length_m", self.valley_length_m, 0.0, 5.0, "[0, 5] m")?;
        Ok(())
    }
}

/// A mould surface on a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Mould {
    grid: GridSpec,
    height_m: Vec<f32>,
}

impl Mould {
    /// A flat mould at the grid's datum height.
    pub fn flat(grid: GridSpec) -> Self {
        Self {
            height_m: vec![0.0; grid.len()],
            grid,
        }
    }

    /// A mould from explicit heights (metres above `grid.origin_m.z`, row-major).
    pub fn from_heights(grid: GridSpec, height_m: Vec<f32>) -> Result<Self, MouldError> {
        if height_m.len() != grid.len() {
            return Err(MouldError::Heights {
                message: format!("{} values given, the grid has {} cells", height_m.len(), grid.len()),
            });
        }
        if let Some(i) = height_m.iter().position(|h| !h.is_finite()) {
            return Err(MouldError::Heights {
                message: format!("height at cell {i} is not finite"),
            });
        }
        Ok(Self { grid, height_m })
    }

    /// An irregular mould: spectral synthesis plus sharp features, from `rng`.
    ///
    /// The random part is the real part of the inverse FFT of complex Gaussian amplitudes with
    /// `|A(f)| ~ f^(-beta/2)` inside `[1/max_wavelength, 1/min_wavelength]`, scaled to
    /// `rms_height_m`; it is periodic over the grid. Spectral rows draw from their own ChaCha
    /// streams, so the result does not depend on the thread count.
    pub fn irregular(grid: GridSpec, config: &IrregularMouldConfig, rng: &mut ChaCha8Rng) -> Result<Self, MouldError> {
        config.validate()?;
        let mut height_m = spectral_surface(&grid, config, rng.random());
        add_sharp_features(&grid, config, rng, &mut height_m);
        Ok(Self { grid, height_m })
    }

    /// The top surface of a mesh rasterised onto a grid of `cell_m` cells covering the mesh's
    /// bounding rectangle (cell centres inset by half a cell). The grid datum is the mesh's
    /// lowest z. Fails if any cell centre is not under a triangle.
    pub fn from_mesh(mesh: &TriangleMesh, cell_m: f64, source_name: &str) -> Result<Self, MouldError> {
        mesh.validate(source_name)?;
        let (lo, hi) = mesh.bounds();
        let nx = ((hi.x - lo.x) / cell_m + 1e-6).floor() as usize;
        let ny = ((hi.y - lo.y) / cell_m + 1e-6).floor() as usize;
        let origin = Vector3::new(lo.x + 0.5 * cell_m, lo.y + 0.5 * cell_m, lo.z);
        let grid = GridSpec::new(origin, cell_m, nx, ny)?;
        let mut height = vec![f32::NEG_INFINITY; grid.len()];
        for tri in &mesh.triangles {
            rasterise_triangle(&grid, tri.map(|i| mesh.vertices[i]), &mut height);
        }
        let uncovered: Vec<usize> = (0..height.len()).filter(|&i| height[i] == f32::NEG_INFINITY).collect();
        if let Some(&first) = uncovered.first() {
            return Err(MouldError::MeshHoles {
                source_name: source_name.to_string(),
                uncovered: uncovered.len(),
                total: grid.len(),
                first: (first % grid.nx, first / grid.nx),
            });
        }
        Ok(Self { grid, height_m: height })
    }

    /// Reads an OBJ/STL file (see [`TriangleMesh::from_file`]) and rasterises it
    /// ([`Mould::from_mesh`]).
    pub fn from_mesh_file(path: &Path, unit: LengthUnit, cell_m: f64) -> Result<Self, MouldError> {
        let mesh = TriangleMesh::from_file(path, unit)?;
        Self::from_mesh(&mesh, cell_m, &path.display().to_string())
    }

    /// The grid.
    pub fn grid(&self) -> &GridSpec {
        &self.grid
    }

    /// Mould surface height at every cell, metres above `grid().origin_m.z`.
    pub fn height_m(&self) -> &[f32] {
        &self.height_m
    }

    /// World position of the mould surface at the centre of cell `(ix, iy)`.
    pub fn point_world(&self, ix: usize, iy: usize) -> Point3<f64> {
        Point3::new(
            self.grid.x_m(ix),
            self.grid.y_m(iy),
            self.grid.origin_m.z + f64::from(self.height_m[iy * self.grid.nx + ix]),
        )
    }

    /// The mould's heights smoothed by a Gaussian of standard deviation `sigma_m` (separable,
    /// clamped at the grid's edges; `sigma_m` below half a cell returns the heights as they
    /// are): the mould without the detail finer than `sigma_m`, e.g. a face texture.
    pub fn smoothed_height_m(&self, sigma_m: f64) -> Vec<f32> {
        let (nx, ny) = (self.grid.nx, self.grid.ny);
        let sigma = sigma_m / self.grid.cell_m;
        if sigma < 0.5 {
            return self.height_m.clone();
        }
        let reach = (3.0 * sigma).ceil() as isize;
        let kernel: Vec<f64> = (-reach..=reach).map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp()).collect();
        let norm: f64 = kernel.iter().sum();
        let kernel: Vec<f64> = kernel.iter().map(|w| w / norm).collect();
        // One pass along a line of `n` values read through `line`, clamping at the ends.
        let blur = |line: &dyn Fn(usize) -> f32, n: usize, out: &mut [f32]| {
            for (i, o) in out.iter_mut().enumerate() {
                let v: f64 = kernel
                    .iter()
                    .enumerate()
                    .map(|(k, w)| w * f64::from(line((i as isize + k as isize - reach).clamp(0, n as isize - 1) as usize)))
                    .sum();
                *o = v as f32;
            }
        };
        let mut rows = vec![0.0f32; nx * ny];
        rows.par_chunks_mut(nx).enumerate().for_each(|(iy, out)| blur(&|ix| self.height_m[iy * nx + ix], nx, out));
        let mut cols = vec![0.0f32; nx * ny];
        cols.par_chunks_mut(ny).enumerate().for_each(|(ix, out)| blur(&|iy| rows[iy * nx + ix], ny, out));
        (0..nx * ny).map(|i| cols[(i % nx) * ny + i / nx]).collect()
    }

    /// Upward unit normal of the mould surface at cell `(ix, iy)`.
    pub fn normal(&self, ix: usize, iy: usize) -> Vector3<f64> {
        let (gx, gy) = self.grid.gradient(&self.height_m, ix, iy);
        Vector3::new(-f64::from(gx), -f64::from(gy), 1.0).normalize()
    }
}

fn spectral_surface(grid: &GridSpec, config: &IrregularMouldConfig, seed: u64) -> Vec<f32> {
    let (nx, ny) = (grid.nx, grid.ny);
    let (fmin, fmax) = (1.0 / config.max_wavelength_m, 1.0 / config.min_wavelength_m);
    let freq = |k: usize, n: usize| {
        let k = if k <= n / 2 { k as f64 } else { k as f64 - n as f64 };
        k / (n as f64 * grid.cell_m)
    };
    let mut spec = vec![Complex::new(0.0f64, 0.0); nx * ny];
    spec.par_chunks_mut(nx).enumerate().for_each(|(q, row)| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(q as u64);
        let fy = freq(q, ny);
        for (p, c) in row.iter_mut().enumerate() {
            let fx = freq(p, nx);
            let f = (fx * fx + fy * fy).sqrt();
            // Draw for every cell, so the stream position does not depend on the band.
            let (a, b): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
            if f >= fmin && f <= fmax {
                let amp = f.powf(-0.5 * config.spectral_exponent);
                *c = Complex::new(a * amp, b * amp);
            }
        }
    });
    let mut planner = FftPlanner::<f64>::new();
    let row_fft: Arc<dyn Fft<f64>> = planner.plan_fft_inverse(nx);
    let col_fft: Arc<dyn Fft<f64>> = planner.plan_fft_inverse(ny);
    spec.par_chunks_mut(nx).for_each(|row| row_fft.process(row));
    let mut cols = vec![Complex::new(0.0f64, 0.0); nx * ny];
    cols.par_chunks_mut(ny).enumerate().for_each(|(p, col)| {
        for (q, c) in col.iter_mut().enumerate() {
            *c = spec[q * nx + p];
        }
        col_fft.process(col);
    });
    let mut h: Vec<f64> = (0..nx * ny).map(|i| cols[(i % nx) * ny + i / nx].re).collect();
    let n = h.len() as f64;
    let mean = h.iter().sum::<f64>() / n;
    let rms = (h.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    let scale = if rms > 0.0 { config.rms_height_m / rms } else { 0.0 };
    h.iter_mut().for_each(|v| *v = (*v - mean) * scale);
    h.into_iter().map(|v| v as f32).collect()
}

fn add_sharp_features(grid: &GridSpec, c: &IrregularMouldConfig, rng: &mut ChaCha8Rng, h: &mut [f32]) {
    let (x0, y0) = (grid.x_m(0), grid.y_m(0));
    let (w, d) = (grid.x_m(grid.nx - 1) - x0, grid.y_m(grid.ny - 1) - y0);
    for _ in 0..c.peak_count {
        let (cx, cy) = (x0 + rng.random::<f64>() * w, y0 + rng.random::<f64>() * d);
        let height = c.peak_height_m * rng.random_range(0.7..1.3);
        let radius = c.peak_radius_m * rng.random_range(0.7..1.3);
        stamp(grid, h, [cx - radius, cy - radius], [cx + radius, cy + radius], |x, y| {
            let r = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
            height * (1.0 - r / radius).max(0.0)
        });
    }
    for _ in 0..c.valley_count {
        let (cx, cy) = (x0 + rng.random::<f64>() * w, y0 + rng.random::<f64>() * d);
        let angle = rng.random::<f64>() * std::f64::consts::PI;
        let half_len = 0.5 * c.valley_length_m * rng.random_range(0.7..1.3);
        let depth = c.valley_depth_m * rng.random_range(0.7..1.3);
        let half_width = c.valley_half_width_m * rng.random_range(0.7..1.3);
        let (ux, uy) = (angle.cos(), angle.sin());
        let reach = half_len + half_width;
        stamp(grid, h, [cx - reach, cy - reach], [cx + reach, cy + reach], |x, y| {
            let (dx, dy) = (x - cx, y - cy);
            let along = (dx * ux + dy * uy).clamp(-half_len, half_len);
            let dist = ((dx - along * ux).powi(2) + (dy - along * uy).powi(2)).sqrt();
            -depth * (1.0 - dist / half_width).max(0.0)
        });
    }
}

fn stamp(grid: &GridSpec, h: &mut [f32], lo: [f64; 2], hi: [f64; 2], f: impl Fn(f64, f64) -> f64) {
    let (fx0, fy0) = grid.cell_coords(lo[0], lo[1]);
    let (fx1, fy1) = grid.cell_coords(hi[0], hi[1]);
    let ix0 = fx0.floor().max(0.0) as usize;
    let iy0 = fy0.floor().max(0.0) as usize;
    let ix1 = (fx1.ceil().max(0.0) as usize).min(grid.nx - 1);
    let iy1 = (fy1.ceil().max(0.0) as usize).min(grid.ny - 1);
    for iy in iy0..=iy1 {
        for ix in ix0..=ix1 {
            h[iy * grid.nx + ix] += f(grid.x_m(ix), grid.y_m(iy)) as f32;
        }
    }
}

fn rasterise_triangle(grid: &GridSpec, p: [Point3<f64>; 3], height: &mut [f32]) {
    let (ax, ay) = grid.cell_coords(p[0].x, p[0].y);
    let (bx, by) = grid.cell_coords(p[1].x, p[1].y);
    let (cx, cy) = grid.cell_coords(p[2].x, p[2].y);
    let area = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay);
    if area.abs() < 1e-12 {
        return; // vertical or degenerate: covers no cell centre from above
    }
    let ix0 = ax.min(bx).min(cx).floor().max(0.0) as usize;
    let iy0 = ay.min(by).min(cy).floor().max(0.0) as usize;
    let ix1 = (ax.max(bx).max(cx).ceil().max(0.0) as usize).min(grid.nx - 1);
    let iy1 = (ay.max(by).max(cy).ceil().max(0.0) as usize).min(grid.ny - 1);
    // Edges shared by two triangles must not leave gaps: accept a tiny negative margin.
    let eps = -1e-9;
    for iy in iy0..=iy1 {
        for ix in ix0..=ix1 {
            let (x, y) = (ix as f64, iy as f64);
            let w0 = ((bx - x) * (cy - y) - (cx - x) * (by - y)) / area;
            let w1 = ((cx - x) * (ay - y) - (ax - x) * (cy - y)) / area;
            let w2 = 1.0 - w0 - w1;
            if w0 >= eps && w1 >= eps && w2 >= eps {
                let z = w0 * p[0].z + w1 * p[1].z + w2 * p[2].z - grid.origin_m.z;
                let cell = &mut height[iy * grid.nx + ix];
                *cell = cell.max(z as f32);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::component_rng;

    fn grid(n: usize) -> GridSpec {
        GridSpec::centred(Vector3::new(1.3, 0.0, 0.5), [n as f64 * 0.002, n as f64 * 0.002], 0.002).expect("grid")
    }

    #[test]
    fn smoothing_keeps_a_ramp_and_removes_a_fine_texture() {
        // A 10 % ramp along x with a 20 mm-wavelength, 2 mm texture on it, 2 mm cells.
        let g = grid(200);
        let heights = (0..g.len())
            .map(|i| {
                let x = (i % g.nx) as f64 * g.cell_m;
                (0.1 * x + 0.002 * (2.0 * std::f64::consts::PI * x / 0.02).sin()) as f32
            })
            .collect();
        let mould = Mould::from_heights(g, heights).expect("mould");
        let smooth = mould.smoothed_height_m(0.01);
        // Away from the clamped edges, only the ramp is left (the Gaussian's response at
        // 20 mm is exp(-2 pi^2 (10/20)^2), 7e-3).
        for ix in 40..160 {
            let i = 100 * g.nx + ix;
            let ramp = 0.1 * ix as f64 * g.cell_m;
            assert!((f64::from(smooth[i]) - ramp).abs() < 3e-5, "cell {ix}: {} vs {ramp}", smooth[i]);
        }
        assert_eq!(mould.smoothed_height_m(0.0005), mould.height_m(), "below half a cell: unchanged");
    }

    #[test]
    fn irregular_mould_has_requested_roughness_and_sharp_features() {
        let g = grid(250);
        let spectral_only = IrregularMouldConfig {
            peak_count: 0,
            valley_count: 0,
            ..Default::default()
        };
        let m = Mould::irregular(g, &spectral_only, &mut component_rng(1, "mould")).expect("mould");
        let n = m.height_m().len() as f64;
        let rms = (m.height_m().iter().map(|h| f64::from(*h).powi(2)).sum::<f64>() / n).sqrt();
        assert!((rms - 0.008).abs() < 1e-4, "rms {rms}");
        let full = Mould::irregular(g, &IrregularMouldConfig::default(), &mut component_rng(1, "mould")).expect("mould");
        let range = |m: &Mould| {
            let (lo, hi) = m
                .height_m()
                .iter()
                .fold((f32::MAX, f32::MIN), |(a, b), h| (a.min(*h), b.max(*h)));
            hi - lo
        };
        assert!(range(&full) > range(&m) + 0.03, "peaks and valleys widen the range");
        let again = Mould::irregular(g, &IrregularMouldConfig::default(), &mut component_rng(1, "mould")).expect("mould");
        assert_eq!(full, again, "same seed, same mould");
    }

    #[test]
    fn irregular_mould_is_thread_count_independent() {
        let g = grid(120);
        let c = IrregularMouldConfig::default();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool")
            .install(|| Mould::irregular(g, &c, &mut component_rng(9, "mould")).expect("mould"));
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .expect("pool")
            .install(|| Mould::irregular(g, &c, &mut component_rng(9, "mould")).expect("mould"));
        assert_eq!(one, two);
    }

    #[test]
    fn mesh_is_rasterised_to_its_top_surface() {
        // A tilted square (z = 0.1 x) as two triangles, 0.2 m x 0.1 m.
        let mesh = TriangleMesh {
            vertices: vec![
                Point3::new(1.0, 0.0, 0.5),
                Point3::new(1.2, 0.0, 0.52),
                Point3::new(1.2, 0.1, 0.52),
                Point3::new(1.0, 0.1, 0.5),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        };
        let m = Mould::from_mesh(&mesh, 0.001, "tilted").expect("mould");
        assert_eq!((m.grid().nx, m.grid().ny), (200, 100));
        for (ix, iy) in [(0, 0), (57, 31), (199, 99)] {
            let p = m.point_world(ix, iy);
            assert!((p.z - (0.5 + 0.1 * (p.x - 1.0))).abs() < 1e-6, "cell ({ix}, {iy}) z {}", p.z);
        }
        let mut holed = mesh.clone();
        holed.triangles.pop();
        let e = Mould::from_mesh(&holed, 0.001, "holed").expect_err("half covered");
        assert!(matches!(e, MouldError::MeshHoles { .. }), "{e}");
    }

    #[test]
    fn rejects_bad_mould_parameters() {
        let c = IrregularMouldConfig {
            min_wavelength_m: 0.5,
            max_wavelength_m: 0.1,
            ..Default::default()
        };
        let e = Mould::irregular(grid(20), &c, &mut component_rng(1, "m")).expect_err("bad band");
        assert!(e.to_string().contains("mould.max_wavelength_m"), "{e}");
    }
}
