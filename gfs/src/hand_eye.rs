//! Hand–eye calibration: the camera optical frame in the tool0 frame, `tool0_from_camera`.
//!
//! Two kinds of observations of a fixed calibration target are supported, each with the
//! robot's reported `base_from_tool0` at the capture:
//!
//! * **Target poses** (`camera_from_target`, e.g. a checkerboard or ChArUco board seen in
//!   the intensity image): the classic `AX = XB` problem. The closed form of Park & Martin
//!   ("Robot sensor calibration: solving AX = XB on the Euclidean group", IEEE Trans.
//!   Robotics and Automation 10(5), 1994) over all pairs of stations gives the start; then
//!   `X` and the target pose `Y = base_from_target` are refined together by Levenberg–
//!   Marquardt on the positions of four virtual target points (origin and 0.1 m along each
//!   axis), which weighs rotation and translation in metres at the target's scale.
//! * **Target points** (`target_in_camera`, e.g. sphere centres fitted to the depth image,
//!   see [`crate::sphere`]): `base_from_tool0_i * X * c_i = s_j` for fixed, unknown sphere
//!   centres `s_j`. Linear in the entries of `R_X`, `t_X` and `s_j`, so a linear least
//!   squares solution projected onto SO(3) gives the start; Levenberg–Marquardt on the
//!   point residuals refines it.
//!
//! The result carries the RMS and largest residual and a first-order uncertainty:
//! `cov = s^2 (J^T J)^-1` at the optimum, with `s^2` the residual variance.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Size of the virtual target used for pose residuals, metres.
const VIRTUAL_TARGET_M: f64 = 0.1;
/// Levenberg–Marquardt iterations.
const MAX_ITERATIONS: usize = 50;

/// Errors of hand–eye calibration.
#[derive(Debug, Error, PartialEq)]
pub enum HandEyeError {
    /// Too few observations.
    #[error("hand-eye calibration needs at least {needed} observations (got {got})")]
    TooFewObservations {
        /// Needed.
        needed: usize,
        /// Given.
        got: usize,
    },
    /// The robot motions do not constrain the solution.
    #[error("hand-eye calibration is degenerate: {reason} (use stations with rotations about at least two different axes)")]
    Degenerate {
        /// Why.
        reason: String,
    },
    /// A value is not finite.
    #[error("hand-eye observation {index} has a non-finite value")]
    NotFinite {
        /// Observation index.
        index: usize,
    },
}

/// One capture of a target whose full pose the camera measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseObservation {
    /// Reported flange pose.
    pub base_from_tool0: Isometry3<f64>,
    /// Measured target pose in the camera optical frame.
    pub camera_from_target: Isometry3<f64>,
}

/// One capture of a target point (e.g. a sphere centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointObservation {
    /// Reported flange pose.
    pub base_from_tool0: Isometry3<f64>,
    /// Measured point in the camera optical frame, metres.
    pub target_in_camera: Point3<f64>,
    /// Which fixed target point (sphere) it is.
    pub target: usize,
}

/// A hand–eye result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandEyeCalibration {
    /// The camera optical frame in the tool0 frame.
    #[serde(with = "isometry_json")]
    pub tool0_from_camera: Isometry3<f64>,
    /// RMS of the residuals, metres.
    pub rms_residual_m: f64,
    /// Largest residual norm, metres.
    pub max_residual_m: f64,
    /// Standard uncertainty of the translation per axis (tool0 frame), metres.
    pub translation_sigma_m: [f64; 3],
    /// Standard uncertainty of the rotation per axis (small-angle, tool0 frame), radians.
    pub rotation_sigma_rad: [f64; 3],
    /// Observations used.
    pub observations: usize,
    /// The fitted target: `base_from_target` (pose method) or the sphere centres (point
    /// method), base frame, metres.
    pub target_base_m: Vec<[f64; 3]>,
}

impl HandEyeCalibration {
    /// A mount known from a drawing, not fitted: no observations, no residual, no stated
    /// uncertainty (what a cell without a hand–eye calibration gives the GFS).
    #[must_use]
    pub fn from_drawing(tool0_from_camera: Isometry3<f64>) -> Self {
        Self {
            tool0_from_camera,
            rms_residual_m: 0.0,
            max_residual_m: 0.0,
            translation_sigma_m: [0.0; 3],
            rotation_sigma_rad: [0.0; 3],
            observations: 0,
            target_base_m: Vec::new(),
        }
    }
}

