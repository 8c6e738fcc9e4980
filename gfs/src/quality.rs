//! The per-step surface check: features → classifier → probabilities → bilateral filter
//! → footprint filter → quality map, as an image and on the 3D cloud.

use crate::features::{FeatureError, FeatureImage, SurfaceScan, compute_features};
use crate::forest::ForestError;
use crate::georef::{GeoView, GeorefError};
use crate::image::Image;
use crate::io::ply::PointCloud;
use crate::model_file::SurfaceModel;
use crate::training::LabelledImage;
use crate::metrics::ConfusionMatrix;
use crate::postprocess::{DESIRED, FootprintSummary, IGNORE, UNDESIRED, bilateral, labels_from_probability, pixel_areas, remove_small_patches};

/// Post-processing settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QualityOptions {
    /// Spatial sigma of the bilateral filter (pixels).
    pub bilateral_sigma_px: f64,
    /// Range sigma of the bilateral filter (probability).
    pub bilateral_sigma_p: f64,
    /// Tool footprint (m²): smaller patches are removed.
    pub footprint_m2: f64,
    /// On a wet surface, the incidence below which pixels are not classified (their
    /// neighbourhood is seen near-orthogonally, where the glint is; another view covers
    /// them). `None` on a dry surface.
    pub wet_min_incidence_rad: Option<f64>,
}

impl Default for QualityOptions {
    fn default() -> Self {
        // A 50 mm × 50 mm trowel or roller contact patch is an assumption for the default;
        // the cell's tool sets it. The bilateral filter's 6 px (about 5 mm at 0.4 m) was
        // chosen on the simulated quickstart panel (robotic flat, classifier I): 2 px gained
        // 0.2 points of accuracy, 6 px 1.2, 15 px lost 0.9 (the study reports 3–5 points).
        Self { bilateral_sigma_px: 6.0, bilateral_sigma_p: 0.25, footprint_m2: 2.5e-3, wet_min_incidence_rad: None }
    }
}

/// The surface quality map of one scan.
#[derive(Debug, Clone, PartialEq)]
pub struct QualityMap {
    /// Probability of the desired class per pixel, before filtering (NaN: no features).
    pub p_desired: Image<f32>,
    /// The same after the bilateral filter.
    pub p_desired_filtered: Image<f32>,
    /// Labels from the unfiltered probability (0 ignore, 1 desired, 2 undesired).
    pub label: Image<u8>,
    /// Labels after the bilateral and footprint filters.
    pub label_filtered: Image<u8>,
    /// What the footprint filter changed.
    pub footprint: FootprintSummary,
}

