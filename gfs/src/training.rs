//! Training a surface model for one production step from labelled feature images: the
//! 70/30 split, ANOVA feature selection, randomized hyper-parameter search of the forest,
//! the final fit and the held-out report.
//!
//! **Split.** Every training image is split 70/30 by *spatial blocks* (squares of
//! `block_px` pixels, shuffled with a seeded generator per image, taken into the training
//! part until it holds 70 % of the image's labelled pixels). A pixel-wise random split
//! would put a pixel and its neighbour (whose neighbourhoods overlap by over 90 %) on
//! both sides and report an optimistic accuracy; blocks at least as large as the
//! neighbourhood keep the test pixels honest. The study splits each image 70/30.
//!
//! **Selection.** ANOVA F-test on the training pixels, features above the median F kept.
//!
//! **Search.** `search_iterations` forests with randomly drawn hyper-parameters are
//! trained on 80 % of the training blocks and scored (balanced accuracy) on the other
//! 20 %; the best is refitted on all training pixels and scored on the test pixels.
//!
//! **Comparison.** With `compare`, the study's other classifiers (smartcore kNN and
//! SVM, [`crate::classifiers`]) are fitted on the same training rows and selected
//! features and scored on the same test rows as the forest ([`compare_classifiers`]).
//!
//! Labels follow ARCHITECTURE.md: 0 ignore, 1 desired, 2 undesired; any other value or a
//! label image of another size is an error. Labelled pixels without features (invalid
//! depth) are left out and counted.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::classifiers::{ClassifierError, ClassifierSpec, KnnParams, SvmParams};
use crate::features::{FeatureImage, feature_names};
use crate::forest::{ForestError, ForestParams, MaxFeatures, RandomForest, TrainingRows};
use crate::image::Image;
use crate::metrics::{ConfusionMatrix, Report};
use crate::model_file::{MODEL_FORMAT, MODEL_VERSION, SurfaceModel};
use crate::selection::{SelectionError, above_median, anova_f, correlation_table};
use crate::steps::CheckedStep;

/// Options of [`train_surface_model`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingOptions {
    /// Seed of the split, the search and the forests.
    pub seed: u64,
    /// Side of the split blocks (pixels).
    pub block_px: usize,
    /// Share of each image's labelled pixels used for training.
    pub train_fraction: f64,
    /// Number of hyper-parameter sets tried.
    pub search_iterations: usize,
    /// Largest number of training pixels (a seeded random subset beyond it).
    pub max_training_samples: usize,
    /// Also fit kNN and SVM on the same rows and report them next to the forest.
    pub compare: bool,
    /// Settings of the comparison kNN.
    pub knn: KnnParams,
    /// Settings of the comparison SVM.
    pub svm: SvmParams,
    /// Most test rows the comparison scores (a seeded subset beyond it, the same rows for
    /// every classifier): smartcore's SVC predicts one row at a time on one thread.
    pub comparison_test_rows: usize,
}

impl Default for TrainingOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            block_px: 32,
            train_fraction: 0.7,
            search_iterations: 8,
            max_training_samples: 200_000,
            compare: false,
            knn: KnnParams::default(),
            svm: SvmParams::default(),
            comparison_test_rows: 50_000,
        }
    }
}

/// One labelled training image.
#[derive(Debug, Clone, Copy)]
pub struct LabelledImage<'a> {
    /// Its features.
    pub features: &'a FeatureImage,
    /// Its labels (0 ignore, 1 desired, 2 undesired).
    pub labels: &'a Image<u8>,
}

