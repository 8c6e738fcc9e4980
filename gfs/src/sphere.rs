//! Fitting a sphere of known radius to a point cloud: the centre is the hand–eye target
//! point a ToF camera measures best (no texture needed, seen alike from every side).
//!
//! RANSAC (Fischler & Bolles 1981) on four-point algebraic spheres whose radius is within
//! 10 % of the known one, scored on a fixed subsample, then Gauss–Newton on the inliers for
//! the centre with the radius held at its known value. The random stream is a seeded
//! `ChaCha8Rng`, so the fit is reproducible.

use nalgebra::{Matrix3, Matrix4, Point3, Vector3, Vector4};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use thiserror::Error;

/// RANSAC iterations.
const ITERATIONS: usize = 4000;
/// Points used to score a hypothesis.
const SCORE_SAMPLE: usize = 3000;

/// Errors of sphere fitting.
#[derive(Debug, Error, PartialEq)]
pub enum SphereError {
    /// The radius or tolerance is invalid.
    #[error("sphere fit parameter {name} = {value} is invalid (expected a finite value > 0)")]
    BadParameter {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
    },
    /// No sphere of that radius was found.
    #[error("no sphere of radius {radius_m} m found among {points} points (best hypothesis had {inliers} inliers, {min_inliers} needed)")]
    NotFound {
        /// Radius.
        radius_m: f64,
        /// Points given.
        points: usize,
        /// Inliers of the best hypothesis.
        inliers: usize,
        /// Inliers needed.
        min_inliers: usize,
    },
}

/// A fitted sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereFit {
    /// Centre, in the points' frame.
    pub centre: Point3<f64>,
    /// RMS radial residual of the inliers, metres.
    pub rms_m: f64,
    /// Number of inliers.
    pub inliers: usize,
}

/// Fits a sphere of `radius_m` to `points`; inliers are within `tolerance_m` of its surface
/// and at least `min_inliers` are needed.
pub fn fit_sphere(
    points: &[Point3<f64>],
    radius_m: f64,
    tolerance_m: f64,
    min_inliers: usize,
    seed: u64,
) -> Result<SphereFit, SphereError> {
    for (name, value) in [("radius_m", radius_m), ("tolerance_m", tolerance_m)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SphereError::BadParameter { name, value });
        }
    }
    let not_found = |inliers| SphereError::NotFound { radius_m, points: points.len(), inliers, min_inliers };
    if points.len() < 4 {
        return Err(not_found(0));
    }
    // The hypotheses are drawn in sequence from the seeded stream and scored in parallel;
    // the best is the first of the highest score in drawing order, whatever the threads.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let hypotheses: Vec<[usize; 4]> = (0..ITERATIONS).map(|_| std::array::from_fn(|_| rng.random_range(0..points.len()))).collect();
    let step = (points.len() / SCORE_SAMPLE).max(1);
    let score_set: Vec<Vector3<f64>> = points.iter().step_by(step).map(|p| p.coords).collect();
    // Within the tolerance of the surface: (R - tol)² ≤ |p - c|² ≤ (R + tol)², no root.
    let (near2, far2) = ((radius_m - tolerance_m).max(0.0).powi(2), (radius_m + tolerance_m).powi(2));
    let count = |c: &Point3<f64>| score_set.iter().filter(|p| (near2..=far2).contains(&(*p - c.coords).norm_squared())).count();
    let best = hypotheses
        .par_iter()
        .enumerate()
        .filter_map(|(k, idx)| {
            let (c, r) = algebraic_sphere(&idx.map(|i| points[i]))?;
            ((r - radius_m).abs() <= 0.1 * radius_m).then(|| (count(&c), k, c))
        })
        .reduce_with(|a, b| if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) { b } else { a })
        .map(|(score, _, c)| (score, c));
    let Some((_, mut centre)) = best else { return Err(not_found(0)) };
    let mut inliers: Vec<Point3<f64>> = Vec::new();
    for _ in 0..10 {
        inliers = points.iter().filter(|p| ((*p - centre).norm() - radius_m).abs() <= tolerance_m).copied().collect();
        if inliers.len() < 4 {
            break;
        }
        // Gauss–Newton on r_i = |p_i - c| - R.
        let mut jtj = Matrix3::<f64>::zeros();
        let mut jtr = Vector3::<f64>::zeros();
        for p in &inliers {
            let d = centre - p;
            let n = d.norm().max(1e-12);
            let j = d / n;
            jtj += j * j.transpose();
            jtr += j * (n - radius_m);
        }
        let Some(inv) = jtj.try_inverse() else { break };
        let step = inv * jtr;
        centre -= step;
        if step.norm() < 1e-9 {
            break;
        }
    }
    if inliers.len() < min_inliers.max(4) {
        return Err(not_found(inliers.len()));
    }
    let rms = (inliers.iter().map(|p| ((p - centre).norm() - radius_m).powi(2)).sum::<f64>() / inliers.len() as f64).sqrt();
    Ok(SphereFit { centre, rms_m: rms, inliers: inliers.len() })
}