/// Serde for an isometry as `{"position_m": [..], "quaternion_wxyz": [..]}`.
pub mod isometry_json {
    use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Repr {
        position_m: [f64; 3],
        quaternion_wxyz: [f64; 4],
    }

    /// Serializes.
    pub fn serialize<S: Serializer>(iso: &Isometry3<f64>, s: S) -> Result<S::Ok, S::Error> {
        let t = iso.translation.vector;
        let q = iso.rotation.quaternion();
        Repr { position_m: [t.x, t.y, t.z], quaternion_wxyz: [q.w, q.i, q.j, q.k] }.serialize(s)
    }

    /// Deserializes, requiring a unit quaternion within 1e-6.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Isometry3<f64>, D::Error> {
        let r = Repr::deserialize(d)?;
        let [w, x, y, z] = r.quaternion_wxyz;
        let q = Quaternion::new(w, x, y, z);
        if !(q.norm() - 1.0).abs().le(&1e-6) || !r.position_m.iter().all(|v| v.is_finite()) {
            return Err(serde::de::Error::custom(format!(
                "quaternion_wxyz {:?} must be a unit quaternion (norm {}) and position_m finite",
                r.quaternion_wxyz,
                q.norm()
            )));
        }
        Ok(Isometry3::from_parts(Translation3::from(r.position_m), UnitQuaternion::from_quaternion(q)))
    }
}

fn finite(iso: &Isometry3<f64>) -> bool {
    iso.translation.vector.iter().chain(iso.rotation.coords.iter()).all(|v| v.is_finite())
}

/// Calibrates from target poses (`AX = XB`).
pub fn calibrate_from_poses(observations: &[PoseObservation]) -> Result<HandEyeCalibration, HandEyeError> {
    if observations.len() < 3 {
        return Err(HandEyeError::TooFewObservations { needed: 3, got: observations.len() });
    }
    if let Some(index) = observations.iter().position(|o| !finite(&o.base_from_tool0) || !finite(&o.camera_from_target)) {
        return Err(HandEyeError::NotFinite { index });
    }
    let x0 = park_martin(observations)?;
    let y0 = observations[0].base_from_tool0 * x0 * observations[0].camera_from_target;
    let q: [Vector3<f64>; 4] = [Vector3::zeros(), Vector3::x() * VIRTUAL_TARGET_M, Vector3::y() * VIRTUAL_TARGET_M, Vector3::z() * VIRTUAL_TARGET_M];
    let residuals = |x: &Isometry3<f64>, extra: &[f64]| -> Vec<f64> {
        let y = perturb(&y0, &extra[..6]);
        let mut r = Vec::with_capacity(observations.len() * 12);
        for o in observations {
            let chain = o.base_from_tool0 * x * o.camera_from_target;
            for p in &q {
                let d = chain * Point3::from(*p) - y * Point3::from(*p);
                r.extend_from_slice(d.as_slice());
            }
        }
        r
    };
    let (x, extra, stats) = refine(x0, vec![0.0; 6], 3, &residuals)?;
    let y = perturb(&y0, &extra);
    let t = y.translation.vector;
    Ok(HandEyeCalibration {
        tool0_from_camera: x,
        observations: observations.len(),
        target_base_m: vec![[t.x, t.y, t.z]],
        ..stats
    })
}

