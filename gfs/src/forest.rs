//! Random forest classifier with class probabilities: parallel, deterministic, serde.
//!
//! Breiman (2001) forests of CART trees as scikit-learn builds them (bootstrap samples,
//! `max_features` candidate features per split, Gini impurity, class probabilities as
//! the mean of the trees' leaf class fractions), with one difference in how splits are
//! searched: features are binned once into at most 256 quantile bins and each node
//! builds class histograms over bins instead of sorting its samples (the histogram
//! method of LightGBM and scikit-learn's `HistGradientBoosting`). Thresholds are bin
//! edges, stored as feature values, so prediction reads raw features.
//!
//! Determinism: tree `t` draws its bootstrap and feature choices from a `ChaCha8Rng`
//! seeded with the forest seed on stream `t`; trees are grown in parallel (rayon) and
//! kept in tree order, predictions sum the trees in that order, so the model and its
//! probabilities are bit-identical for any thread count.
//!
//! Prediction: all trees' nodes are copied into one contiguous array (12-byte nodes,
//! the right child next to the left one, leaves pointing to themselves), and rows go
//! through each tree 8 at a time, every row taking one step per round without a
//! data-dependent branch until all 8 rest on leaves. The 8 traversals are independent,
//! so the processor overlaps their loads instead of waiting on one chain of dependent
//! node lookups. The model file keeps the per-tree arrays; loading checks them (children
//! after their parent, features and leaf offsets in range), so a corrupt file is an
//! error rather than a panic or an endless loop.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How many features are tried at each split.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaxFeatures {
    /// `round(sqrt(K))` (the usual choice for classification).
    Sqrt,
    /// `round(fraction · K)`, at least 1.
    Fraction(f64),
    /// All features (bagged trees).
    All,
}

impl MaxFeatures {
    fn count(self, n_features: usize) -> usize {
        let k = match self {
            Self::Sqrt => (n_features as f64).sqrt().round() as usize,
            Self::Fraction(f) => (f * n_features as f64).round() as usize,
            Self::All => n_features,
        };
        k.clamp(1, n_features.max(1))
    }
}

/// Hyper-parameters of a forest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ForestParams {
    /// Number of trees.
    pub n_trees: usize,
    /// Largest depth of a tree (root at depth 0).
    pub max_depth: usize,
    /// Fewest (bootstrap-weighted) samples in a leaf.
    pub min_samples_leaf: usize,
    /// Features tried per split.
    pub max_features: MaxFeatures,
    /// Seed of the forest.
    pub seed: u64,
}

impl Default for ForestParams {
    fn default() -> Self {
        Self { n_trees: 64, max_depth: 12, min_samples_leaf: 2, max_features: MaxFeatures::Sqrt, seed: 0 }
    }
}

/// Why a forest cannot be trained or used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ForestError {
    /// Shapes disagree.
    #[error("{values} feature values do not make {rows} rows of {features} features")]
    Shape {
        /// Values given.
        values: usize,
        /// Rows expected.
        rows: usize,
        /// Features per row.
        features: usize,
    },
    /// A feature value is NaN or infinite.
    #[error("feature {feature} of row {row} is {value}: features must be finite")]
    NotFinite {
        /// Row.
        row: usize,
        /// Feature index.
        feature: usize,
        /// The value.
        value: f32,
    },
    /// A label outside `0..n_classes`.
    #[error("label {label} of row {row} is outside 0..{n_classes}")]
    Label {
        /// Row.
        row: usize,
        /// The label.
        label: u8,
        /// Number of classes.
        n_classes: usize,
    },
    /// More rows than a tree's bootstrap weights are packed for.
    #[error("a forest trains on fewer than {MAX_ROWS} rows, got {rows}")]
    TooManyRows {
        /// Rows given.
        rows: usize,
    },
    /// More features than the prediction code handles.
    #[error("a forest takes at most {MAX_FEATURES} features, got {features}")]
    TooManyFeatures {
        /// Features given.
        features: usize,
    },
    /// Trees that do not form a valid forest (a corrupt model file).
    #[error("inconsistent forest: {message}")]
    Corrupt {
        /// What is wrong.
        message: String,
    },
    /// No rows to learn from.
    #[error("training needs at least one row, got none")]
    NoRows,
    /// A forest of no trees asked for.
    #[error("a forest needs at least one tree, got n_trees = 0")]
    NoTrees,
}