/// The sphere through four points: `|p|^2 + D x + E y + F z + G = 0`.
fn algebraic_sphere(p: &[Point3<f64>; 4]) -> Option<(Point3<f64>, f64)> {
    let a = Matrix4::from_fn(|i, j| if j < 3 { p[i][j] } else { 1.0 });
    let b = Vector4::from_fn(|i, _| -p[i].coords.norm_squared());
    let x = a.lu().solve(&b)?;
    let centre = Point3::new(-x[0] / 2.0, -x[1] / 2.0, -x[2] / 2.0);
    let r2 = centre.coords.norm_squared() - x[3];
    (r2 > 0.0 && r2.is_finite()).then(|| (centre, r2.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn finds_a_sphere_cap_on_a_table() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let noise = Normal::new(0.0, 0.3e-3).expect("normal");
        let centre = Point3::new(0.02, -0.01, 0.4);
        let radius = 0.05;
        let mut points = Vec::new();
        // The camera-facing cap of the sphere (z < centre).
        for _ in 0..3000 {
            let d = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), -rng.random_range(0.2..1.0)).normalize();
            points.push(centre + d * (radius + noise.sample(&mut rng)));
        }
        // The table behind it: a plane at z = 0.45 m.
        for _ in 0..12000 {
            points.push(Point3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), 0.45 + noise.sample(&mut rng)));
        }
        let fit = fit_sphere(&points, radius, 1.5e-3, 500, 9).expect("fit");
        assert!((fit.centre - centre).norm() < 0.1e-3, "{fit:?}");
        assert!(fit.inliers > 2800);
        let plane_only: Vec<Point3<f64>> = points[3000..].to_vec();
        assert!(matches!(fit_sphere(&plane_only, radius, 1.5e-3, 500, 9), Err(SphereError::NotFound { .. })));
    }

    #[test]
    fn the_fit_does_not_depend_on_the_thread_count() {
        // Hypotheses are scored in parallel; the best must be the same one however the
        // work is split (coarse noise, so that several hypotheses tie on the score).
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let noise = Normal::new(0.0, 1.0e-3).expect("normal");
        let centre = Point3::new(-0.01, 0.03, 0.5);
        let points: Vec<Point3<f64>> = (0..2000)
            .map(|_| {
                let d = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), -rng.random_range(0.2..1.0)).normalize();
                centre + d * (0.04 + noise.sample(&mut rng))
            })
            .collect();
        let fit_with = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            pool.install(|| fit_sphere(&points, 0.04, 1.5e-3, 200, 17)).expect("fit")
        };
        let one = fit_with(1);
        assert_eq!(one, fit_with(2));
        assert_eq!(one, fit_with(3));
        assert!((one.centre - centre).norm() < 0.5e-3, "{one:?}");
    }
}
