//! Scenario keys set over a file's values for one run: `spraycell run --set scan.frames=10
//! --set mould.size_m=[1.0,1.0]` runs the experiment the file describes with those keys
//! changed, without a copy of the file, the way a sweep's `[set]` table does for every run.
//!
//! A key is a dotted path into the scenario's TOML ([`KeyPath`]); the value is TOML
//! (`10`, `0.35`, `true`, `[1.0, 1.0]`, `"naive"`), and a value that is not valid TOML is
//! taken as a string, so `--set strategy.kind=naive` needs no quotes; one made only of a
//! number's characters that TOML cannot read (`1e400`, `0.3.1`) is an error with TOML's
//! reason. A key the file sets
//! keeps its type (an integer becomes a float where the file has a float); a key the file
//! leaves to its default is created, and the scenario is then read as any file is, so an
//! unknown key or a value out of range is an error that names the key. The report records
//! the keys set (`overrides` in report.json, and the summary's first line), so a run can be
//! repeated.

use std::fmt;
use std::str::FromStr;

use crate::sweep::{KeyPath, display_value};

/// Why a `--set KEY=VALUE` could not be applied.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum OverrideError {
    /// The text is not `KEY=VALUE` or the key is not a key path.
    #[error("`--set {text}`: {reason} (expected KEY=VALUE, e.g. scan.frames=10)")]
    Syntax {
        /// The argument as given.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The key cannot take the value in this scenario.
    #[error("`--set {key}`: {reason}")]
    Key {
        /// The key path.
        key: String,
        /// Why (the type differs from the file's, or a value on the way is not a table).
        reason: String,
    },
}

/// One key set over the scenario file's value.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    key: KeyPath,
    value: toml::Value,
}

impl Override {
    /// `key` (a dotted path) set to `value`.
    pub fn new(key: &str, value: toml::Value) -> Result<Self, OverrideError> {
        let key = KeyPath::parse(key).map_err(|e| OverrideError::Syntax { text: format!("{key}={}", display_value(&value)), reason: e.to_string() })?;
        Ok(Self { key, value })
    }
}

impl FromStr for Override {
    type Err = OverrideError;

    /// Parses `KEY=VALUE`: the value as TOML, or as a string where it is not valid TOML.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let syntax = |reason: &str| OverrideError::Syntax { text: text.to_owned(), reason: reason.to_owned() };
        let (key, value) = text.split_once('=').ok_or_else(|| syntax("there is no `=`"))?;
        let value = value.trim();
        if value.is_empty() {
            return Err(syntax("the value is empty"));
        }
        let value = match format!("value = {value}").parse::<toml::Table>() {
            Ok(mut table) => table.remove("value").unwrap_or_else(|| toml::Value::String(value.to_owned())),
            // What is made of a number's characters is meant as one (`1e400`, `0.3.1`):
            // TOML's reason, not a bare-word string that fails later for its type. A path
            // such as `../models/a.json` stays a string.
            Err(e) if value.chars().any(|c| c.is_ascii_digit()) && value.chars().all(|c| c.is_ascii_digit() || matches!(c, '+' | '-' | '.' | 'e' | 'E' | '_')) => {
                return Err(syntax(&format!("{value} is not a number TOML reads: {}", e.message().trim())));
            }
            Err(_) => toml::Value::String(value.to_owned()),
        };
        Self::new(key.trim(), value)
    }
}

impl fmt::Display for Override {
    /// `key = value`, the value in TOML.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}", self.key, display_value(&self.value))
    }
}

/// Sets every override in the scenario document `doc`, in order (a later one wins).
pub fn apply(doc: &mut toml::Table, overrides: &[Override]) -> Result<(), OverrideError> {
    for o in overrides {
        o.key
            .insert(doc, o.value.clone())
            .map_err(|reason| OverrideError::Key { key: o.key.to_string(), reason })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Override {
        text.parse().unwrap_or_else(|e| panic!("{text}: {e}"))
    }

    #[test]
    fn values_are_toml_and_bare_words_are_strings() {
        assert_eq!(parse("scan.frames=10").value, toml::Value::Integer(10));
        assert_eq!(parse("scan.overlap = 0.3").value, toml::Value::Float(0.3));
        assert_eq!(parse("classifiers.enabled=false").value, toml::Value::Boolean(false));
        assert_eq!(parse("mould.size_m=[1.0, 1]").value, toml::Value::Array(vec![1.0.into(), 1.into()]));
        assert_eq!(parse("strategy.kind=naive").value, toml::Value::String("naive".into()));
        assert_eq!(parse("strategy.kind=\"naive\"").value, toml::Value::String("naive".into()));
        assert_eq!(parse("classifiers.models.I=../a/models/classifier_I.json").value, toml::Value::String("../a/models/classifier_I.json".into()));
        assert_eq!(parse("scan.frames=10").to_string(), "scan.frames = 10");
    }

    #[test]
    fn malformed_arguments_are_errors_that_quote_them() {
        for text in ["scan.frames", "scan.frames=", "=10", "scan..frames=10", "scan frames=10", "scan.standoff_m=1e400", "scan.overlap=0.3.1"] {
            let err = text.parse::<Override>().expect_err(text);
            assert!(matches!(err, OverrideError::Syntax { .. }), "{text}: {err}");
            assert!(err.to_string().contains("KEY=VALUE"), "{err}");
        }
    }

    #[test]
    fn existing_keys_keep_their_type_and_missing_tables_are_created() {
        let mut doc: toml::Table = "[scan]\nstandoff_m = 0.4\n".parse().expect("toml");
        apply(&mut doc, &[parse("scan.standoff_m=1"), parse("scan.frames=10"), parse("gfs.wet_rejection=true")]).expect("valid");
        assert_eq!(doc["scan"]["standoff_m"], toml::Value::Float(1.0));
        assert_eq!(doc["scan"]["frames"], toml::Value::Integer(10));
        assert_eq!(doc["gfs"]["wet_rejection"], toml::Value::Boolean(true));
        let err = apply(&mut doc, &[parse("scan.standoff_m=near")]).expect_err("a string for a float");
        assert_eq!(
            err.to_string(),
            "`--set scan.standoff_m`: value \"near\" is a string, but the scenario has a float there"
        );
        let err = apply(&mut doc, &[parse("scan.standoff_m.x=1")]).expect_err("through a float");
        assert!(err.to_string().contains("`scan.standoff_m` is a float, not a table"), "{err}");
    }
}