/// Checks that `x` holds `rows × n_features` finite values.
pub fn check_features(x: &[f32], n_features: usize) -> Result<usize, ForestError> {
    if n_features == 0 || !x.len().is_multiple_of(n_features) {
        return Err(ForestError::Shape { values: x.len(), rows: x.len() / n_features.max(1), features: n_features });
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(ForestError::NotFinite { row: i / n_features, feature: i % n_features, value: x[i] });
    }
    Ok(x.len() / n_features)
}

const LEAF: u32 = u32::MAX;

/// One tree, as flat arrays: node `i` tests `feature[i] ≤ threshold[i]` and goes to
/// `children[i][0]` if so, else `children[i][1]`; a leaf has `feature == u32::MAX` and
/// `children[i][0]` is the offset of its class probabilities in `leaf_values`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tree {
    feature: Vec<u32>,
    threshold: Vec<f32>,
    children: Vec<[u32; 2]>,
    leaf_values: Vec<f32>,
}

impl Tree {
    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.feature.len()
    }
}

/// The serialised form of a forest (the model file's `forest` object).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ForestData {
    n_features: usize,
    n_classes: usize,
    params: ForestParams,
    trees: Vec<Tree>,
}

/// A trained forest.
///
/// Prediction reads a flattened copy of the trees (every tree's nodes in one contiguous
/// array) built when the forest is fitted or loaded; the file holds the trees only.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "ForestData", into = "ForestData")]
pub struct RandomForest {
    data: ForestData,
    flat: FlatForest,
}

impl PartialEq for RandomForest {
    fn eq(&self, other: &Self) -> bool {
        // The flat copy is a function of the trees.
        self.data == other.data
    }
}

impl From<RandomForest> for ForestData {
    fn from(forest: RandomForest) -> Self {
        forest.data
    }
}

impl TryFrom<ForestData> for RandomForest {
    type Error = String;

    /// Checks the trees (children after their parent and inside the tree, features
    /// inside the rows, leaf values inside the table) so that a corrupt file is an
    /// error, not a panic or an endless loop at prediction.
    fn try_from(data: ForestData) -> Result<Self, String> {
        if data.n_features > MAX_FEATURES {
            return Err(ForestError::TooManyFeatures { features: data.n_features }.to_string());
        }
        if data.n_classes == 0 || data.n_features == 0 || data.trees.is_empty() {
            return Err(format!("a forest needs classes, features and trees, got {}, {} and {}", data.n_classes, data.n_features, data.trees.len()));
        }
        for (t, tree) in data.trees.iter().enumerate() {
            let n = tree.feature.len();
            if n == 0 || tree.threshold.len() != n || tree.children.len() != n {
                return Err(format!("tree {t} has {n} features, {} thresholds and {} children", tree.threshold.len(), tree.children.len()));
            }
            for i in 0..n {
                let [a, b] = tree.children[i];
                let bad = if tree.feature[i] == LEAF {
                    a as usize + data.n_classes > tree.leaf_values.len()
                } else {
                    tree.feature[i] as usize >= data.n_features || a as usize <= i || b != a + 1 || b as usize >= n || !tree.threshold[i].is_finite()
                };
                if bad {
                    return Err(format!("tree {t} node {i} is inconsistent (feature {}, children {a} and {b})", tree.feature[i]));
                }
            }
        }
        Ok(Self { flat: FlatForest::new(&data.trees), data })
    }
}

/// One node of a [`FlatForest`]: an internal node sends a row to `left` if
/// `row[feature] <= threshold`, else to `left + 1`; a leaf has `left` = its own index and
/// `threshold` = +∞, so a row that reached it stays there.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FlatNode {
    threshold: f32,
    feature: u32,
    left: u32,
}

