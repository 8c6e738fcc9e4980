//! Features against hand-computed values on synthetic surfaces, and exact vs fast.

use gfs::features::{FeatureImage, Method, SurfaceScan, compute_features, feature_names};

use super::scene::{intrinsics, render, uniform_reflectance};

fn channel(image: &FeatureImage, name: &str) -> usize {
    image.names.iter().position(|n| n == name).unwrap_or_else(|| panic!("no feature {name}"))
}

fn at(image: &FeatureImage, x: usize, y: usize, name: &str) -> f64 {
    f64::from(image.pixel(y * image.width + x)[channel(image, name)])
}

fn features(surface: impl Fn(f64, f64) -> f64 + Sync, radius_m: f64, method: Method) -> FeatureImage {
    let k = intrinsics(160, 120, 500.0);
    let cloud = render(&k, surface);
    let reflectance = uniform_reflectance(&k, 0.4);
    let scan = SurfaceScan { cloud_in_camera: &cloud, reflectance: &reflectance, intrinsics: &k, world_from_camera: None };
    compute_features(&scan, &[radius_m], method).expect("valid scan").remove(0)
}

#[test]
fn fronto_parallel_plane_is_planar_and_smooth() {
    for method in [Method::Exact, Method::Fast] {
        let f = features(|_, _| 0.5, 0.01, method);
        for (x, y) in [(80, 60), (40, 30), (120, 90)] {
            assert!(at(&f, x, y, "planarity") > 0.98, "{method:?} planarity {}", at(&f, x, y, "planarity"));
            assert!(at(&f, x, y, "scattering") < 1e-6);
            assert!(at(&f, x, y, "rq") < 1e-7 && at(&f, x, y, "ra") < 1e-7);
            assert!((at(&f, x, y, "nz") + 1.0).abs() < 1e-6, "normal faces the camera");
            assert!((at(&f, x, y, "reflectance_mean") - 0.4).abs() < 1e-6);
            assert_eq!(at(&f, x, y, "reflectance_std"), 0.0);
        }
    }
}

#[test]
fn tilted_plane_has_zero_roughness_and_its_normal() {
    let slope = 0.3f64;
    let expected = [slope, 0.0, -1.0].map(|v| v / (1.0 + slope * slope).sqrt());
    for method in [Method::Exact, Method::Fast] {
        let f = features(|x, _| 0.5 + slope * x, 0.01, method);
        let n = [at(&f, 80, 60, "nx"), at(&f, 80, 60, "ny"), at(&f, 80, 60, "nz")];
        let dot: f64 = n.iter().zip(&expected).map(|(a, b)| a * b).sum();
        assert!(dot > 0.99999, "{method:?} normal {n:?} vs {expected:?}");
        assert!(at(&f, 80, 60, "rq") < 1e-7, "{method:?} Rq {}", at(&f, 80, 60, "rq"));
    }
}

#[test]
fn the_form_of_a_sphere_cap_is_not_roughness() {
    // Sphere of radius R facing the camera, ball radius r: the heights above the fitted
    // plane are ρ²/(2R) + ρ⁴/(8R³) + …, uniform over [0, r²/2R] to first order (Rq
    // (r²/2R)/√12 = 0.21 mm here, as much as a rough finish). The second-order form takes
    // the ρ² term; what is left is the quartic's residual, microns.
    let big_r = 0.1;
    let r = 0.012;
    let f = features(
        |x, y| {
            let d2 = x * x + y * y;
            if d2 >= big_r * big_r { f64::NAN } else { 0.5 + big_r - (big_r * big_r - d2).sqrt() }
        },
        r,
        Method::Exact,
    );
    let above_plane = r * r / (2.0 * big_r) / 12f64.sqrt();
    let quartic = r.powi(4) / (8.0 * big_r.powi(3));
    let rq = at(&f, 80, 60, "rq");
    eprintln!("sphere cap: Rq {rq:.3e} after form removal (above the plane {above_plane:.3e}, quartic term {quartic:.3e})");
    assert!(rq < quartic, "Rq {rq:.3e}");
    assert!(at(&f, 80, 60, "planarity") > 0.95 && at(&f, 80, 60, "scattering") < 0.01);
}

#[test]
fn sine_surface_gives_the_profile_ra_and_rq() {
    // Many periods of A sin(2πx/λ) inside the window: Ra = 2A/π, Rq = A/√2.
    let (a, wavelength) = (0.5e-3, 10e-3);
    for method in [Method::Exact, Method::Fast] {
        let f = features(|x, _| 0.5 + a * (std::f64::consts::TAU * x / wavelength).sin(), 0.04, method);
        let (ra, rq) = (at(&f, 80, 60, "ra"), at(&f, 80, 60, "rq"));
        eprintln!("{method:?} sine: Ra {ra:.4e} (expect {:.4e}), Rq {rq:.4e} (expect {:.4e})", 2.0 * a / std::f64::consts::PI, a / 2f64.sqrt());
        assert!((ra / (2.0 * a / std::f64::consts::PI) - 1.0).abs() < 0.05, "{method:?} Ra {ra}");
        assert!((rq / (a / 2f64.sqrt()) - 1.0).abs() < 0.05, "{method:?} Rq {rq}");
    }
}

#[test]
fn feature_names_are_the_documented_ones() {
    let names = feature_names();
    assert_eq!(names.len(), 26);
    assert_eq!(&names[..3], ["linearity", "planarity", "scattering"]);
    assert!(names.contains(&"rdq".to_string()) && names.contains(&"reflectance_glcm_contrast".to_string()));
}