/// Why training fails.
#[derive(Debug, thiserror::Error)]
pub enum TrainingError {
    /// Label image of the wrong size.
    #[error("label image {index} is {found:?} pixels but its features are {expected:?} (width, height)")]
    LabelSize {
        /// Image index.
        index: usize,
        /// Label size.
        found: (usize, usize),
        /// Feature size.
        expected: (usize, usize),
    },
    /// A label value other than 0, 1, 2.
    #[error("label image {index} has value {value} at pixel ({x}, {y}): labels are 0 ignore, 1 desired, 2 undesired")]
    LabelValue {
        /// Image index.
        index: usize,
        /// The value.
        value: u8,
        /// Column.
        x: usize,
        /// Row.
        y: usize,
    },
    /// Feature images that are not what this code computes.
    #[error("feature image {index} has features {found:?}, expected the {expected} features of this gfs at one radius and method")]
    Features {
        /// Image index.
        index: usize,
        /// Names found.
        found: Vec<String>,
        /// Number expected.
        expected: usize,
    },
    /// Feature images at different radii or methods.
    #[error("feature image {index} is at radius {radius_m} m ({method:?}), the first at {first_radius_m} m ({first_method:?})")]
    Mixed {
        /// Image index.
        index: usize,
        /// Its radius.
        radius_m: f64,
        /// Its method.
        method: crate::features::Method,
        /// The first image's radius.
        first_radius_m: f64,
        /// The first image's method.
        first_method: crate::features::Method,
    },
    /// A class is missing from the training or test part.
    #[error("the {part} part has {desired} desired and {undesired} undesired pixels: both classes are needed (label more of the missing class)")]
    MissingClass {
        /// "training" or "test".
        part: &'static str,
        /// Desired pixels.
        desired: usize,
        /// Undesired pixels.
        undesired: usize,
    },
    /// From feature selection.
    #[error(transparent)]
    Selection(#[from] SelectionError),
    /// From the forest.
    #[error(transparent)]
    Forest(#[from] ForestError),
    /// From a comparison classifier.
    #[error(transparent)]
    Classifier(#[from] ClassifierError),
}

/// Everything training produces.
#[derive(Debug, Clone)]
pub struct TrainingOutcome {
    /// The model, with its held-out report.
    pub model: SurfaceModel,
    /// F statistic of every feature (training pixels).
    pub anova_f: Vec<f64>,
    /// Correlations of the selected features (row-major square).
    pub correlation: Vec<f64>,
    /// Every hyper-parameter set tried with its validation balanced accuracy.
    pub search: Vec<(ForestParams, f64)>,
    /// Training and test pixel counts.
    pub pixels: (usize, usize),
    /// Labelled pixels left out for lack of features.
    pub labelled_without_features: usize,
    /// Per training image (in the order given), the pixels of the test part.
    pub held_out: Vec<Vec<bool>>,
    /// The comparison classifiers on the same rows (random forest, kNN, SVM), when
    /// asked for.
    pub comparison: Vec<ClassifierEvaluation>,
}

/// Checks a label image against its feature image.
pub fn check_labels(index: usize, labels: &Image<u8>, width: usize, height: usize) -> Result<(), TrainingError> {
    if (labels.width, labels.height) != (width, height) {
        return Err(TrainingError::LabelSize { index, found: (labels.width, labels.height), expected: (width, height) });
    }
    if let Some(i) = labels.data.iter().position(|&v| v > 2) {
        return Err(TrainingError::LabelValue { index, value: labels.data[i], x: i % width, y: i / width });
    }
    Ok(())
}

/// Splits the labelled pixels of one image by shuffled blocks: returns, per pixel, true
/// for the first part (`fraction` of the `members` pixels). `members` marks the pixels
/// taking part.
pub fn block_split(width: usize, height: usize, members: &[bool], block_px: usize, fraction: f64, rng: &mut ChaCha8Rng) -> Vec<bool> {
    let b = block_px.max(1);
    let (bx, by) = (width.div_ceil(b), height.div_ceil(b));
    let mut counts = vec![0usize; bx * by];
    for (i, _) in members.iter().enumerate().filter(|(_, m)| **m) {
        counts[(i / width / b) * bx + (i % width) / b] += 1;
    }
    let total: usize = counts.iter().sum();
    let mut order: Vec<usize> = (0..bx * by).filter(|&k| counts[k] > 0).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let mut first = vec![false; bx * by];
    let mut taken = 0usize;
    for k in order {
        if (taken as f64) < fraction * total as f64 {
            first[k] = true;
            taken += counts[k];
        }
    }
    (0..width * height).map(|i| members[i] && first[(i / width / b) * bx + (i % width) / b]).collect()
}

/// Gathers the selected columns of `rows` of the pooled feature matrix.
fn gather(x: &[f32], k: usize, rows: &[usize], columns: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(rows.len() * columns.len());
    for &r in rows {
        for &c in columns {
            out.push(x[r * k + c]);
        }
    }
    out
}

/// A random hyper-parameter set from the search space.
pub fn draw_params(rng: &mut ChaCha8Rng, seed: u64) -> ForestParams {
    let trees = [32, 48, 64];
    let depths = [8, 10, 12, 14, 16];
    let leaves = [1, 2, 4, 8, 16];
    let features = [MaxFeatures::Sqrt, MaxFeatures::Fraction(0.3), MaxFeatures::Fraction(0.5)];
    ForestParams {
        n_trees: trees[rng.random_range(0..trees.len())],
        max_depth: depths[rng.random_range(0..depths.len())],
        min_samples_leaf: leaves[rng.random_range(0..leaves.len())],
        max_features: features[rng.random_range(0..features.len())],
        seed,
    }
}

fn class_counts(y: &[u8]) -> (usize, usize) {
    let undesired = y.iter().filter(|&&v| v == 1).count();
    (y.len() - undesired, undesired)
}

/// Feature rows (row-major, the selected features) and their labels (0 desired, 1
/// undesired).
pub type Rows = (Vec<f32>, Vec<u8>);

/// The labelled pixels of a set of feature images, pooled, split and reduced to the
/// selected features: what every classifier is trained and scored on.
#[derive(Debug, Clone)]
pub struct PreparedRows {
    /// Radius and method of the features.
    pub radius_m: f64,
    /// Neighbourhood method of the features.
    pub method: crate::features::Method,
    /// F statistic of every feature (training pixels).
    pub anova_f: Vec<f64>,
    /// Indices of the selected features (above the median F).
    pub selected: Vec<usize>,
    /// Correlations of the selected features (row-major square).
    pub correlation: Vec<f64>,
    /// Training rows (selected features, row-major) and labels (0 desired, 1 undesired).
    pub train: Rows,
    /// Held-out test rows and labels.
    pub test: Rows,
    /// The search's fitting and validation parts of the training rows, when both hold
    /// both classes.
    pub search: Option<(Rows, Rows)>,
    /// Labelled pixels left out for lack of features.
    pub labelled_without_features: usize,
    /// Per image (in the order given), the pixels of the test part.
    pub held_out: Vec<Vec<bool>>,
}

/// Pools the labelled pixels of `images`, splits them 70/30 by blocks, selects features
/// by ANOVA on the training part.
pub fn prepare_rows(images: &[LabelledImage], options: &TrainingOptions) -> Result<PreparedRows, TrainingError> {
    let names = feature_names();
    let k = names.len();
    let first = images.first().map(|i| (i.features.radius_m, i.features.method));
    // Pool the labelled pixels with features: x (rows × k), y (0 desired, 1 undesired),
    // and whether each is in the training part, and in the search's fitting part.
    let mut x = Vec::new();
    let mut y = Vec::new();
    let mut train = Vec::new();
    let mut fit = Vec::new();
    let mut without = 0usize;
    let mut held_out = Vec::with_capacity(images.len());
    for (index, image) in images.iter().enumerate() {
        let f = image.features;
        if f.names != names {
            return Err(TrainingError::Features { index, found: f.names.clone(), expected: k });
        }
        if let Some((radius_m, method)) = first
            && (f.radius_m != radius_m || f.method != method) {
                return Err(TrainingError::Mixed { index, radius_m: f.radius_m, method: f.method, first_radius_m: radius_m, first_method: method });
            }
        check_labels(index, image.labels, f.width, f.height)?;
        let usable: Vec<bool> = (0..f.width * f.height)
            .map(|i| image.labels.data[i] > 0 && f.pixel(i).iter().all(|v| v.is_finite()))
            .collect();
        without += (0..usable.len()).filter(|&i| image.labels.data[i] > 0 && !usable[i]).count();
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        rng.set_stream(2 * index as u64);
        let in_train = block_split(f.width, f.height, &usable, options.block_px, options.train_fraction, &mut rng);
        rng.set_stream(2 * index as u64 + 1);
        let in_fit = block_split(f.width, f.height, &in_train, options.block_px, 0.8, &mut rng);
        for i in (0..usable.len()).filter(|&i| usable[i]) {
            x.extend_from_slice(f.pixel(i));
            y.push(image.labels.data[i] - 1);
            train.push(in_train[i]);
            fit.push(in_fit[i]);
        }
        held_out.push(usable.iter().zip(&in_train).map(|(u, t)| *u && !t).collect());
    }
    let mut train_rows: Vec<usize> = (0..y.len()).filter(|&r| train[r]).collect();
    let test_rows: Vec<usize> = (0..y.len()).filter(|&r| !train[r]).collect();
    if train_rows.len() > options.max_training_samples {
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        rng.set_stream(u64::MAX);
        for i in 0..options.max_training_samples {
            let j = rng.random_range(i..train_rows.len());
            train_rows.swap(i, j);
        }
        train_rows.truncate(options.max_training_samples);
        train_rows.sort_unstable();
    }
    let labels_of = |rows: &[usize]| -> Vec<u8> { rows.iter().map(|&r| y[r]).collect() };
    let (train_y, test_y) = (labels_of(&train_rows), labels_of(&test_rows));
    for (part, labels) in [("training", &train_y), ("test", &test_y)] {
        let (desired, undesired) = class_counts(labels);
        if desired == 0 || undesired == 0 {
            return Err(TrainingError::MissingClass { part, desired, undesired });
        }
    }
    let all: Vec<usize> = (0..k).collect();
    let anova_f = anova_f(&gather(&x, k, &train_rows, &all), k, &train_y)?;
    let selected = above_median(&anova_f);
    let train_x = gather(&x, k, &train_rows, &selected);
    let correlation = correlation_table(&train_x, selected.len(), &(0..selected.len()).collect::<Vec<_>>());
    // The search's fitting/validation split of the training rows.
    let fit_rows: Vec<usize> = train_rows.iter().copied().filter(|&r| fit[r]).collect();
    let val_rows: Vec<usize> = train_rows.iter().copied().filter(|&r| !fit[r]).collect();
    let (fit_y, val_y) = (labels_of(&fit_rows), labels_of(&val_rows));
    let search_possible = {
        let (a, b) = class_counts(&fit_y);
        let (c, d) = class_counts(&val_y);
        a > 0 && b > 0 && c > 0 && d > 0
    };
    let search = search_possible.then(|| ((gather(&x, k, &fit_rows, &selected), fit_y), (gather(&x, k, &val_rows, &selected), val_y)));
    let (radius_m, method) = first.unwrap_or((0.0, crate::features::Method::Fast));
    Ok(PreparedRows {
        radius_m,
        method,
        anova_f,
        correlation,
        train: (train_x, train_y),
        test: (gather(&x, k, &test_rows, &selected), test_y),
        search,
        selected,
        labelled_without_features: without,
        held_out,
    })
}

/// Randomized search: `options.search_iterations` forests with drawn hyper-parameters
/// fitted on the search's fitting part and scored (balanced accuracy) on its validation
/// part. Returns the best set (the default set without a search) and every set tried.
pub fn search_forest(rows: &PreparedRows, options: &TrainingOptions) -> Result<(ForestParams, Vec<(ForestParams, f64)>), TrainingError> {
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    rng.set_stream(u64::MAX - 1);
    let mut search = Vec::new();
    let mut best = ForestParams { seed: options.seed, ..ForestParams::default() };
    if let Some(((fit_x, fit_y), (val_x, val_y))) = &rows.search {
        let fit_rows = TrainingRows::new(fit_x, rows.selected.len(), fit_y, 2)?;
        let mut best_score = f64::NEG_INFINITY;
        for _ in 0..options.search_iterations {
            let params = draw_params(&mut rng, options.seed);
            let forest = fit_rows.fit(&params)?;
            let score = ConfusionMatrix::new(2, val_y, &forest.predict(val_x)?).balanced_accuracy();
            if score > best_score {
                best_score = score;
                best = params;
            }
            search.push((params, score));
        }
    }
    Ok((best, search))
}

/// One classifier of the comparison, scored on the held-out rows.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClassifierEvaluation {
    /// Which classifier, with its settings.
    pub spec: ClassifierSpec,
    /// Rows it was fitted on (after its own subsampling).
    pub training_rows: usize,
    /// Test rows it was scored on.
    pub test_rows: usize,
    /// Whether it gives class probabilities.
    pub has_probabilities: bool,
    /// Its held-out scores.
    pub report: Report,
}

/// The test rows the comparison scores: all of them, or a seeded subset of
/// `options.comparison_test_rows` (the same for every classifier).
fn comparison_test_rows(rows: &PreparedRows, options: &TrainingOptions) -> Rows {
    let k = rows.selected.len();
    let (test_x, test_y) = &rows.test;
    let n_test = test_y.len();
    if n_test <= options.comparison_test_rows {
        return (test_x.clone(), test_y.clone());
    }
    let mut picked: Vec<usize> = (0..n_test).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    rng.set_stream(u64::MAX - 2);
    for i in 0..options.comparison_test_rows {
        let j = rng.random_range(i..n_test);
        picked.swap(i, j);
    }
    picked.truncate(options.comparison_test_rows);
    picked.sort_unstable();
    let all: Vec<usize> = (0..k).collect();
    (gather(test_x, k, &picked, &all), picked.iter().map(|&r| test_y[r]).collect())
}

/// Fits each of `specs` on the training rows of `rows` and scores it on the same test
/// rows (all of them, or a seeded subset of `options.comparison_test_rows`).
pub fn compare_classifiers(rows: &PreparedRows, specs: &[ClassifierSpec], step: CheckedStep, options: &TrainingOptions) -> Result<Vec<ClassifierEvaluation>, TrainingError> {
    let k = rows.selected.len();
    let (test_x, test_y) = comparison_test_rows(rows, options);
    specs
        .iter()
        .map(|spec| {
            let prediction = spec.fit_predict(&rows.train.0, &rows.train.1, &test_x, k)?;
            Ok(ClassifierEvaluation {
                spec: *spec,
                training_rows: prediction.training_rows,
                test_rows: test_y.len(),
                has_probabilities: prediction.p_desired.is_some(),
                report: Report::new(ConfusionMatrix::new(2, &test_y, &prediction.labels), &step.surface_types()),
            })
        })
        .collect()
}

/// Trains the model of `step` from labelled feature images; with `options.compare`,
/// also fits kNN and SVM on the same rows and reports all three.
pub fn train_surface_model(step: CheckedStep, images: &[LabelledImage], options: &TrainingOptions) -> Result<TrainingOutcome, TrainingError> {
    let rows = prepare_rows(images, options)?;
    let (best, search) = search_forest(&rows, options)?;
    let k = rows.selected.len();
    let forest = RandomForest::fit(&rows.train.0, k, &rows.train.1, 2, &best)?;
    let report = Report::new(ConfusionMatrix::new(2, &rows.test.1, &forest.predict(&rows.test.0)?), &step.surface_types());
    let comparison = if options.compare {
        // The model's forest is scored on the comparison's test rows rather than fitted
        // again (the same rows and settings give the same forest).
        let (test_x, test_y) = comparison_test_rows(&rows, options);
        let mut all = vec![ClassifierEvaluation {
            spec: ClassifierSpec::RandomForest(best),
            training_rows: rows.train.1.len(),
            test_rows: test_y.len(),
            has_probabilities: true,
            report: Report::new(ConfusionMatrix::new(2, &test_y, &forest.predict(&test_x)?), &step.surface_types()),
        }];
        all.extend(compare_classifiers(&rows, &[ClassifierSpec::Knn(options.knn), ClassifierSpec::Svm(options.svm)], step, options)?);
        all
    } else {
        Vec::new()
    };
    let model = SurfaceModel {
        format: MODEL_FORMAT.to_string(),
        version: MODEL_VERSION,
        step,
        radius_m: rows.radius_m,
        method: rows.method,
        feature_names: feature_names(),
        selected: rows.selected.clone(),
        forest,
        validation: Some(report),
    };
    Ok(TrainingOutcome {
        model,
        pixels: (rows.train.1.len(), rows.test.1.len()),
        labelled_without_features: rows.labelled_without_features,
        held_out: rows.held_out,
        anova_f: rows.anova_f,
        correlation: rows.correlation,
        search,
        comparison,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_split_takes_whole_blocks_and_the_fraction() {
        let (w, h) = (64, 64);
        let members = vec![true; w * h];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let split = block_split(w, h, &members, 16, 0.7, &mut rng);
        let taken = split.iter().filter(|v| **v).count();
        assert!((taken as f64 / (w * h) as f64 - 0.75).abs() < 1e-9, "12 of 16 blocks: {taken}");
        for by in 0..4 {
            for bx in 0..4 {
                let v = split[by * 16 * w + bx * 16];
                assert!((0..16).all(|y| (0..16).all(|x| split[(by * 16 + y) * w + bx * 16 + x] == v)));
            }
        }
    }

    #[test]
    fn bad_labels_are_errors() {
        let labels = Image::new(2, 2, vec![0u8, 1, 2, 3]).expect("valid");
        assert!(matches!(check_labels(0, &labels, 2, 2), Err(TrainingError::LabelValue { value: 3, x: 1, y: 1, .. })));
        assert!(matches!(check_labels(0, &labels, 3, 2), Err(TrainingError::LabelSize { .. })));
    }
}
