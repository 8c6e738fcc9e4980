//! Small image operations the validation analyses share: quadratic surface fits, Otsu's
//! threshold, binary erosion and min/max/median filters over valid pixels.

use gfs::image::Image;
use nalgebra::{DMatrix, DVector};

/// A rectangular region of interest, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Roi {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl Roi {
    /// A `width x height` region centred in an image of `image_width x image_height`.
    pub fn centred(image_width: usize, image_height: usize, width: usize, height: usize) -> Self {
        Self {
            x0: image_width.saturating_sub(width) / 2,
            y0: image_height.saturating_sub(height) / 2,
            width: width.min(image_width),
            height: height.min(image_height),
        }
    }

    /// The region cut out of `image`.
    pub fn crop<T: Clone>(&self, image: &Image<T>) -> Image<T> {
        let mut data = Vec::with_capacity(self.width * self.height);
        for y in self.y0..self.y0 + self.height {
            let row = y * image.width;
            data.extend_from_slice(&image.data[row + self.x0..row + self.x0 + self.width]);
        }
        Image {
            width: self.width,
            height: self.height,
            data,
        }
    }
}

/// A least-squares quadratic surface `z = f(x, y)` over an image's finite pixels.
#[derive(Debug, Clone)]
pub struct QuadraticFit {
    /// Coefficients of `1, x, y, x², xy, y²` (pixel coordinates).
    coef: [f64; 6],
    /// The image minus the surface (NaN stays NaN).
    pub residuals: Image<f64>,
}

impl QuadraticFit {
    /// Fits the finite pixels of `values`. `None` if fewer than six pixels are finite or the
    /// fit is singular.
    pub fn new(values: &Image<f64>) -> Option<Self> {
        let samples: Vec<(f64, f64, f64)> = (0..values.height)
            .flat_map(|y| (0..values.width).map(move |x| (x, y)))
            .filter_map(|(x, y)| {
                let z = *values.get(x, y);
                z.is_finite().then_some((x as f64, y as f64, z))
            })
            .collect();
        if samples.len() < 6 {
            return None;
        }
        let a = DMatrix::from_fn(samples.len(), 6, |i, j| basis(samples[i].0, samples[i].1)[j]);
        let b = DVector::from_iterator(samples.len(), samples.iter().map(|s| s.2));
        let solved = a.svd(true, true).solve(&b, 1e-12).ok()?;
        let coef: [f64; 6] = std::array::from_fn(|j| solved[j]);
        let surface = |x: f64, y: f64| -> f64 { basis(x, y).iter().zip(&coef).map(|(p, c)| p * c).sum() };
        let residuals = Image {
            width: values.width,
            height: values.height,
            data: values
                .data
                .iter()
                .enumerate()
                .map(|(i, &z)| z - surface((i % values.width) as f64, (i / values.width) as f64))
                .collect(),
        };
        Some(Self { coef, residuals })
    }

    /// The surface's gradient `(∂z/∂x, ∂z/∂y)` per pixel at the image's centre: how the
    /// plane is tilted (and, for depth under rounding, how many rounding steps it crosses).
    pub fn centre_gradient(&self) -> (f64, f64) {
        let (w, h) = (self.residuals.width as f64, self.residuals.height as f64);
        let (x, y) = ((w - 1.0) / 2.0, (h - 1.0) / 2.0);
        let c = &self.coef;
        (c[1] + 2.0 * c[3] * x + c[4] * y, c[2] + c[4] * x + 2.0 * c[5] * y)
    }
}

fn basis(x: f64, y: f64) -> [f64; 6] {
    [1.0, x, y, x * x, x * y, y * y]
}

/// Otsu's threshold (maximal between-class variance) of the finite values, searched over
/// 256 evenly spaced candidates; values `>=` the threshold form the upper class.
pub fn otsu_threshold(values: &[f64]) -> Option<f64> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if finite.len() < 2 || hi <= lo {
        return None;
    }
    let mut best = (f64::NEG_INFINITY, lo);
    for k in 1..256 {
        let t = lo + (hi - lo) * f64::from(k) / 256.0;
        let (mut n0, mut s0, mut n1, mut s1) = (0.0, 0.0, 0.0, 0.0);
        for &v in &finite {
            if v < t {
                n0 += 1.0;
                s0 += v;
            } else {
                n1 += 1.0;
                s1 += v;
            }
        }
        if n0 == 0.0 || n1 == 0.0 {
            continue;
        }
        let score = n0 * n1 * (s0 / n0 - s1 / n1).powi(2);
        if score > best.0 {
            best = (score, t);
        }
    }
    Some(best.1)
}

/// Binary erosion with a square `(2r+1)²` structuring element; pixels outside the image
/// count as unset.
pub fn erode(mask: &Image<bool>, radius: usize) -> Image<bool> {
    window_reduce(mask, radius, true, |acc, v| acc && v, |v| Some(*v))
}

/// Minimum of the finite values in the `(2r+1)²` window around each pixel (NaN if none).
pub fn min_filter(values: &Image<f64>, radius: usize) -> Image<f64> {
    window_reduce(values, radius, f64::NAN, f64::min, |v| v.is_finite().then_some(*v))
}

