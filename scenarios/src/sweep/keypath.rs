//! Key paths into a scenario's TOML document: `process.spray.speed_m_per_s` names the key
//! `speed_m_per_s` of the table `[process.spray]`; a numeric segment indexes an array
//! (`cameras.0.exposure_us` is the first `[[cameras]]` entry). Keys that contain a dot cannot
//! be named.
//!
//! A sweep resolves every axis' key path in the base scenario when it is planned, so a typo
//! is an error before anything runs, and checks every axis value against the type of the
//! base scenario's value there: an integer is accepted where the base has a float (and
//! becomes that float); otherwise the types must match.

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::SweepError;

/// A dotted key path into a TOML document.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct KeyPath {
    text: String,
}

impl KeyPath {
    /// Parses `a.b.c`; empty paths and empty segments are errors.
    pub fn parse(text: &str) -> Result<Self, SweepError> {
        let error = |reason: &str| SweepError::KeyPathSyntax {
            path: text.to_owned(),
            reason: reason.to_owned(),
        };
        if text.is_empty() {
            return Err(error("the path is empty"));
        }
        if text.split('.').any(str::is_empty) {
            return Err(error("a segment is empty"));
        }
        if text.chars().any(char::is_whitespace) {
            return Err(error("a key path has no whitespace"));
        }
        Ok(Self {
            text: text.to_owned(),
        })
    }

    /// The path as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The segments, in order.
    pub fn segments(&self) -> impl Iterator<Item = &str> {
        self.text.split('.')
    }

    /// The value at this path in `doc`; `scenario` names the document in errors.
    pub fn resolve<'a>(
        &self,
        doc: &'a toml::Table,
        scenario: &Path,
    ) -> Result<&'a toml::Value, SweepError> {
        let mut segments = self.segments();
        let first = segments.next().unwrap_or_default();
        let mut current = doc
            .get(first)
            .ok_or_else(|| self.unknown(scenario, first, "<root>", &table_keys(doc)))?;
        let mut parent_len = first.len();
        for segment in segments {
            let parent = &self.text[..parent_len];
            current = match current {
                toml::Value::Table(table) => table
                    .get(segment)
                    .ok_or_else(|| self.unknown(scenario, segment, parent, &table_keys(table)))?,
                toml::Value::Array(array) => segment
                    .parse::<usize>()
                    .ok()
                    .and_then(|index| array.get(index))
                    .ok_or_else(|| {
                        let available = match array.len() {
                            0 => "an empty array".to_owned(),
                            n => format!("array indices 0..={}", n - 1),
                        };
                        self.unknown(scenario, segment, parent, &available)
                    })?,
                other => {
                    let available = format!("{} value, not a table", type_name(other));
                    return Err(self.unknown(scenario, segment, parent, &available));
                }
            };
            parent_len += 1 + segment.len();
        }
        Ok(current)
    }

    /// Replaces the value at this path in `doc`; the path must exist there.
    pub fn set(
        &self,
        doc: &mut toml::Table,
        value: toml::Value,
        scenario: &Path,
    ) -> Result<(), SweepError> {
        // Resolving first gives the precise error if the path does not exist.
        self.resolve(doc, scenario)?;
        let mut segments = self.segments();
        let mut target = doc.get_mut(segments.next().unwrap_or_default());
        for segment in segments {
            target = target.and_then(|value| child_mut(value, segment));
        }
        let target = target.ok_or_else(|| self.unknown(scenario, self.as_str(), "<root>", ""))?;
        *target = value;
        Ok(())
    }

    /// Sets the value at this path in `doc`, creating the tables on the way that `doc`
    /// lacks (a sweep's `[set]` keys: the base scenario may leave them to their defaults).
    /// Where `doc` has a value there already, `value` must have its type (an integer
    /// becomes a float where `doc` has a float). The path cannot pass through a value that
    /// is not a table, nor into an array element that `doc` lacks. The error is the reason
    /// in words; the caller names the key and the file.
    pub fn insert(&self, doc: &mut toml::Table, value: toml::Value) -> Result<(), String> {
        if let toml::Value::Float(x) = value
            && !x.is_finite()
        {
            return Err(format!("{} is not a finite value", display_value(&value)));
        }
        if let Ok(existing) = self.resolve(doc, Path::new("")) {
            let value = same_type(existing, value).map_err(|value| {
                format!(
                    "value {} is {}, but the scenario has {} there",
                    display_value(&value),
                    type_name(&value),
                    type_name(existing)
                )
            })?;
            return self.set(doc, value, Path::new("")).map_err(|e| e.to_string());
        }
        let segments: Vec<&str> = self.segments().collect();
        let (last, parents) = segments.split_last().expect("a parsed key path has a segment");
        let mut table = doc;
        // The path is new somewhere: walk the tables, creating the missing ones (an array
        // on the way would need an element the base lacks).
        for (depth, segment) in parents.iter().enumerate() {
            let entry = table
                .entry((*segment).to_owned())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = match entry {
                toml::Value::Table(inner) => inner,
                other => {
                    return Err(format!("`{}` is {}, not a table", segments[..=depth].join("."), type_name(other)));
                }
            };
        }
        table.insert((*last).to_owned(), value);
        Ok(())
    }

    fn unknown(&self, scenario: &Path, missing: &str, parent: &str, available: &str) -> SweepError {
        SweepError::UnknownKey {
            scenario: scenario.to_owned(),
            path: self.text.clone(),
            missing: missing.to_owned(),
            parent: parent.to_owned(),
            available: available.to_owned(),
        }
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

impl TryFrom<String> for KeyPath {
    type Error = SweepError;

    fn try_from(text: String) -> Result<Self, Self::Error> {
        Self::parse(&text)
    }
}

impl From<KeyPath> for String {
    fn from(path: KeyPath) -> Self {
        path.text
    }
}

/// Checks `value` against the base scenario's value `base` at `path` and returns it in the
/// base's type: an integer where the base has a float becomes that float; non-finite floats
/// are refused (they have no JSON form for the report and the hash).
pub fn conform(
    path: &KeyPath,
    base: &toml::Value,
    value: toml::Value,
    scenario: &Path,
) -> Result<toml::Value, SweepError> {
    let wrong = |value: &toml::Value, expected: String| SweepError::WrongType {
        scenario: scenario.to_owned(),
        path: path.to_string(),
        value: display_value(value),
        found: type_name(value).to_owned(),
        expected,
    };
    if let toml::Value::Float(x) = value
        && !x.is_finite()
    {
        return Err(SweepError::NotFinite { path: path.to_string(), value: display_value(&value) });
    }
    same_type(base, value).map_err(|value| wrong(&value, type_name(base).to_owned()))
}

/// `value` in the type of `existing`: an integer becomes a float where `existing` is one;
/// otherwise the types must match, and a mismatched `value` is handed back.
fn same_type(existing: &toml::Value, value: toml::Value) -> Result<toml::Value, toml::Value> {
    match (existing, value) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => Ok(toml::Value::Float(i as f64)),
        (existing, value) if std::mem::discriminant(existing) == std::mem::discriminant(&value) => Ok(value),
        (_, value) => Err(value),
    }
}

