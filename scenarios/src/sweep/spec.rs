//! The sweep file (TOML): which base scenario, which axes over which of its keys, which seeds
//! and which report metrics.
//!
//! ```toml
//! name = "speed_standoff"                       # optional; default: the file's stem
//! base = "../thickness_convergence_irregular.toml"  # relative to this file
//! seeds = { count = 5, start = 1 }              # or a list: seeds = [1, 2, 3, 4, 5]
//! metrics = ["thickness.I.iterations", "/thickness/I/material_used_over_design"]
//! plots = ["thickness.I.iterations"]            # optional; default: every metric
//!
//! [set]                                         # the same value in every run, created
//! scan.frames = 10                              # where the base leaves it to its default
//! material.gfrc.rebound_normal = 0.1
//! scan.overlap = 0.2
//!
//! [grid]                                        # the Cartesian product of these axes
//! process.spray.speed_m_per_s = [0.2, 0.3, 0.4] # a list of values
//! "process.spray.standoff_m" = { linspace = [0.3, 0.5], steps = 3 }  # quoted keys work too
//!
//! [random]                                      # `samples` draws, crossed with the grid
//! samples = 8
//! seed = 42
//! [random.axes]
//! material.gfrc.rebound_normal = { uniform = [0.05, 0.2] }  # a key `[set]` gave the base
//! process.spray.line_spacing_m = { log_uniform = [0.05, 0.1] }
//! scan.overlap = { choice = [0.1, 0.2, 0.3] }  # also { integers = [a, b] }, inclusive
//! ```
//!
//! Keys inside `[set]`, `[grid]` and `[random.axes]` are the base scenario's key paths, written as
//! TOML dotted keys (or quoted, or as nested tables): `process.spray.speed_m_per_s = [...]`
//! and `[grid.process.spray] speed_m_per_s = [...]` are the same axis. A table is an axis
//! specification when it has one of the keywords `linspace`, `logspace` (grid) or
//! `uniform`, `log_uniform`, `integers`, `choice` (random); any other table is a level of
//! key path. `[set]` keys may be absent from the base (they are created); axis keys must be
//! in the base or in `[set]`.

use std::path::{Path, PathBuf};

use super::files::read_toml;
use super::{KeyPath, Metric, SweepError};

/// A parsed sweep file. Key paths are checked against the base scenario only when the sweep
/// is expanded ([`super::expand`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSpec {
    /// The sweep file.
    pub path: PathBuf,
    /// The sweep's name (for titles and logs).
    pub name: String,
    /// The base scenario file, resolved relative to the sweep file.
    pub base: PathBuf,
    /// The seeds every parameter combination runs with.
    pub seeds: Vec<u64>,
    /// The metrics read from every report.
    pub metrics: Vec<Metric>,
    /// The metrics plotted against each axis (a subset of `metrics`).
    pub plots: Vec<Metric>,
    /// The grid axes, in key order; their Cartesian product is taken.
    pub grid: Vec<GridAxis>,
    /// The randomly sampled axes, if any.
    pub random: Option<RandomAxes>,
    /// `[set]`: keys every run sets to the same value, in key order, whether the base
    /// scenario has them or leaves them to their defaults (a reduced copy of the base:
    /// fewer frames, fewer steps). They are applied to the base before the axes, so an axis
    /// may vary a key that only `[set]` gives the base.
    pub set: Vec<(KeyPath, toml::Value)>,
}

/// One grid axis.
#[derive(Clone, Debug, PartialEq)]
pub struct GridAxis {
    /// The base scenario's key.
    pub key: KeyPath,
    /// Its values.
    pub values: GridValues,
}

/// The values of a grid axis.
#[derive(Clone, Debug, PartialEq)]
pub enum GridValues {
    /// Explicit values, of the base scenario's type at the key.
    List(Vec<toml::Value>),
    /// `steps` evenly spaced floats from `start` to `stop`, both included.
    Linspace {
        /// First value.
        start: f64,
        /// Last value.
        stop: f64,
        /// Number of values (at least 1).
        steps: usize,
    },
    /// `steps` geometrically spaced floats from `start` to `stop` (both positive), included.
    Logspace {
        /// First value.
        start: f64,
        /// Last value.
        stop: f64,
        /// Number of values (at least 1).
        steps: usize,
    },
}