/// Maximum of the finite values in the `(2r+1)²` window around each pixel (NaN if none).
pub fn max_filter(values: &Image<f64>, radius: usize) -> Image<f64> {
    window_reduce(values, radius, f64::NAN, f64::max, |v| v.is_finite().then_some(*v))
}

/// Median of the finite values in the `(2r+1)²` window around each pixel (NaN if none).
pub fn median_filter(values: &Image<f64>, radius: usize) -> Image<f64> {
    let mut window = Vec::with_capacity((2 * radius + 1).pow(2));
    let data = (0..values.height)
        .flat_map(|y| (0..values.width).map(move |x| (x, y)))
        .map(|(x, y)| {
            window.clear();
            for_each_in_window(values.width, values.height, x, y, radius, |i| {
                if values.data[i].is_finite() {
                    window.push(values.data[i]);
                }
            });
            if window.is_empty() {
                return f64::NAN;
            }
            window.sort_by(f64::total_cmp);
            let n = window.len();
            if n % 2 == 1 {
                window[n / 2]
            } else {
                0.5 * (window[n / 2 - 1] + window[n / 2])
            }
        })
        .collect();
    Image {
        width: values.width,
        height: values.height,
        data,
    }
}

fn for_each_in_window(
    width: usize,
    height: usize,
    x: usize,
    y: usize,
    radius: usize,
    mut f: impl FnMut(usize),
) {
    for yy in y.saturating_sub(radius)..(y + radius + 1).min(height) {
        for xx in x.saturating_sub(radius)..(x + radius + 1).min(width) {
            f(yy * width + xx);
        }
    }
}

/// Folds every pixel's window with `fold`, starting from the first included value;
/// `outside` is folded in once when the window crosses the border (for erosion). Pixels
/// whose window includes nothing get `empty`.
fn window_reduce<T>(
    image: &Image<T>,
    radius: usize,
    empty: T,
    fold: impl Fn(T, T) -> T,
    include: impl Fn(&T) -> Option<T>,
) -> Image<T>
where
    T: Copy + WindowBorder,
{
    let (w, h) = (image.width, image.height);
    let data = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let mut acc: Option<T> = None;
            let crosses = x < radius || y < radius || x + radius >= w || y + radius >= h;
            if crosses {
                acc = T::border();
            }
            for_each_in_window(w, h, x, y, radius, |i| {
                if let Some(v) = include(&image.data[i]) {
                    acc = Some(match acc {
                        Some(a) => fold(a, v),
                        None => v,
                    });
                }
            });
            acc.unwrap_or(empty)
        })
        .collect();
    Image {
        width: w,
        height: h,
        data,
    }
}

/// What the outside of the image counts as in a window reduction.
trait WindowBorder: Sized {
    fn border() -> Option<Self>;
}

impl WindowBorder for bool {
    /// Outside is unset: erosion removes pixels at the border.
    fn border() -> Option<Self> {
        Some(false)
    }
}

impl WindowBorder for f64 {
    /// Outside contributes nothing to min/max.
    fn border() -> Option<Self> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_fit_removes_a_quadratic_exactly() {
        let img = Image {
            width: 8,
            height: 6,
            data: (0..48)
                .map(|i| {
                    let (x, y) = ((i % 8) as f64, (i / 8) as f64);
                    1.0 + 0.1 * x - 0.2 * y + 0.03 * x * x + 0.01 * x * y - 0.02 * y * y
                })
                .collect(),
        };
        let fit = QuadraticFit::new(&img).expect("fit");
        assert!(fit.residuals.data.iter().all(|r| r.abs() < 1e-9));
        // At the centre (3.5, 2.5): 0.1 + 0.06·3.5 + 0.01·2.5 and −0.2 + 0.01·3.5 − 0.04·2.5.
        let (gx, gy) = fit.centre_gradient();
        assert!((gx - 0.335).abs() < 1e-9 && (gy + 0.265).abs() < 1e-9, "{gx} {gy}");
    }

    #[test]
    fn otsu_splits_two_clusters() {
        let mut v = vec![1.0; 50];
        v.extend(vec![5.0; 30]);
        let t = otsu_threshold(&v).expect("threshold");
        assert!(t > 1.0 && t <= 5.0);
    }

    #[test]
    fn erosion_and_filters() {
        let mut mask = Image::filled(5, 5, true);
        *mask.get_mut(2, 2) = false;
        let e = erode(&mask, 1);
        assert_eq!(e.data.iter().filter(|v| **v).count(), 0, "border and centre erode all of 5x5");
        let vals = Image::new(3, 1, vec![1.0, f64::NAN, 3.0]).expect("valid");
        assert_eq!(min_filter(&vals, 1).data, vec![1.0, 1.0, 3.0]);
        assert_eq!(max_filter(&vals, 1).data, vec![1.0, 3.0, 3.0]);
        assert_eq!(median_filter(&vals, 1).data, vec![1.0, 2.0, 3.0]);
    }
}