/// Why the check fails.
#[derive(Debug, thiserror::Error)]
pub enum QualityError {
    /// From the features.
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// From the forest.
    #[error(transparent)]
    Forest(#[from] ForestError),
    /// Features that the model was not trained on.
    #[error("the model was trained on features {model:?}, the feature image has {image:?}")]
    FeatureNames {
        /// The model's.
        model: Vec<String>,
        /// The image's.
        image: Vec<String>,
    },
    /// A view that cannot be put back into its camera's image.
    #[error(transparent)]
    View(#[from] GeorefError),
    /// A footprint that is not a positive number.
    #[error("tool footprint {0} m² must be a positive finite number")]
    Footprint(f64),
    /// A held-out mask that does not match its image.
    #[error("held-out mask {index} has {found} pixels, its image {expected}")]
    HeldOut {
        /// Image index.
        index: usize,
        /// The mask's pixels.
        found: usize,
        /// The image's pixels.
        expected: usize,
    },
}

/// Desired-class probability per pixel of `features` (NaN where a feature is NaN).
/// Pixels go to the forest in fixed blocks, in parallel (the same result for any
/// thread count).
pub fn predict_probabilities(model: &SurfaceModel, features: &FeatureImage) -> Result<Image<f32>, QualityError> {
    use rayon::prelude::*;
    if model.feature_names != features.names {
        return Err(QualityError::FeatureNames { model: model.feature_names.clone(), image: features.names.clone() });
    }
    const BLOCK: usize = 4096;
    let n = features.width * features.height;
    let mut data = vec![f32::NAN; n];
    data.par_chunks_mut(BLOCK).enumerate().try_for_each(|(b, out)| {
        let mut rows = Vec::with_capacity(out.len());
        let mut x = Vec::with_capacity(out.len() * model.selected.len());
        for i in b * BLOCK..b * BLOCK + out.len() {
            let f = features.pixel(i);
            if f.iter().all(|v| v.is_finite()) {
                rows.push(i - b * BLOCK);
                x.extend(model.selected.iter().map(|&c| f[c]));
            }
        }
        let p = model.forest.predict_proba(&x)?;
        for (r, &i) in rows.iter().enumerate() {
            out[i] = p[r * 2];
        }
        Ok::<(), QualityError>(())
    })?;
    Ok(Image { width: features.width, height: features.height, data })
}

/// The held-out confusion counts of a trained model before and after the bilateral
/// filter, `[before, after]`, pooled over its training images as the training's held-out
/// report is. Each image is predicted whole, then its pixels outside `held_out` (the
/// training blocks, which the forest has seen, and the unlabelled pixels) are blanked, so
/// that the filter averages held-out predictions only, as if they were the whole image;
/// the filter is the surface check's (`options`). The footprint filter is not applied:
/// the held-out blocks cut the patches it measures.
pub fn held_out_confusion(
    model: &SurfaceModel,
    images: &[LabelledImage],
    held_out: &[Vec<bool>],
    options: &QualityOptions,
) -> Result<[ConfusionMatrix; 2], QualityError> {
    let (mut truth, mut before, mut after) = (Vec::new(), Vec::new(), Vec::new());
    for (index, (image, mask)) in images.iter().zip(held_out).enumerate() {
        let expected = image.labels.data.len();
        if mask.len() != expected || image.features.width * image.features.height != expected {
            return Err(QualityError::HeldOut { index, found: mask.len(), expected });
        }
        let mut p = predict_probabilities(model, image.features)?;
        for (v, &kept) in p.data.iter_mut().zip(mask) {
            if !kept {
                *v = f32::NAN;
            }
        }
        let filtered = labels_from_probability(&bilateral(&p, options.bilateral_sigma_px, options.bilateral_sigma_p));
        let unfiltered = labels_from_probability(&p);
        for i in (0..expected).filter(|&i| mask[i] && unfiltered.data[i] != IGNORE) {
            truth.push(image.labels.data[i] - 1);
            before.push(unfiltered.data[i] - 1);
            after.push(filtered.data[i] - 1);
        }
    }
    Ok([ConfusionMatrix::new(2, &truth, &before), ConfusionMatrix::new(2, &truth, &after)])
}

/// Filters a probability image into the quality map.
pub fn postprocess(
    p_desired: Image<f32>,
    scan: &SurfaceScan,
    options: &QualityOptions,
) -> Result<QualityMap, QualityError> {
    if !(options.footprint_m2.is_finite() && options.footprint_m2 > 0.0) {
        return Err(QualityError::Footprint(options.footprint_m2));
    }
    let label = labels_from_probability(&p_desired);
    let p_desired_filtered = bilateral(&p_desired, options.bilateral_sigma_px, options.bilateral_sigma_p);
    let areas = pixel_areas(scan.cloud_in_camera, scan.intrinsics);
    let (label_filtered, footprint) = remove_small_patches(&labels_from_probability(&p_desired_filtered), &areas, options.footprint_m2);
    Ok(QualityMap { p_desired, p_desired_filtered, label, label_filtered, footprint })
}

/// The whole check of one scan with a trained model: features at the model's radius
/// and method (on a wet surface without the near-orthogonal pixels), probabilities,
/// filters.
pub fn check_surface(model: &SurfaceModel, scan: &SurfaceScan, options: &QualityOptions) -> Result<QualityMap, QualityError> {
    let mut features = compute_features(scan, &[model.radius_m], model.method)?.remove(0);
    if let Some(incidence) = options.wet_min_incidence_rad {
        features.reject_near_orthogonal(scan, incidence)?;
    }
    let p = predict_probabilities(model, &features)?;
    postprocess(p, scan, options)
}

/// The check of one georeferenced camera view ([`GeoView::surface_scan`]: its points back
/// in the camera frame, its reflectance); an error for a view without a camera or
/// reflectance.
pub fn check_view(model: &SurfaceModel, view: &GeoView, options: &QualityOptions) -> Result<QualityMap, QualityError> {
    let scan = view.surface_scan()?;
    check_surface(model, &scan.as_scan(), options)
}

impl QualityMap {
    /// The map on the cloud's points (any frame, e.g. the world-frame cloud of the same
    /// scan): the valid points with scalar fields `p_desired`, `label`, `label_filtered`.
    pub fn to_point_cloud(&self, cloud: &crate::cloud::OrganizedCloud) -> PointCloud {
        let mut points = Vec::new();
        let (mut p, mut l, mut lf) = (Vec::new(), Vec::new(), Vec::new());
        for (i, q) in cloud.points.iter().enumerate() {
            if !q.x.is_finite() {
                continue;
            }
            points.push(q.cast::<f64>());
            p.push(self.p_desired.data[i]);
            l.push(f32::from(self.label.data[i]));
            lf.push(f32::from(self.label_filtered.data[i]));
        }
        PointCloud {
            points,
            scalars: vec![("p_desired".into(), p), ("label".into(), l), ("label_filtered".into(), lf)],
            organized: None,
        }
    }

    /// An RGB picture of the filtered map: green desired, red undesired, black ignore,
    /// brighter where the filtered probability is more certain.
    pub fn to_rgb(&self) -> Image<[u8; 3]> {
        let data = self
            .label_filtered
            .data
            .iter()
            .zip(&self.p_desired_filtered.data)
            .map(|(&l, &p)| {
                let certainty = if p.is_finite() { (2.0 * (p - 0.5).abs()).clamp(0.0, 1.0) } else { 0.0 };
                let v = (96.0 + 159.0 * certainty) as u8;
                match l {
                    DESIRED => [0, v, 0],
                    UNDESIRED => [v, 0, 0],
                    _ => [0, 0, 0],
                }
            })
            .collect();
        Image { width: self.label_filtered.width, height: self.label_filtered.height, data }
    }

    /// Share of valid pixels labelled desired after filtering.
    pub fn desired_fraction(&self) -> f64 {
        let valid = self.label_filtered.data.iter().filter(|&&l| l == DESIRED || l == UNDESIRED).count();
        let desired = self.label_filtered.data.iter().filter(|&&l| l == DESIRED).count();
        desired as f64 / valid.max(1) as f64
    }
}