/// The randomly sampled axes: `samples` joint draws, each crossed with every grid point.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomAxes {
    /// How many draws.
    pub samples: usize,
    /// The seed of the draws (`ChaCha8Rng`, one stream per draw).
    pub seed: u64,
    /// The axes, in key order.
    pub axes: Vec<RandomAxis>,
}

/// One randomly sampled axis.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomAxis {
    /// The base scenario's key.
    pub key: KeyPath,
    /// Where its values come from.
    pub distribution: Distribution,
}

/// The distribution of a random axis.
#[derive(Clone, Debug, PartialEq)]
pub enum Distribution {
    /// Uniform float in `[low, high)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound (greater than `low`).
        high: f64,
    },
    /// Float whose logarithm is uniform in `[ln low, ln high)`; both bounds positive.
    LogUniform {
        /// Lower bound.
        low: f64,
        /// Upper bound (greater than `low`).
        high: f64,
    },
    /// Uniform integer in `[low, high]`.
    Integers {
        /// Lower bound.
        low: i64,
        /// Upper bound (at least `low`).
        high: i64,
    },
    /// One of the values, each equally likely.
    Choice(Vec<toml::Value>),
}

const TOP_KEYS: [&str; 8] = [
    "name", "base", "seeds", "metrics", "plots", "set", "grid", "random",
];
const GRID_KEYWORDS: [&str; 2] = ["linspace", "logspace"];
const RANDOM_KEYWORDS: [&str; 4] = ["uniform", "log_uniform", "integers", "choice"];

impl SweepSpec {
    /// Reads and validates a sweep file.
    pub fn from_file(path: &Path) -> Result<Self, SweepError> {
        let doc = read_toml(path)?;
        Self::from_table(path, &doc)
    }

    /// Validates a parsed sweep document; `path` names it in errors and anchors `base`.
    pub fn from_table(path: &Path, doc: &toml::Table) -> Result<Self, SweepError> {
        let err = |message: String| SweepError::spec(path, message);
        if let Some(key) = doc.keys().find(|k| !TOP_KEYS.contains(&k.as_str())) {
            return Err(err(format!(
                "unknown key `{key}` (the keys of a sweep file are: {})",
                TOP_KEYS.join(", ")
            )));
        }
        let name = match doc.get("name") {
            None => path
                .file_stem()
                .map_or_else(|| "sweep".to_owned(), |s| s.to_string_lossy().into_owned()),
            Some(toml::Value::String(s)) if !s.is_empty() => s.clone(),
            Some(other) => {
                return Err(err(format!(
                    "`name` must be a non-empty string, not {other}"
                )));
            }
        };
        let base = match doc.get("base") {
            Some(toml::Value::String(s)) if !s.is_empty() => {
                path.parent().unwrap_or(Path::new("")).join(s)
            }
            Some(other) => {
                return Err(err(format!(
                    "`base` must be the path of the base scenario file, not {other}"
                )));
            }
            None => {
                return Err(err(
                    "missing `base`: the path of the base scenario file".to_owned()
                ));
            }
        };
        let seeds = parse_seeds(doc.get("seeds")).map_err(err)?;
        let metrics = parse_metrics(path, doc.get("metrics"), "metrics")?;
        let plots = match doc.get("plots") {
            None => metrics.clone(),
            Some(value) => {
                let plots = parse_metrics(path, Some(value), "plots")?;
                if let Some(p) = plots.iter().find(|p| !metrics.contains(p)) {
                    return Err(err(format!(
                        "`plots` names `{p}`, which is not in `metrics`"
                    )));
                }
                plots
            }
        };
        let grid = match doc.get("grid") {
            None => Vec::new(),
            Some(toml::Value::Table(table)) => {
                let mut leaves = Vec::new();
                flatten(path, "grid", "", table, &GRID_KEYWORDS, &mut leaves)?;
                leaves.sort_by(|a, b| a.0.cmp(&b.0));
                leaves
                    .into_iter()
                    .map(|(key, value)| parse_grid_axis(path, key, value))
                    .collect::<Result<_, _>>()?
            }
            Some(other) => return Err(err(format!("`grid` must be a table, not {other}"))),
        };
        let random = match doc.get("random") {
            None => None,
            Some(toml::Value::Table(table)) => Some(parse_random(path, table)?),
            Some(other) => return Err(err(format!("`random` must be a table, not {other}"))),
        };
        let set = match doc.get("set") {
            None => Vec::new(),
            Some(toml::Value::Table(table)) => {
                let mut leaves = Vec::new();
                flatten(path, "set", "", table, &[], &mut leaves)?;
                leaves.sort_by(|a, b| a.0.cmp(&b.0));
                leaves
            }
            Some(other) => return Err(err(format!("`set` must be a table, not {other}"))),
        };
        if let Some(random) = &random
            && let Some(axis) = random
                .axes
                .iter()
                .find(|a| grid.iter().any(|g| g.key == a.key))
        {
            return Err(err(format!(
                "axis `{}` is both a grid and a random axis",
                axis.key
            )));
        }
        Ok(Self {
            path: path.to_owned(),
            name,
            base,
            seeds,
            metrics,
            plots,
            grid,
            random,
            set,
        })
    }