/// All trees of a forest in one contiguous node array, for prediction: tree `t`'s nodes
/// start at `roots[t]`, and `leaf_value[i]` is the offset of leaf `i`'s class
/// probabilities in the trees' leaf tables, laid end to end in `values`.
#[derive(Debug, Clone, PartialEq)]
struct FlatForest {
    nodes: Vec<FlatNode>,
    roots: Vec<u32>,
    leaf_value: Vec<u32>,
    values: Vec<f32>,
}

/// Most features a forest takes (a power of two, so that the flat traversal's row lookups
/// need no bounds check); wider forests are rejected at fit and load. The GFS has 26.
pub const MAX_FEATURES: usize = 64;

/// Rows a forest trains on, at most (exclusive): a row's bootstrap weight shares a 32-bit
/// word with its class. The GFS trains on at most 200 000.
pub const MAX_ROWS: usize = 1 << 24;

/// Rows pushed through a tree together: independent traversals the processor overlaps.
const LANES: usize = 8;

impl FlatForest {
    fn new(trees: &[Tree]) -> Self {
        let mut flat = Self { nodes: Vec::new(), roots: Vec::new(), leaf_value: Vec::new(), values: Vec::new() };
        for tree in trees {
            let base = flat.nodes.len() as u32;
            let value_base = flat.values.len() as u32;
            flat.roots.push(base);
            for i in 0..tree.node_count() {
                let here = base + i as u32;
                if tree.feature[i] == LEAF {
                    flat.nodes.push(FlatNode { threshold: f32::INFINITY, feature: 0, left: here });
                    flat.leaf_value.push(value_base + tree.children[i][0]);
                } else {
                    flat.nodes.push(FlatNode { threshold: tree.threshold[i], feature: tree.feature[i], left: base + tree.children[i][0] });
                    flat.leaf_value.push(u32::MAX);
                }
            }
            flat.values.extend_from_slice(&tree.leaf_values);
        }
        flat
    }

    /// Adds the leaf probabilities of every tree for up to [`LANES`] rows (`rows`, `k`
    /// features each, `k ≤ MAX_FEATURES`) to `out` (`rows × c`).
    #[inline]
    fn accumulate(&self, rows: &[f32], k: usize, c: usize, out: &mut [f32]) {
        let n = rows.len() / k;
        // The group's rows in a fixed-size table (lanes past the last row repeat it and
        // their results are dropped), indexed so that no lookup needs a bounds check.
        let mut table = [0.0f32; LANES * MAX_FEATURES];
        for lane in 0..LANES {
            let r = lane.min(n - 1);
            table[lane * MAX_FEATURES..lane * MAX_FEATURES + k].copy_from_slice(&rows[r * k..(r + 1) * k]);
        }
        for &root in &self.roots {
            let mut at = [root; LANES];
            // Every row steps until all of them rest on a leaf (a leaf points to itself).
            loop {
                let mut moved = 0u32;
                for lane in 0..LANES {
                    let node = at[lane];
                    let nd = self.nodes[node as usize];
                    let value = table[lane * MAX_FEATURES + (nd.feature as usize & (MAX_FEATURES - 1))];
                    let next = nd.left + u32::from(value > nd.threshold);
                    moved |= next ^ node;
                    at[lane] = next;
                }
                if moved == 0 {
                    break;
                }
            }
            for (lane, &node) in at.iter().enumerate().take(n) {
                let v = self.leaf_value[node as usize] as usize;
                for (o, p) in out[lane * c..(lane + 1) * c].iter_mut().zip(&self.values[v..v + c]) {
                    *o += p;
                }
            }
        }
    }
}

/// Features binned once for all trees: `bins[f * n + i]` is the bin of row `i`, and
/// `edges[f][b]` the largest value of bin `b`.
struct Binned {
    n: usize,
    bins: Vec<u8>,
    edges: Vec<Vec<f32>>,
}