/// Worst normal angle (deg), median relative |Δ eigenvalue_sum|, median |Δ planarity| and
/// median relative |Δ Rq| between the exact and fast methods over interior pixels.
fn agreement(amplitude_m: f64, radius_m: f64) -> (f64, f64, f64, f64) {
    let surface = move |x: f64, y: f64| 0.5 + amplitude_m * (std::f64::consts::TAU * x / 0.15).sin() * (std::f64::consts::TAU * y / 0.2).cos();
    let exact = features(surface, radius_m, Method::Exact);
    let fast = features(surface, radius_m, Method::Fast);
    let mut worst_angle: f64 = 0.0;
    let (mut rel_sum, mut planarity, mut rq) = (Vec::new(), Vec::new(), Vec::new());
    for y in (20..100).step_by(4) {
        for x in (20..140).step_by(4) {
            let ne = [at(&exact, x, y, "nx"), at(&exact, x, y, "ny"), at(&exact, x, y, "nz")];
            let nf = [at(&fast, x, y, "nx"), at(&fast, x, y, "ny"), at(&fast, x, y, "nz")];
            let dot: f64 = ne.iter().zip(&nf).map(|(a, b)| a * b).sum();
            worst_angle = worst_angle.max(dot.clamp(-1.0, 1.0).acos().to_degrees());
            rel_sum.push((at(&fast, x, y, "eigenvalue_sum") / at(&exact, x, y, "eigenvalue_sum") - 1.0).abs());
            planarity.push((at(&fast, x, y, "planarity") - at(&exact, x, y, "planarity")).abs());
            rq.push((at(&fast, x, y, "rq") / at(&exact, x, y, "rq") - 1.0).abs());
        }
    }
    let median = |v: &mut Vec<f64>| { v.sort_by(f64::total_cmp); v[v.len() / 2] };
    let result = (worst_angle, median(&mut rel_sum), median(&mut planarity), median(&mut rq));
    eprintln!(
        "exact vs fast, amplitude {} mm, radius {} mm: worst normal angle {:.2} deg, median |Δ eigenvalue_sum| {:.1} %, median |Δ planarity| {:.3}, median |Δ Rq| {:.1} %",
        amplitude_m * 1e3, radius_m * 1e3, result.0, result.1 * 100.0, result.2, result.3 * 100.0
    );
    result
}

#[test]
fn exact_and_fast_agree_on_smooth_surfaces() {
    // Gently curved (slopes up to 12 degrees) and strongly curved (up to 40 degrees)
    // surfaces at the working radius.
    let (angle, sum, planarity, rq) = agreement(0.005, 0.015);
    assert!(angle < 0.5 && sum < 0.03 && planarity < 0.03 && rq < 0.05);
    let (angle, sum, planarity, _) = agreement(0.02, 0.015);
    assert!(angle < 2.5 && sum < 0.05 && planarity < 0.12);
}

#[test]
fn radii_outside_the_image_scale_are_errors() {
    let k = intrinsics(160, 120, 500.0);
    let cloud = render(&k, |_, _| 0.5);
    let reflectance = uniform_reflectance(&k, 0.4);
    let scan = SurfaceScan { cloud_in_camera: &cloud, reflectance: &reflectance, intrinsics: &k, world_from_camera: None };
    let below = compute_features(&scan, &[0.0005], Method::Fast).expect_err("0.5 mm is below the 1 mm pixel");
    assert!(below.to_string().contains("below the pixel footprint"), "{below}");
    let above = compute_features(&scan, &[0.2], Method::Fast).expect_err("200 mm does not fit 120 pixels");
    assert!(above.to_string().contains("larger than the image"), "{above}");
    assert!(compute_features(&scan, &[f64::NAN], Method::Exact).is_err());
}

#[test]
fn near_orthogonal_pixels_of_a_plane_are_those_within_the_angle_of_its_foot() {
    // A fronto-parallel plane at 0.5 m: a pixel's incidence is the angle of its ray off
    // the optical axis, tan θ = ρ / f in pixels from the centre (f = 500 px). With a
    // 10° limit the pixels within 500 tan 10° = 88 px of the centre go; those at 5° and
    // 15° are kept and cleared as that says.
    let k = intrinsics(320, 240, 500.0);
    let cloud = render(&k, |_, _| 0.5);
    let reflectance = uniform_reflectance(&k, 0.4);
    let scan = SurfaceScan { cloud_in_camera: &cloud, reflectance: &reflectance, intrinsics: &k, world_from_camera: None };
    let mut f = compute_features(&scan, &[0.01], Method::Fast).expect("valid scan").remove(0);
    let cos = f.cos_incidence(&scan).expect("same scan");
    let (cx, cy) = (k.cx.round() as usize, k.cy.round() as usize);
    let width = f.width;
    let pixel_at = |deg: f64| cy * width + cx + (500.0 * deg.to_radians().tan()).round() as usize;
    for deg in [5.0f64, 15.0] {
        let angle = f64::from(cos.data[pixel_at(deg)]).acos().to_degrees();
        assert!((angle - deg).abs() < 0.1, "incidence {angle}° at the pixel {deg}° off axis");
    }
    let valid_before = f.data.chunks(f.channels()).filter(|p| p.iter().all(|v| v.is_finite())).count();
    let cleared = f.reject_near_orthogonal(&scan, 10f64.to_radians()).expect("same scan");
    let expected = std::f64::consts::PI * (500.0 * 10f64.to_radians().tan()).powi(2);
    assert!((cleared as f64 - expected).abs() < 0.02 * expected, "{cleared} pixels cleared, disc of {expected:.0}");
    assert!(f.pixel(pixel_at(5.0)).iter().all(|v| v.is_nan()));
    assert!(f.pixel(pixel_at(15.0)).iter().all(|v| v.is_finite()));
    let valid_after = f.data.chunks(f.channels()).filter(|p| p.iter().all(|v| v.is_finite())).count();
    assert_eq!(valid_before - valid_after, cleared);
}