    /// Every axis' key, grid axes first, in key order within each.
    pub fn axis_keys(&self) -> Vec<KeyPath> {
        let random = self
            .random
            .iter()
            .flat_map(|r| r.axes.iter().map(|a| a.key.clone()));
        self.grid
            .iter()
            .map(|a| a.key.clone())
            .chain(random)
            .collect()
    }
}

fn parse_seeds(value: Option<&toml::Value>) -> Result<Vec<u64>, String> {
    let seed = |v: &toml::Value| match v {
        toml::Value::Integer(i) if *i >= 0 => Ok(*i as u64),
        other => Err(format!("`seeds`: {other} is not a non-negative integer")),
    };
    let seeds: Vec<u64> = match value {
        None => {
            return Err(
                "missing `seeds`: a list (`seeds = [1, 2, 3]`) or a count (`seeds = { count = 5, start = 1 }`)"
                    .to_owned(),
            );
        }
        Some(toml::Value::Array(items)) => items.iter().map(seed).collect::<Result<_, _>>()?,
        Some(toml::Value::Table(table)) => {
            if let Some(key) = table.keys().find(|k| *k != "count" && *k != "start") {
                return Err(format!(
                    "`seeds`: unknown key `{key}` (use `count` and `start`)"
                ));
            }
            let count = match table.get("count") {
                Some(toml::Value::Integer(n)) if *n >= 1 => *n as u64,
                Some(other) => {
                    return Err(format!(
                        "`seeds.count` must be a positive integer, not {other}"
                    ));
                }
                None => return Err("`seeds` needs `count`".to_owned()),
            };
            let start = table.get("start").map(seed).transpose()?.unwrap_or(0);
            let end = start
                .checked_add(count)
                .ok_or_else(|| format!("`seeds`: start {start} + count {count} overflows"))?;
            (start..end).collect()
        }
        Some(other) => return Err(format!("`seeds` must be a list or a table, not {other}")),
    };
    if seeds.is_empty() {
        return Err("`seeds` is empty: give at least one seed".to_owned());
    }
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!("`seeds` lists seed {} twice", w[0]));
    }
    Ok(seeds)
}

fn parse_metrics(
    path: &Path,
    value: Option<&toml::Value>,
    key: &str,
) -> Result<Vec<Metric>, SweepError> {
    let items = match value {
        None => return Ok(Vec::new()),
        Some(toml::Value::Array(items)) => items,
        Some(other) => {
            return Err(SweepError::spec(
                path,
                format!("`{key}` must be a list of strings, not {other}"),
            ));
        }
    };
    let mut metrics: Vec<Metric> = Vec::new();
    for item in items {
        let toml::Value::String(text) = item else {
            return Err(SweepError::spec(
                path,
                format!("`{key}`: {item} is not a string"),
            ));
        };
        let metric =
            Metric::parse(text).map_err(|e| SweepError::spec(path, format!("`{key}`: {e}")))?;
        if metrics.contains(&metric) {
            return Err(SweepError::spec(
                path,
                format!("`{key}` lists `{text}` twice"),
            ));
        }
        metrics.push(metric);
    }
    Ok(metrics)
}