impl Binned {
    fn new(x: &[f32], n: usize, n_features: usize) -> Self {
        let columns: Vec<(Vec<u8>, Vec<f32>)> = (0..n_features)
            .into_par_iter()
            .map(|f| {
                let mut values: Vec<f32> = (0..n).map(|i| x[i * n_features + f]).collect();
                values.sort_by(f32::total_cmp);
                values.dedup();
                // Up to 256 bins with about equal counts of distinct values; every edge is
                // a value present in the data.
                let edges: Vec<f32> = if values.len() <= 256 {
                    values
                } else {
                    let mut e: Vec<f32> = (1..=256).map(|b| values[(b * values.len() / 256).min(values.len()) - 1]).collect();
                    e.dedup();
                    e
                };
                let bins = (0..n)
                    .map(|i| {
                        let v = x[i * n_features + f];
                        edges.partition_point(|e| *e < v).min(edges.len() - 1) as u8
                    })
                    .collect();
                (bins, edges)
            })
            .collect();
        let mut bins = Vec::with_capacity(n * n_features);
        let mut edges = Vec::with_capacity(n_features);
        for (b, e) in columns {
            bins.extend(b);
            edges.push(e);
        }
        Self { n, bins, edges }
    }

    fn bin(&self, feature: usize, row: usize) -> usize {
        usize::from(self.bins[feature * self.n + row])
    }
}

struct Split {
    feature: usize,
    bin: usize,
    score: f64,
}

/// Training rows checked and binned once, for several forests (a hyper-parameter search
/// fits many on the same rows; binning sorts every feature column).
pub struct TrainingRows<'y> {
    binned: Binned,
    y: &'y [u8],
    n_features: usize,
    n_classes: usize,
}

impl<'y> TrainingRows<'y> {
    /// The rows `x` (`rows × n_features`, row-major, finite) with labels `y` in
    /// `0..n_classes`.
    pub fn new(x: &[f32], n_features: usize, y: &'y [u8], n_classes: usize) -> Result<Self, ForestError> {
        let n = check_features(x, n_features)?;
        if n != y.len() {
            return Err(ForestError::Shape { values: x.len(), rows: y.len(), features: n_features });
        }
        if n == 0 {
            return Err(ForestError::NoRows);
        }
        if n_features > MAX_FEATURES {
            return Err(ForestError::TooManyFeatures { features: n_features });
        }
        if n >= MAX_ROWS {
            return Err(ForestError::TooManyRows { rows: n });
        }
        if let Some(row) = y.iter().position(|&l| usize::from(l) >= n_classes) {
            return Err(ForestError::Label { row, label: y[row], n_classes });
        }
        Ok(Self { binned: Binned::new(x, n, n_features), y, n_features, n_classes })
    }

    /// A forest trained on these rows with `params`.
    pub fn fit(&self, params: &ForestParams) -> Result<RandomForest, ForestError> {
        if params.n_trees == 0 {
            return Err(ForestError::NoTrees);
        }
        let trees = (0..params.n_trees)
            .into_par_iter()
            .map(|t| {
                let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
                rng.set_stream(t as u64);
                grow_tree(&self.binned, self.y, self.n_classes, params, &mut rng)
            })
            .collect();
        let data = ForestData { n_features: self.n_features, n_classes: self.n_classes, params: *params, trees };
        RandomForest::try_from(data).map_err(|message| ForestError::Corrupt { message })
    }
}

impl RandomForest {
    /// Trains a forest on `x` (`rows × n_features`, row-major, finite) and labels
    /// `y` in `0..n_classes` ([`TrainingRows`] to fit several on the same rows).
    pub fn fit(x: &[f32], n_features: usize, y: &[u8], n_classes: usize, params: &ForestParams) -> Result<Self, ForestError> {
        TrainingRows::new(x, n_features, y, n_classes)?.fit(params)
    }

    /// Class probabilities of every row of `x`: `rows × n_classes`, row-major.
    pub fn predict_proba(&self, x: &[f32]) -> Result<Vec<f32>, ForestError> {
        let n = check_features(x, self.data.n_features)?;
        let (k, c) = (self.data.n_features, self.data.n_classes);
        let mut out = vec![0.0f32; n * c];
        // Blocks of rows in parallel (a fixed size, so the result does not depend on the
        // thread count); within a block, LANES rows at a time through every tree.
        const BLOCK: usize = 1024;
        let scale = 1.0 / self.data.trees.len() as f32;
        out.par_chunks_mut(BLOCK * c).enumerate().for_each(|(b, chunk)| {
            let rows = &x[b * BLOCK * k..(b * BLOCK + chunk.len() / c) * k];
            for (group, out) in rows.chunks(LANES * k).zip(chunk.chunks_mut(LANES * c)) {
                self.flat.accumulate(group, k, c, out);
            }
            for v in chunk.iter_mut() {
                *v *= scale;
            }
        });
        Ok(out)
    }