/// Calibrates from target points (e.g. fitted sphere centres) seen from several stations.
pub fn calibrate_from_points(observations: &[PointObservation]) -> Result<HandEyeCalibration, HandEyeError> {
    if let Some(index) = observations
        .iter()
        .position(|o| !finite(&o.base_from_tool0) || !o.target_in_camera.coords.iter().all(|v| v.is_finite()))
    {
        return Err(HandEyeError::NotFinite { index });
    }
    let targets = observations.iter().map(|o| o.target + 1).max().unwrap_or(0);
    let unknowns = 12 + 3 * targets;
    let needed = unknowns.div_ceil(3).max(4);
    if observations.len() < needed {
        return Err(HandEyeError::TooFewObservations { needed, got: observations.len() });
    }
    // Linear start: R_i R_X c + R_i t_X - s_j = -t_i, unknowns vec(R_X) (row-major), t_X, s_j.
    let mut ata = DMatrix::<f64>::zeros(unknowns, unknowns);
    let mut atb = DVector::<f64>::zeros(unknowns);
    for o in observations {
        let r = o.base_from_tool0.rotation.to_rotation_matrix().into_inner();
        let t = o.base_from_tool0.translation.vector;
        let c = o.target_in_camera.coords;
        for row in 0..3 {
            let mut a = DVector::<f64>::zeros(unknowns);
            for k in 0..3 {
                for l in 0..3 {
                    a[3 * k + l] = r[(row, k)] * c[l];
                }
                a[9 + k] = r[(row, k)];
            }
            a[12 + 3 * o.target + row] = -1.0;
            ata.ger(1.0, &a, &a, 1.0);
            atb.axpy(-t[row], &a, 1.0);
        }
    }
    let solution = ata.clone().cholesky().map(|c| c.solve(&atb)).ok_or_else(|| HandEyeError::Degenerate {
        reason: "the linear system for the target points is singular".into(),
    })?;
    let m = Matrix3::from_fn(|k, l| solution[3 * k + l]);
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(HandEyeError::Degenerate { reason: "no rotation could be extracted".into() });
    };
    let mut rotation = u * v_t;
    if rotation.determinant() < 0.0 {
        rotation = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)) * v_t;
    }
    let x0 = Isometry3::from_parts(
        Translation3::new(solution[9], solution[10], solution[11]),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation)),
    );
    let s0: Vec<f64> = solution.as_slice()[12..].to_vec();
    let residuals = |x: &Isometry3<f64>, s: &[f64]| -> Vec<f64> {
        let mut r = Vec::with_capacity(observations.len() * 3);
        for o in observations {
            let p = o.base_from_tool0 * x * o.target_in_camera;
            let j = 3 * o.target;
            r.extend_from_slice(&[p.x - s[j], p.y - s[j + 1], p.z - s[j + 2]]);
        }
        r
    };
    let (x, s, stats) = refine(x0, s0, 3, &residuals)?;
    Ok(HandEyeCalibration {
        tool0_from_camera: x,
        observations: observations.len(),
        target_base_m: s.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        ..stats
    })
}

/// Park–Martin closed form over all pairs of stations.
fn park_martin(observations: &[PoseObservation]) -> Result<Isometry3<f64>, HandEyeError> {
    let mut m = Matrix3::<f64>::zeros();
    let mut pairs = Vec::new();
    for i in 0..observations.len() {
        for j in i + 1..observations.len() {
            let a = observations[i].base_from_tool0.inverse() * observations[j].base_from_tool0;
            let b = observations[i].camera_from_target * observations[j].camera_from_target.inverse();
            let (alpha, beta) = (a.rotation.scaled_axis(), b.rotation.scaled_axis());
            if alpha.norm() > 1e-3 {
                m += beta * alpha.transpose();
                pairs.push((a, b));
            }
        }
    }
    // R_X = (M^T M)^(-1/2) M^T.
    let mtm = m.transpose() * m;
    let eigen = mtm.symmetric_eigen();
    if eigen.eigenvalues.iter().any(|&e| e <= 1e-12 * eigen.eigenvalues.max().max(1e-300)) {
        return Err(HandEyeError::Degenerate { reason: "the station rotations span fewer than two axes".into() });
    }
    let inv_sqrt = eigen.eigenvectors
        * Matrix3::from_diagonal(&eigen.eigenvalues.map(|e| 1.0 / e.sqrt()))
        * eigen.eigenvectors.transpose();
    let rx = inv_sqrt * m.transpose();
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rx));
    // (R_A - I) t_X = R_X t_B - t_A.
    let mut ata = Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    for (a, b) in &pairs {
        let c = a.rotation.to_rotation_matrix().into_inner() - Matrix3::identity();
        let d = rotation * b.translation.vector - a.translation.vector;
        ata += c.transpose() * c;
        atb += c.transpose() * d;
    }
    let t = ata.try_inverse().ok_or_else(|| HandEyeError::Degenerate { reason: "translation unconstrained".into() })? * atb;
    Ok(Isometry3::from_parts(Translation3::from(t), rotation))
}