/// Collects the axis leaves of an axes table: arrays and specification tables (those with a
/// keyword); other tables are levels of the key path.
fn flatten(
    path: &Path,
    section: &str,
    prefix: &str,
    table: &toml::Table,
    keywords: &[&str],
    out: &mut Vec<(KeyPath, toml::Value)>,
) -> Result<(), SweepError> {
    for (key, value) in table {
        let full = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match value {
            toml::Value::Table(inner) if !inner.keys().any(|k| keywords.contains(&k.as_str())) => {
                flatten(path, section, &full, inner, keywords, out)?;
            }
            _ => {
                let key = KeyPath::parse(&full)
                    .map_err(|e| SweepError::spec(path, format!("`{section}`: {e}")))?;
                out.push((key, value.clone()));
            }
        }
    }
    Ok(())
}

fn parse_grid_axis(path: &Path, key: KeyPath, value: toml::Value) -> Result<GridAxis, SweepError> {
    let err = |message: String| SweepError::spec(path, format!("grid axis `{key}`: {message}"));
    let values = match value {
        toml::Value::Array(items) => {
            if items.is_empty() {
                return Err(SweepError::EmptyAxis {
                    path: path.to_owned(),
                    axis: key.to_string(),
                });
            }
            GridValues::List(items)
        }
        toml::Value::Table(table) => {
            check_keys(&table, &["linspace", "logspace", "steps"]).map_err(&err)?;
            let steps = match table.get("steps") {
                Some(toml::Value::Integer(n)) if *n >= 0 => *n as usize,
                Some(other) => {
                    return Err(err(format!(
                        "`steps` must be a positive integer, not {other}"
                    )));
                }
                None => return Err(err("a range needs `steps`".to_owned())),
            };
            if steps == 0 {
                return Err(SweepError::EmptyAxis {
                    path: path.to_owned(),
                    axis: key.to_string(),
                });
            }
            match (table.get("linspace"), table.get("logspace")) {
                (Some(range), None) => {
                    let [start, stop] =
                        pair_f64(range).map_err(|m| err(format!("`linspace` {m}")))?;
                    GridValues::Linspace { start, stop, steps }
                }
                (None, Some(range)) => {
                    let [start, stop] =
                        pair_f64(range).map_err(|m| err(format!("`logspace` {m}")))?;
                    if start <= 0.0 || stop <= 0.0 {
                        return Err(err(format!(
                            "`logspace` bounds must be positive, not [{start}, {stop}]"
                        )));
                    }
                    GridValues::Logspace { start, stop, steps }
                }
                _ => {
                    return Err(err(
                        "give exactly one of `linspace` and `logspace`".to_owned()
                    ));
                }
            }
        }
        other => {
            return Err(err(format!(
                "{other} is a single value: write a list (`[{other}]`) or a range (`{{ linspace = [a, b], steps = n }}`)"
            )));
        }
    };
    Ok(GridAxis { key, values })
}

fn parse_random(path: &Path, table: &toml::Table) -> Result<RandomAxes, SweepError> {
    let err = |message: String| SweepError::spec(path, format!("`random`: {message}"));
    check_keys(table, &["samples", "seed", "axes"]).map_err(&err)?;
    let samples = match table.get("samples") {
        Some(toml::Value::Integer(n)) if *n >= 0 => *n as usize,
        Some(other) => {
            return Err(err(format!(
                "`samples` must be a positive integer, not {other}"
            )));
        }
        None => {
            return Err(err(
                "missing `samples`, the number of random draws".to_owned()
            ));
        }
    };
    let seed = match table.get("seed") {
        Some(toml::Value::Integer(n)) if *n >= 0 => *n as u64,
        Some(other) => {
            return Err(err(format!(
                "`seed` must be a non-negative integer, not {other}"
            )));
        }
        None => {
            return Err(err(
                "missing `seed`, the seed of the random draws".to_owned()
            ));
        }
    };
    let mut leaves = Vec::new();
    match table.get("axes") {
        Some(toml::Value::Table(axes)) => {
            flatten(path, "random.axes", "", axes, &RANDOM_KEYWORDS, &mut leaves)?
        }
        Some(other) => return Err(err(format!("`axes` must be a table, not {other}"))),
        None => return Err(err("missing `[random.axes]`".to_owned())),
    }
    leaves.sort_by(|a, b| a.0.cmp(&b.0));
    if leaves.is_empty() {
        return Err(err("`[random.axes]` has no axes".to_owned()));
    }
    if samples == 0 {
        return Err(SweepError::EmptyAxis {
            path: path.to_owned(),
            axis: leaves[0].0.to_string(),
        });
    }
    let axes = leaves
        .into_iter()
        .map(|(key, value)| {
            let distribution = parse_distribution(path, &key, value)?;
            Ok(RandomAxis { key, distribution })
        })
        .collect::<Result<_, SweepError>>()?;
    Ok(RandomAxes {
        samples,
        seed,
        axes,
    })
}

