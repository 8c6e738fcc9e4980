//! Coherent random fields: seeded value noise summed over octaves (fractal Brownian motion).
//!
//! The field is a pure function of the seed and the world position, so it is the same on any
//! grid, any thread and in any evaluation order. Lattice values are uniform in `[-1, 1]` and
//! interpolated with a quintic fade; the sum over octaves is normalised to unit variance, so an
//! amplitude parameter multiplying it is the field's RMS (Rq) directly.

use crate::maths::{fade, floor};
use crate::rng::{hash_unit, mix64};

/// A unit-variance fractal value-noise field with a given correlation scale.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fbm {
    seed: u64,
    inv_scale: f64,
    octaves: u32,
    norm: f32,
}

impl Fbm {
    /// A field whose coarsest lattice spacing is `scale_m`; each further octave halves the
    /// spacing and the amplitude.
    pub(crate) fn new(seed: u64, scale_m: f64, octaves: u32) -> Self {
        let octaves = octaves.max(1);
        // Variance of one octave: lattice variance 1/3 times the squared fade weights
        // averaged over the cell, per axis (the interpolation is separable).
        let n = 512;
        let per_axis: f64 = (0..n)
            .map(|k| {
                let w = fade((k as f64 + 0.5) / n as f64);
                (1.0 - w) * (1.0 - w) + w * w
            })
            .sum::<f64>()
            / n as f64;
        let one_octave = per_axis * per_axis / 3.0;
        let amp_sum: f64 = (0..octaves).map(|o| 0.25f64.powi(o as i32)).sum();
        Self {
            seed,
            inv_scale: 1.0 / scale_m,
            octaves,
            norm: (1.0 / (one_octave * amp_sum).sqrt()) as f32,
        }
    }

    /// The field at world position `(x_m, y_m)`: mean 0, variance 1.
    pub(crate) fn at(&self, x_m: f64, y_m: f64) -> f32 {
        let mut sum = 0.0f32;
        let mut amp = 1.0f32;
        let mut freq = self.inv_scale;
        for o in 0..self.octaves {
            sum += amp * value_noise(mix64(self.seed.wrapping_add(u64::from(o))), x_m * freq, y_m * freq);
            amp *= 0.5;
            freq *= 2.0;
        }
        sum * self.norm
    }
}

/// [`Fbm::at`] along one row of constant y: the hashed lattice values that neighbouring
/// points share (a texture lattice cell spans several grid cells) are computed once. Gives
/// the same values as [`Fbm::at`], bit for bit.
pub(crate) struct FbmRow {
    octaves: Vec<RowOctave>,
    norm: f32,
}

/// One octave of an [`FbmRow`]: its lattice row, y weight and the corners of the lattice
/// cell last used.
struct RowOctave {
    seed: u64,
    freq: f64,
    j: i64,
    v: f32,
    i: Option<i64>,
    corners: [f32; 4],
}

impl Fbm {
    /// The field along the row `y = y_m`, for evaluation at increasing or repeated x.
    pub(crate) fn row(&self, y_m: f64) -> FbmRow {
        let mut freq = self.inv_scale;
        let octaves = (0..self.octaves)
            .map(|o| {
                let y = y_m * freq;
                let fy = floor(y);
                let octave = RowOctave {
                    seed: mix64(self.seed.wrapping_add(u64::from(o))),
                    freq,
                    j: fy as i64,
                    v: fade(y - fy) as f32,
                    i: None,
                    corners: [0.0; 4],
                };
                freq *= 2.0;
                octave
            })
            .collect();
        FbmRow { octaves, norm: self.norm }
    }
}

impl FbmRow {
    /// The field at `(x_m, y)`.
    #[inline]
    pub(crate) fn at(&mut self, x_m: f64) -> f32 {
        let mut sum = 0.0f32;
        let mut amp = 1.0f32;
        for o in &mut self.octaves {
            let x = x_m * o.freq;
            let fx = floor(x);
            let i = fx as i64;
            if o.i != Some(i) {
                o.i = Some(i);
                o.corners = lattice_corners(o.seed, i, o.j);
            }
            sum += amp * bilinear(o.corners, fade(x - fx) as f32, o.v);
            amp *= 0.5;
        }
        sum * self.norm
    }
}

fn value_noise(seed: u64, x: f64, y: f64) -> f32 {
    let (fx, fy) = (floor(x), floor(y));
    let (i, j) = (fx as i64, fy as i64);
    bilinear(lattice_corners(seed, i, j), fade(x - fx) as f32, fade(y - fy) as f32)
}

/// The lattice values at the corners of cell `(i, j)`: `[v00, v10, v01, v11]`.
fn lattice_corners(seed: u64, i: i64, j: i64) -> [f32; 4] {
    [hash_unit(seed, i, j), hash_unit(seed, i + 1, j), hash_unit(seed, i, j + 1), hash_unit(seed, i + 1, j + 1)]
}

/// Bilinear interpolation of `[v00, v10, v01, v11]` at the (faded) cell coordinates `(u, v)`.
#[inline]
fn bilinear([v00, v10, v01, v11]: [f32; 4], u: f32, v: f32) -> f32 {
    let a = v00 + (v10 - v00) * u;
    let b = v01 + (v11 - v01) * u;
    a + (b - a) * v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_gives_the_field_bit_for_bit() {
        let f = Fbm::new(17, 4e-3, 2);
        for iy in [-3i32, 0, 5, 123] {
            let y = f64::from(iy) * 1e-3 - 0.3;
            let mut row = f.row(y);
            for ix in -50..200 {
                let x = 1.1 + f64::from(ix) * 1e-3;
                assert_eq!(row.at(x).to_bits(), f.at(x, y).to_bits(), "at ({x}, {y})");
            }
        }
    }

    fn stats(f: &Fbm, step: f64) -> (f64, f64) {
        let n = 300;
        let mut s = 0.0;
        let mut s2 = 0.0;
        for iy in 0..n {
            for ix in 0..n {
                let v = f64::from(f.at(ix as f64 * step, iy as f64 * step));
                s += v;
                s2 += v * v;
            }
        }
        let m = s / (n * n) as f64;
        (m, s2 / (n * n) as f64 - m * m)
    }

    #[test]
    fn fbm_has_unit_variance_and_zero_mean() {
        for octaves in [1, 3] {
            let f = Fbm::new(11, 0.004, octaves);
            let (m, var) = stats(&f, 0.0013);
            assert!(m.abs() < 0.05, "mean {m}");
            assert!((var - 1.0).abs() < 0.1, "octaves {octaves}: variance {var}");
        }
    }

    #[test]
    fn fbm_is_correlated_over_its_scale_and_not_beyond() {
        let f = Fbm::new(5, 0.01, 1);
        let corr = |lag: f64| {
            let mut s = 0.0;
            let n = 20_000;
            for k in 0..n {
                let x = k as f64 * 0.0137;
                s += f64::from(f.at(x, 0.3)) * f64::from(f.at(x + lag, 0.3));
            }
            s / n as f64
        };
        assert!(corr(0.001) > 0.9, "near lag correlation {}", corr(0.001));
        assert!(corr(0.03).abs() < 0.1, "far lag correlation {}", corr(0.03));
    }
}