/// `iso` perturbed by `[wx, wy, wz, tx, ty, tz]`: rotation `exp(w) R`, translation `t + d`.
fn perturb(iso: &Isometry3<f64>, d: &[f64]) -> Isometry3<f64> {
    let w = Vector3::new(d[0], d[1], d[2]);
    Isometry3::from_parts(
        Translation3::from(iso.translation.vector + Vector3::new(d[3], d[4], d[5])),
        UnitQuaternion::from_scaled_axis(w) * iso.rotation,
    )
}

/// Residuals of `X` and the extra parameters.
type Residuals<'a> = dyn Fn(&Isometry3<f64>, &[f64]) -> Vec<f64> + 'a;

/// Levenberg–Marquardt on `X` (as a perturbation) and extra parameters, with a numerical
/// Jacobian. `group` is the number of residuals per observation (for the largest residual).
fn refine(
    x0: Isometry3<f64>,
    extra0: Vec<f64>,
    group: usize,
    residuals: &Residuals<'_>,
) -> Result<(Isometry3<f64>, Vec<f64>, HandEyeCalibration), HandEyeError> {
    let n = 6 + extra0.len();
    let (mut x, mut extra) = (x0, extra0);
    let evaluate = |x: &Isometry3<f64>, extra: &[f64], delta: &DVector<f64>| {
        let xd = perturb(x, &delta.as_slice()[..6]);
        let e: Vec<f64> = extra.iter().zip(&delta.as_slice()[6..]).map(|(a, b)| a + b).collect();
        (xd, e)
    };
    let jacobian = |x: &Isometry3<f64>, extra: &[f64], m: usize| {
        let mut j = DMatrix::<f64>::zeros(m, n);
        for k in 0..n {
            let h = 1e-7;
            let mut d = DVector::<f64>::zeros(n);
            d[k] = h;
            let (xp, ep) = evaluate(x, extra, &d);
            d[k] = -h;
            let (xm, em) = evaluate(x, extra, &d);
            let (rp, rm) = (residuals(&xp, &ep), residuals(&xm, &em));
            for i in 0..m {
                j[(i, k)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        j
    };
    let mut r = DVector::from_vec(residuals(&x, &extra));
    let m = r.len();
    if m <= n {
        return Err(HandEyeError::TooFewObservations { needed: n / group + 1, got: m / group });
    }
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let j = jacobian(&x, &extra, m);
        let jtj = j.transpose() * &j;
        let g = j.transpose() * &r;
        let mut improved = false;
        for _ in 0..10 {
            let damped = &jtj + DMatrix::from_diagonal(&jtj.diagonal().map(|d| lambda * d.max(1e-12)));
            let Some(step) = damped.cholesky().map(|c| -c.solve(&g)) else {
                lambda *= 10.0;
                continue;
            };
            let (xn, en) = evaluate(&x, &extra, &step);
            let rn = DVector::from_vec(residuals(&xn, &en));
            let cn = rn.norm_squared();
            if cn < cost {
                let converged = (cost - cn) < 1e-14 * cost.max(1e-30) || step.norm() < 1e-12;
                (x, extra, r, cost) = (xn, en, rn, cn);
                lambda = (lambda * 0.3).max(1e-12);
                improved = !converged;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let j = jacobian(&x, &extra, m);
    let jtj = j.transpose() * &j;
    let covariance = jtj.try_inverse().ok_or_else(|| HandEyeError::Degenerate {
        reason: "the refined solution is not locally unique".into(),
    })? * (cost / (m - n) as f64);
    let sigma = |k: usize| covariance[(k, k)].max(0.0).sqrt();
    let max_residual = r.as_slice().chunks(group.max(1)).map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt()).fold(0.0, f64::max);
    let stats = HandEyeCalibration {
        tool0_from_camera: x,
        rms_residual_m: (cost / (m / group.max(1)) as f64).sqrt(),
        max_residual_m: max_residual,
        // The perturbation rotates on the left (tool0 frame) and translates in tool0.
        rotation_sigma_rad: [sigma(0), sigma(1), sigma(2)],
        translation_sigma_m: [sigma(3), sigma(4), sigma(5)],
        observations: 0,
        target_base_m: Vec::new(),
    };
    Ok((x, extra, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Normal};

    fn truth() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.08, -0.05, 0.12),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 1.2),
        )
    }

    /// Stations looking down at the table around (1.3, 0, 0.5) from varied orientations.
    fn stations(n: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<Isometry3<f64>> {
        (0..n)
            .map(|_| {
                let tilt = UnitQuaternion::from_euler_angles(
                    std::f64::consts::PI + rng.random_range(-0.4..0.4),
                    rng.random_range(-0.4..0.4),
                    rng.random_range(-1.5..1.5),
                );
                Isometry3::from_parts(
                    Translation3::new(1.3 + rng.random_range(-0.15..0.15), rng.random_range(-0.15..0.15), 1.0 + rng.random_range(-0.1..0.1)),
                    tilt,
                )
            })
            .collect()
    }

    fn errors(got: &Isometry3<f64>) -> (f64, f64) {
        let e = truth().inverse() * got;
        (e.translation.vector.norm(), e.rotation.angle())
    }

    #[test]
    fn noisy_sphere_centres_recover_the_hand_eye_transform() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let spheres = [Point3::new(1.2, 0.1, 0.55), Point3::new(1.45, -0.1, 0.56), Point3::new(1.3, -0.15, 0.5)];
        // 0.2 mm noise on each fitted centre and 0.06 mm robot repeatability.
        let noise = Normal::new(0.0, 0.2e-3).expect("normal");
        let robot = Normal::new(0.0, 0.06e-3).expect("normal");
        let mut observations = Vec::new();
        for (k, t) in stations(36, &mut rng).into_iter().enumerate() {
            let reported = Isometry3::from_parts(
                Translation3::from(t.translation.vector + Vector3::from_fn(|_, _| robot.sample(&mut rng))),
                t.rotation,
            );
            let target = k % 3;
            let c = (t * truth()).inverse() * spheres[target];
            let c = c + Vector3::from_fn(|_, _| noise.sample(&mut rng));
            observations.push(PointObservation { base_from_tool0: reported, target_in_camera: c, target });
        }
        let cal = calibrate_from_points(&observations).expect("calibrate");
        let (dt, dr) = errors(&cal.tool0_from_camera);
        assert!(dt < 0.5e-3 && dr < 0.05f64.to_radians(), "error {dt} m, {} deg", dr.to_degrees());
        assert!(cal.rms_residual_m < 0.5e-3, "{cal:?}");
        let sigma = cal.translation_sigma_m.iter().map(|s| s * s).sum::<f64>().sqrt();
        // The estimated uncertainty is of the order of the actual error.
        assert!(sigma > 0.02e-3 && sigma < 1e-3, "sigma {sigma}");
        assert_eq!(cal.target_base_m.len(), 3);
    }

    #[test]
    fn noisy_target_poses_recover_the_hand_eye_transform() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let base_from_target = Isometry3::from_parts(Translation3::new(1.35, 0.02, 0.5), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3));
        let noise = Normal::new(0.0, 0.2e-3).expect("normal");
        let angle = Normal::new(0.0, 0.02f64.to_radians()).expect("normal");
        let observations: Vec<PoseObservation> = stations(15, &mut rng)
            .into_iter()
            .map(|t| {
                let c = (t * truth()).inverse() * base_from_target;
                let c = Isometry3::from_parts(
                    Translation3::from(c.translation.vector + Vector3::from_fn(|_, _| noise.sample(&mut rng))),
                    UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| angle.sample(&mut rng))) * c.rotation,
                );
                PoseObservation { base_from_tool0: t, camera_from_target: c }
            })
            .collect();
        let cal = calibrate_from_poses(&observations).expect("calibrate");
        let (dt, dr) = errors(&cal.tool0_from_camera);
        assert!(dt < 0.5e-3 && dr < 0.05f64.to_radians(), "error {dt} m, {} deg", dr.to_degrees());
    }

    #[test]
    fn pure_translations_are_degenerate() {
        let observations: Vec<PoseObservation> = (0..5)
            .map(|k| {
                let t = Isometry3::translation(1.0 + 0.05 * k as f64, 0.0, 1.0);
                PoseObservation { base_from_tool0: t, camera_from_target: (t * truth()).inverse() }
            })
            .collect();
        assert!(matches!(calibrate_from_poses(&observations), Err(HandEyeError::Degenerate { .. })));
        assert!(matches!(calibrate_from_points(&[]), Err(HandEyeError::TooFewObservations { .. })));
    }
}