/// The TOML type of `value` in words, with its article: `a float`, `an array`.
pub fn type_name(value: &toml::Value) -> &'static str {
    match value {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a datetime",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// A value as it would be written in TOML (inline form), for messages.
pub fn display_value(value: &toml::Value) -> String {
    value.to_string()
}

fn child_mut<'a>(value: &'a mut toml::Value, segment: &str) -> Option<&'a mut toml::Value> {
    match value {
        toml::Value::Table(table) => table.get_mut(segment),
        toml::Value::Array(array) => segment.parse::<usize>().ok().and_then(|i| array.get_mut(i)),
        _ => None,
    }
}

fn table_keys(table: &toml::Table) -> String {
    if table.is_empty() {
        return "no keys".to_owned();
    }
    table
        .keys()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> toml::Table {
        toml::from_str(
            r#"
            seed = 3
            [process.spray]
            speed_m_per_s = 0.3
            standoff_m = 0.4
            [[cameras]]
            exposure_us = 250
            "#,
        )
        .expect("valid toml")
    }

    #[test]
    fn resolves_tables_and_array_indices() {
        let doc = doc();
        let path = KeyPath::parse("process.spray.standoff_m").expect("valid");
        assert_eq!(
            path.resolve(&doc, Path::new("base.toml")).expect("exists"),
            &toml::Value::Float(0.4)
        );
        let path = KeyPath::parse("cameras.0.exposure_us").expect("valid");
        assert_eq!(
            path.resolve(&doc, Path::new("base.toml")).expect("exists"),
            &toml::Value::Integer(250)
        );
    }

    #[test]
    fn unknown_key_names_the_missing_segment_and_what_exists() {
        let doc = doc();
        let path = KeyPath::parse("process.spray.sped_m_per_s").expect("valid");
        let err = path
            .resolve(&doc, Path::new("base.toml"))
            .expect_err("unknown");
        let msg = err.to_string();
        assert!(
            msg.contains("no key `sped_m_per_s` in `process.spray`"),
            "{msg}"
        );
        assert!(msg.contains("speed_m_per_s, standoff_m"), "{msg}");
        let path = KeyPath::parse("cameras.1.exposure_us").expect("valid");
        let msg = path
            .resolve(&doc, Path::new("base.toml"))
            .expect_err("out of range")
            .to_string();
        assert!(msg.contains("array indices 0..=0"), "{msg}");
        let path = KeyPath::parse("seed.x").expect("valid");
        let msg = path
            .resolve(&doc, Path::new("base.toml"))
            .expect_err("scalar")
            .to_string();
        assert!(msg.contains("an integer value, not a table"), "{msg}");
    }

    #[test]
    fn set_replaces_nested_and_indexed_values() {
        let mut doc = doc();
        let scenario = Path::new("base.toml");
        KeyPath::parse("process.spray.speed_m_per_s")
            .expect("valid")
            .set(&mut doc, toml::Value::Float(0.5), scenario)
            .expect("set");
        KeyPath::parse("cameras.0.exposure_us")
            .expect("valid")
            .set(&mut doc, toml::Value::Integer(62), scenario)
            .expect("set");
        KeyPath::parse("seed")
            .expect("valid")
            .set(&mut doc, toml::Value::Integer(9), scenario)
            .expect("set");
        let expected: toml::Table = toml::from_str(
            r#"
            seed = 9
            [process.spray]
            speed_m_per_s = 0.5
            standoff_m = 0.4
            [[cameras]]
            exposure_us = 62
            "#,
        )
        .expect("valid toml");
        assert_eq!(doc, expected);
    }

    #[test]
    fn syntax_errors() {
        for bad in ["", "a..b", ".a", "a.", "a b"] {
            assert!(KeyPath::parse(bad).is_err(), "{bad:?} should not parse");
        }
    }

    #[test]
    fn conform_promotes_integers_to_floats_and_refuses_other_types() {
        let path = KeyPath::parse("x").expect("valid");
        let scenario = Path::new("base.toml");
        let float = toml::Value::Float(0.1);
        assert_eq!(
            conform(&path, &float, toml::Value::Integer(2), scenario).expect("promoted"),
            toml::Value::Float(2.0)
        );
        let err = conform(
            &path,
            &toml::Value::Integer(1),
            toml::Value::Float(0.5),
            scenario,
        )
        .expect_err("float for integer");
        assert!(
            err.to_string()
                .contains("value 0.5 is a float, but the base scenario base.toml has an integer"),
            "{err}"
        );
        assert!(conform(&path, &float, toml::Value::String("fast".into()), scenario).is_err());
        let err = conform(&path, &float, toml::Value::Float(f64::NAN), scenario).expect_err("NaN");
        assert!(err.to_string().contains("value nan is not finite"), "{err}");
    }

    #[test]
    fn insert_creates_missing_tables_and_keeps_the_types_of_existing_keys() {
        let mut doc = doc();
        let frames = KeyPath::parse("scan.frames").expect("valid");
        frames.insert(&mut doc, toml::Value::Integer(10)).expect("a new table");
        assert_eq!(frames.resolve(&doc, Path::new("b")).expect("set"), &toml::Value::Integer(10));
        let steps = KeyPath::parse("strategy.steps").expect("valid");
        let value = toml::Value::Array(vec!["I".into()]);
        steps.insert(&mut doc, value.clone()).expect("an array value");
        assert_eq!(steps.resolve(&doc, Path::new("b")).expect("set"), &value);
        // An existing key keeps its type: an integer for a float becomes the float.
        let standoff = KeyPath::parse("process.spray.standoff_m").expect("valid");
        standoff.insert(&mut doc, toml::Value::Integer(1)).expect("promoted");
        assert_eq!(standoff.resolve(&doc, Path::new("b")).expect("set"), &toml::Value::Float(1.0));
        let new_key = KeyPath::parse("process.spray.passes").expect("valid");
        new_key.insert(&mut doc, toml::Value::Integer(3)).expect("a new key in an existing table");
        assert_eq!(doc["process"]["spray"]["speed_m_per_s"], toml::Value::Float(0.3), "its neighbours stay");
        let existing_element = KeyPath::parse("cameras.0.exposure_us").expect("valid");
        existing_element.insert(&mut doc, toml::Value::Integer(100)).expect("an existing array element");
        assert_eq!(doc["cameras"][0]["exposure_us"], toml::Value::Integer(100));
    }

    #[test]
    fn insert_refuses_wrong_types_scalars_on_the_way_new_array_elements_and_non_finite_values() {
        let mut doc = doc();
        let cases = [
            ("process.spray.standoff_m", toml::Value::String("far".into()), "value \"far\" is a string, but the scenario has a float there"),
            ("seed.x", toml::Value::Integer(1), "`seed` is an integer, not a table"),
            ("cameras.1.exposure_us", toml::Value::Integer(1), "`cameras` is an array, not a table"),
            ("scan.standoff_m", toml::Value::Float(f64::INFINITY), "inf is not a finite value"),
        ];
        for (key, value, expected) in cases {
            let err = KeyPath::parse(key).expect("valid").insert(&mut doc, value).expect_err(key);
            assert!(err.contains(expected), "{key}: {err}");
        }
    }
}