    /// Most probable class of every row (ties to the lower class).
    pub fn predict(&self, x: &[f32]) -> Result<Vec<u8>, ForestError> {
        let p = self.predict_proba(x)?;
        Ok(p.chunks(self.data.n_classes).map(argmax).collect())
    }

    /// Features per row.
    pub fn n_features(&self) -> usize {
        self.data.n_features
    }

    /// Number of classes.
    pub fn n_classes(&self) -> usize {
        self.data.n_classes
    }

    /// The hyper-parameters it was trained with.
    pub fn params(&self) -> &ForestParams {
        &self.data.params
    }

    /// Total number of nodes over all trees.
    pub fn node_count(&self) -> usize {
        self.data.trees.iter().map(Tree::node_count).sum()
    }
}

/// Index of the largest value (first on ties).
pub fn argmax(p: &[f32]) -> u8 {
    let mut best = 0;
    for (i, v) in p.iter().enumerate() {
        if *v > p[best] {
            best = i;
        }
    }
    best as u8
}

fn grow_tree(data: &Binned, y: &[u8], n_classes: usize, params: &ForestParams, rng: &mut ChaCha8Rng) -> Tree {
    let n = data.n;
    let n_features = data.edges.len();
    // Bootstrap: n draws with replacement, kept as weights of the distinct rows.
    let mut weight = vec![0u32; n];
    for _ in 0..n {
        weight[rng.random_range(0..n)] += 1;
    }
    let mut rows: Vec<u32> = (0..n as u32).filter(|&i| weight[i as usize] > 0).collect();
    // Each row's bootstrap weight and class in one word (the weight is below
    // `MAX_ROWS` = 2^24), so that a histogram reads one array per row besides the column.
    let packed: Vec<u32> = weight.iter().zip(y).map(|(w, &c)| (w << 8) | u32::from(c)).collect();
    let mut tree = Tree { feature: Vec::new(), threshold: Vec::new(), children: Vec::new(), leaf_values: Vec::new() };
    let mut features: Vec<usize> = (0..n_features).collect();
    let tries = params.max_features.count(n_features);
    let min_leaf = params.min_samples_leaf.max(1) as f64;
    let mut hist = vec![0u32; 256 * n_classes];
    let (mut left, mut best_left) = (vec![0.0f64; n_classes], vec![0.0f64; n_classes]);
    // Work stack of (node index, row range, depth, class weights): a split knows its
    // children's class weights, so only the root's are counted.
    tree.feature.push(LEAF);
    tree.threshold.push(0.0);
    tree.children.push([0, 0]);
    let mut root_totals = vec![0.0f64; n_classes];
    for &r in &rows {
        root_totals[usize::from(y[r as usize])] += f64::from(weight[r as usize]);
    }
    let mut stack = vec![(0usize, 0usize, rows.len(), 0usize, root_totals)];
    while let Some((node, lo, hi, depth, totals)) = stack.pop() {
        let node_rows = &mut rows[lo..hi];
        let total: f64 = totals.iter().sum();
        let pure = totals.iter().filter(|&&t| t > 0.0).count() <= 1;
        let split = if pure || depth >= params.max_depth || total < 2.0 * min_leaf {
            None
        } else {
            best_split(data, &packed, node_rows, &totals, &mut features, tries, min_leaf, &mut hist, [&mut left, &mut best_left], rng)
        };
        match split {
            None => {
                tree.children[node] = [tree.leaf_values.len() as u32, 0];
                tree.leaf_values.extend(totals.iter().map(|t| (t / total) as f32));
            }
            Some(split) => {
                // Partition rows: bin ≤ split.bin to the left.
                let mut left_end = 0;
                for i in 0..node_rows.len() {
                    if data.bin(split.feature, node_rows[i] as usize) <= split.bin {
                        node_rows.swap(i, left_end);
                        left_end += 1;
                    }
                }
                let left = tree.feature.len();
                for _ in 0..2 {
                    tree.feature.push(LEAF);
                    tree.threshold.push(0.0);
                    tree.children.push([0, 0]);
                }
                tree.feature[node] = split.feature as u32;
                tree.threshold[node] = data.edges[split.feature][split.bin];
                tree.children[node] = [left as u32, left as u32 + 1];
                // Class weights are sums of integer counts, exact in f64.
                let right_totals = totals.iter().zip(&best_left).map(|(t, l)| t - l).collect();
                stack.push((left + 1, lo + left_end, hi, depth + 1, right_totals));
                stack.push((left, lo, lo + left_end, depth + 1, best_left.clone()));
            }
        }
    }
    tree
}