fn parse_distribution(
    path: &Path,
    key: &KeyPath,
    value: toml::Value,
) -> Result<Distribution, SweepError> {
    let err = |message: String| SweepError::spec(path, format!("random axis `{key}`: {message}"));
    let toml::Value::Table(table) = value else {
        return Err(err(format!(
            "{value} is not a distribution: write {{ uniform = [a, b] }}, {{ log_uniform = [a, b] }}, {{ integers = [a, b] }} or {{ choice = [...] }}"
        )));
    };
    if table.len() != 1 {
        return Err(err(format!(
            "give exactly one of {}",
            RANDOM_KEYWORDS.join(", ")
        )));
    }
    check_keys(&table, &RANDOM_KEYWORDS).map_err(&err)?;
    let (kind, arg) = table
        .iter()
        .next()
        .ok_or_else(|| err("no distribution".to_owned()))?;
    match kind.as_str() {
        "uniform" | "log_uniform" => {
            let [low, high] = pair_f64(arg).map_err(|m| err(format!("`{kind}` {m}")))?;
            if low >= high {
                return Err(err(format!(
                    "`{kind}` needs low < high, not [{low}, {high}]"
                )));
            }
            if kind == "uniform" {
                Ok(Distribution::Uniform { low, high })
            } else if low <= 0.0 {
                Err(err(format!(
                    "`log_uniform` bounds must be positive, not [{low}, {high}]"
                )))
            } else {
                Ok(Distribution::LogUniform { low, high })
            }
        }
        "integers" => match arg {
            toml::Value::Array(items) => match items.as_slice() {
                [toml::Value::Integer(low), toml::Value::Integer(high)] if low <= high => {
                    Ok(Distribution::Integers {
                        low: *low,
                        high: *high,
                    })
                }
                _ => Err(err(format!(
                    "`integers` must be [low, high] with integers low <= high, not {arg}"
                ))),
            },
            _ => Err(err(format!("`integers` must be [low, high], not {arg}"))),
        },
        _ => match arg {
            toml::Value::Array(items) if !items.is_empty() => {
                Ok(Distribution::Choice(items.clone()))
            }
            toml::Value::Array(_) => Err(SweepError::EmptyAxis {
                path: path.to_owned(),
                axis: key.to_string(),
            }),
            _ => Err(err(format!("`choice` must be a list of values, not {arg}"))),
        },
    }
}

fn check_keys(table: &toml::Table, allowed: &[&str]) -> Result<(), String> {
    match table.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(key) => Err(format!(
            "unknown key `{key}` (allowed: {})",
            allowed.join(", ")
        )),
        None => Ok(()),
    }
}