/// The best Gini split over `tries` random features (more if none of them splits, as
/// scikit-learn does).
///
/// `hist` is all zeros on entry and is left so: only the bins the node's rows occupy are
/// scanned and cleared. A deep node holds few rows, so scanning all 256 bins would cost
/// more than building its histogram; bins outside the occupied range leave one side empty
/// and cannot split, and empty bins inside it repeat the previous bin's score, which never
/// beats itself, so the best split is the same as over all bins. The best split's class
/// weights on the left are left in `best_left`.
#[allow(clippy::too_many_arguments)]
fn best_split(
    data: &Binned,
    packed: &[u32],
    rows: &[u32],
    totals: &[f64],
    features: &mut [usize],
    tries: usize,
    min_leaf: f64,
    hist: &mut [u32],
    [left, best_left]: [&mut [f64]; 2],
    rng: &mut ChaCha8Rng,
) -> Option<Split> {
    let c = totals.len();
    let total: f64 = totals.iter().sum();
    let parent = totals.iter().map(|t| t * t).sum::<f64>() / total;
    let mut best: Option<Split> = None;
    for tried in 0..features.len() {
        if tried >= tries && best.is_some() {
            break;
        }
        let pick = rng.random_range(tried..features.len());
        features.swap(tried, pick);
        let f = features[tried];
        if data.edges[f].len() < 2 {
            continue;
        }
        let column = &data.bins[f * data.n..(f + 1) * data.n];
        let (mut first, mut last) = (u8::MAX, 0u8);
        for &r in rows {
            let r = r as usize;
            let b = column[r];
            (first, last) = (first.min(b), last.max(b));
            let p = packed[r];
            hist[usize::from(b) * c + (p & 0xff) as usize] += p >> 8;
        }
        let occupied = &mut hist[usize::from(first) * c..(usize::from(last) + 1) * c];
        left.fill(0.0);
        let mut left_total = 0.0;
        // The last occupied bin would leave nothing on the right.
        for (b, counts) in (usize::from(first)..usize::from(last)).zip(occupied.chunks_exact(c)) {
            for (l, &h) in left.iter_mut().zip(counts) {
                *l += f64::from(h);
                left_total += f64::from(h);
            }
            let right_total = total - left_total;
            if left_total < min_leaf || right_total < min_leaf {
                continue;
            }
            let mut l2 = 0.0;
            let mut r2 = 0.0;
            for (l, t) in left.iter().zip(totals) {
                l2 += l * l;
                let rj = t - l;
                r2 += rj * rj;
            }
            let score = l2 / left_total + r2 / right_total;
            if score > parent + 1e-12 * total && best.as_ref().is_none_or(|s| score > s.score) {
                best = Some(Split { feature: f, bin: b, score });
                best_left.copy_from_slice(left);
            }
        }
        occupied.fill(0);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two noisy Gaussian blobs in 4 features, 2 of them informative.
    fn blobs(n: usize, seed: u64) -> (Vec<f32>, Vec<u8>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..n {
            let class = (i % 2) as u8;
            let shift = if class == 1 { 1.5 } else { 0.0 };
            for f in 0..4 {
                let noise: f32 = rng.random_range(-1.0..1.0) + rng.random_range(-1.0..1.0);
                x.push(noise + if f < 2 { shift } else { 0.0 });
            }
            y.push(class);
        }
        (x, y)
    }

    #[test]
    fn learns_separable_classes_with_probabilities() {
        let (x, y) = blobs(4000, 1);
        let forest = RandomForest::fit(&x, 4, &y, 2, &ForestParams { n_trees: 20, ..ForestParams::default() }).expect("trains");
        let (tx, ty) = blobs(2000, 2);
        let p = forest.predict_proba(&tx).expect("predicts");
        assert!(p.chunks(2).all(|r| (r[0] + r[1] - 1.0).abs() < 1e-5));
        let predicted = forest.predict(&tx).expect("predicts");
        let correct = predicted.iter().zip(&ty).filter(|(a, b)| a == b).count();
        let accuracy = correct as f64 / ty.len() as f64;
        // The Bayes accuracy of these blobs is about 0.87.
        assert!(accuracy > 0.8, "accuracy {accuracy}");
    }

    #[test]
    fn same_seed_same_forest_for_any_thread_count() {
        let (x, y) = blobs(1000, 3);
        let params = ForestParams { n_trees: 8, seed: 42, ..ForestParams::default() };
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool").install(|| RandomForest::fit(&x, 4, &y, 2, &params));
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool").install(|| RandomForest::fit(&x, 4, &y, 2, &params));
        let (one, two) = (one.expect("trains"), two.expect("trains"));
        assert_eq!(one, two);
        assert_eq!(one.predict_proba(&x).expect("predicts"), two.predict_proba(&x).expect("predicts"));
        let other = RandomForest::fit(&x, 4, &y, 2, &ForestParams { seed: 43, ..params }).expect("trains");
        assert_ne!(one, other);
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(matches!(RandomForest::fit(&[1.0, f32::NAN], 2, &[0], 2, &ForestParams::default()), Err(ForestError::NotFinite { row: 0, feature: 1, .. })));
        assert!(matches!(RandomForest::fit(&[1.0, 2.0], 2, &[3], 2, &ForestParams::default()), Err(ForestError::Label { .. })));
        assert!(matches!(RandomForest::fit(&[1.0, 2.0, 3.0], 2, &[0], 2, &ForestParams::default()), Err(ForestError::Shape { .. })));
        assert_eq!(RandomForest::fit(&[], 2, &[], 2, &ForestParams::default()), Err(ForestError::NoRows));
        assert_eq!(RandomForest::fit(&[1.0, 2.0], 2, &[0], 2, &ForestParams { n_trees: 0, ..ForestParams::default() }), Err(ForestError::NoTrees));
        let rows = MAX_ROWS;
        assert_eq!(RandomForest::fit(&vec![0.0; rows], 1, &vec![0; rows], 2, &ForestParams::default()), Err(ForestError::TooManyRows { rows }));
    }

    #[test]
    fn corrupt_trees_are_rejected_on_load() {
        let (x, y) = blobs(200, 6);
        let forest = RandomForest::fit(&x, 4, &y, 2, &ForestParams { n_trees: 2, ..ForestParams::default() }).expect("trains");
        let json = serde_json::to_string(&forest).expect("serialises");
        let back: RandomForest = serde_json::from_str(&json).expect("loads");
        assert_eq!(back, forest);
        assert_eq!(back.predict_proba(&x).expect("predicts"), forest.predict_proba(&x).expect("predicts"));
        // A child pointing back at the root would loop forever; a feature past the row
        // would read out of bounds.
        let mut value: serde_json::Value = serde_json::from_str(&json).expect("json");
        value["trees"][0]["children"][0] = serde_json::json!([0, 1]);
        let err = serde_json::from_value::<RandomForest>(value).expect_err("cycle");
        assert!(err.to_string().contains("tree 0 node 0"), "{err}");
        let mut value: serde_json::Value = serde_json::from_str(&json).expect("json");
        value["trees"][1]["feature"][0] = serde_json::json!(4);
        assert!(serde_json::from_value::<RandomForest>(value).is_err());
    }
}