fn pair_f64(value: &toml::Value) -> Result<[f64; 2], String> {
    let number = |v: &toml::Value| match v {
        toml::Value::Float(x) if x.is_finite() => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    if let toml::Value::Array(items) = value
        && let [a, b] = items.as_slice()
        && let (Some(a), Some(b)) = (number(a), number(b))
    {
        return Ok([a, b]);
    }
    Err(format!(
        "must be [a, b] with two finite numbers, not {value}"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SweepSpec, SweepError> {
        let doc: toml::Table = toml::from_str(text).expect("valid toml");
        SweepSpec::from_table(Path::new("sweeps/s.toml"), &doc)
    }

    #[test]
    fn parses_grid_random_seeds_and_metrics() {
        let spec = parse(
            r#"
            base = "../base.toml"
            seeds = { count = 3, start = 1 }
            metrics = ["a.b", "/c/d"]
            plots = ["a.b"]
            [grid]
            process.spray.speed_m_per_s = [0.2, 0.3]
            "process.spray.standoff_m" = { linspace = [0.3, 0.5], steps = 3 }
            [grid.gfs]
            radius_m = { logspace = [0.01, 0.1], steps = 2 }
            [random]
            samples = 4
            seed = 9
            [random.axes]
            sim.rebound = { uniform = [0.1, 0.3] }
            sim.poses = { integers = [2, 5] }
            "#,
        )
        .expect("valid sweep");
        assert_eq!(spec.name, "s");
        assert_eq!(spec.base, Path::new("sweeps/../base.toml"));
        assert_eq!(spec.seeds, vec![1, 2, 3]);
        assert_eq!(spec.metrics.len(), 2);
        assert_eq!(spec.plots, vec![Metric::parse("a.b").expect("valid")]);
        let keys: Vec<String> = spec.axis_keys().iter().map(ToString::to_string).collect();
        assert_eq!(
            keys,
            [
                "gfs.radius_m",
                "process.spray.speed_m_per_s",
                "process.spray.standoff_m",
                "sim.poses",
                "sim.rebound"
            ]
        );
        assert_eq!(
            spec.grid[2].values,
            GridValues::Linspace {
                start: 0.3,
                stop: 0.5,
                steps: 3
            }
        );
        let random = spec.random.expect("random axes");
        assert_eq!(random.samples, 4);
        assert_eq!(
            random.axes[0].distribution,
            Distribution::Integers { low: 2, high: 5 }
        );
    }

    #[test]
    fn set_keys_are_flattened_and_sorted() {
        let spec = parse(
            "base = 'b.toml'\nseeds = [1]\n[set]\nstrategy.steps = ['I']\n[set.scan]\nframes = 10\n[set.scan.camera]\nmultipath = false",
        )
        .expect("valid");
        let keys: Vec<String> = spec.set.iter().map(|(k, _)| k.to_string()).collect();
        assert_eq!(keys, ["scan.camera.multipath", "scan.frames", "strategy.steps"]);
        assert_eq!(spec.set[1].1, toml::Value::Integer(10));
    }

    #[test]
    fn empty_axes_are_errors() {
        let base = "base = \"b.toml\"\nseeds = [1]\n";
        for axes in [
            "[grid]\na.b = []",
            "[grid]\na.b = { linspace = [0, 1], steps = 0 }",
            "[random]\nsamples = 0\nseed = 1\n[random.axes]\na = { uniform = [0, 1] }",
            "[random]\nsamples = 3\nseed = 1\n[random.axes]\na = { choice = [] }",
        ] {
            let err = parse(&format!("{base}{axes}")).expect_err("empty axis");
            assert!(matches!(err, SweepError::EmptyAxis { .. }), "{axes}: {err}");
            assert!(err.to_string().contains("has no values"), "{err}");
        }
    }

    #[test]
    fn malformed_files_name_the_key() {
        let cases = [
            (
                "base = 'b.toml'\nseeds = [1]\nspeed = 3",
                "unknown key `speed`",
            ),
            ("seeds = [1]", "missing `base`"),
            ("base = 'b.toml'", "missing `seeds`"),
            ("base = 'b.toml'\nseeds = [1, 1]", "lists seed 1 twice"),
            (
                "base = 'b.toml'\nseeds = [-1]",
                "not a non-negative integer",
            ),
            (
                "base = 'b.toml'\nseeds = [1]\n[grid]\na = 0.3",
                "is a single value",
            ),
            (
                "base = 'b.toml'\nseeds = [1]\n[grid]\na = { logspace = [0, 1], steps = 2 }",
                "must be positive",
            ),
            (
                "base = 'b.toml'\nseeds = [1]\nmetrics = ['a']\nplots = ['b']",
                "not in `metrics`",
            ),
            (
                "base = 'b.toml'\nseeds = [1]\n[random]\nsamples = 2\nseed = 1\n[random.axes]\na = { uniform = [1, 0] }",
                "needs low < high",
            ),
            (
                "base = 'b.toml'\nseeds = [1]\n[random]\nsamples = 2\nseed = 1\n[random.axes]\na = [1, 2]",
                "is not a distribution",
            ),
            (
                "base = 'b.toml'\nseeds = [1]\n[grid]\na = [1]\n[random]\nsamples = 2\nseed = 1\n[random.axes]\na = { uniform = [0, 1] }",
                "both a grid and a random axis",
            ),
            (
                "base = 'b.toml'\nseeds = [1]\nset = 3",
                "`set` must be a table",
            ),
        ];
        for (text, expected) in cases {
            let err = parse(text).expect_err(text).to_string();
            assert!(err.starts_with("sweeps/s.toml: "), "{err}");
            assert!(err.contains(expected), "{text}: {err}");
        }
    }
}
