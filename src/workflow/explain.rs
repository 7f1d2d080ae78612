//! Figment's and serde's errors in the words of a workflow file: which
//! file, environment variable or `--set` gave the bad value, under which
//! key, what was expected (an enum's own spellings, see [`enum_values`])
//! and how to fix it.

use figment::error::{Actual, Kind};
use figment::{Figment, Metadata, Source};

use super::error::{Location, WorkflowError};
use super::load::{ENV_SOURCE, FileLayer, SET_SOURCE};
use super::origin::{Entry, Origin, Origins};
use super::schema::{Method, TaskKind, Workflow};
use crate::lgc::{AfterReplay, Curvature, InitAround, InitKind, PriorKind, RampKind};
use crate::llm::{self, Constrain, Memory};
use crate::types::{Choice, GoalAxis};

/// What is needed to turn figment's view into the user's.
pub(super) struct Context {
    pub(super) top: String,
    pub(super) chain: Vec<FileLayer>,
}

impl Context {
    fn origin_of(&self, metadata: &Metadata) -> Origin {
        match &metadata.source {
            Some(Source::File(path)) => {
                let display = self
                    .chain
                    .iter()
                    .find(|l| &l.abs == path)
                    .map_or_else(|| path.display().to_string(), |l| l.display.clone());
                Origin::File(display)
            }
            Some(Source::Custom(s)) if s.starts_with(SET_SOURCE) => {
                Origin::Set(s[SET_SOURCE.len()..].to_string())
            }
            Some(Source::Custom(s)) if s.starts_with(ENV_SOURCE) => {
                Origin::Env(s[ENV_SOURCE.len()..].to_string())
            }
            _ => Origin::Default,
        }
    }

    fn location(&self, figment: &Figment, key: &str, fallback: Option<&Metadata>) -> Location {
        let origin = figment
            .find_metadata(key)
            .or(fallback)
            .map_or_else(|| Origin::File(self.top.clone()), |m| self.origin_of(m));
        Location::new(Some(self.top.clone()), key, Some(origin))
    }

    fn missing(&self, key: &str) -> Location {
        Location::in_file(&self.top, key)
    }

    /// The first of figment's errors as a `WorkflowError`.
    pub(super) fn convert(&self, figment: &Figment, error: figment::Error) -> WorkflowError {
        let error = error
            .into_iter()
            .next()
            .expect("a figment error holds at least one error");
        let segments = error.path;
        let path = segments.join(".");
        let join = |leaf: &str| {
            if path.is_empty() {
                leaf.to_string()
            } else {
                format!("{path}.{leaf}")
            }
        };
        let meta = error.metadata.as_ref();
        match error.kind {
            Kind::UnknownField(field, allowed) => {
                // figment's path for an unknown field already ends with it.
                let table_path = match segments.split_last() {
                    Some((last, table)) if *last == field => table.join("."),
                    _ => path.clone(),
                };
                let key = if table_path.is_empty() {
                    field.clone()
                } else {
                    format!("{table_path}.{field}")
                };
                let table = if table_path.is_empty() {
                    "at the top level".to_string()
                } else {
                    format!("in [{table_path}]")
                };
                WorkflowError::UnknownKey {
                    at: self.location(figment, &key, meta),
                    suggestion: closest(&field, allowed),
                    table,
                    allowed: allowed.iter().map(|s| s.to_string()).collect(),
                }
            }
            Kind::MissingField(field) => {
                let key = join(&field);
                let (expected, fix) = required_key(&key);
                WorkflowError::MissingKey {
                    at: self.missing(&key),
                    expected,
                    required_by: None,
                    fix,
                }
            }
            Kind::UnknownVariant(found, allowed) => WorkflowError::UnknownValue {
                at: self.location(figment, &path, meta),
                suggestion: closest(&found, allowed),
                found,
                allowed: allowed.iter().map(|s| s.to_string()).collect(),
            },
            Kind::InvalidType(actual, expected) => WorkflowError::WrongType {
                at: self.location(figment, &path, meta),
                expected: expected_text(&path, &expected),
                found: describe_actual(&actual),
            },
            Kind::InvalidValue(actual, expected) => {
                let negative = matches!(actual, Actual::Signed(v) if v < 0);
                let expected = if negative && is_integer_type(&expected) {
                    "a non-negative integer".to_string()
                } else {
                    expected_text(&path, &expected)
                };
                WorkflowError::InvalidValue {
                    at: self.location(figment, &path, meta),
                    fix: format!("set {path} to {expected}"),
                    expected,
                    found: describe_actual(&actual),
                }
            }
            Kind::InvalidLength(len, expected) => WorkflowError::WrongType {
                at: self.location(figment, &path, meta),
                expected: expected_text(&path, &expected),
                found: format!("an array of length {len}"),
            },
            other => {
                let file = meta.map_or_else(
                    || self.top.clone(),
                    |m| match self.origin_of(m) {
                        Origin::File(f) => f,
                        o => format!("{} ({o})", self.top),
                    },
                );
                let message = if path.is_empty() {
                    other.to_string()
                } else {
                    format!("{path}: {other}")
                };
                WorkflowError::Other { file, message }
            }
        }
    }

    /// The origin of every leaf value of the loaded workflow.
    pub(super) fn origins(&self, figment: &Figment, workflow: &Workflow) -> Origins {
        let mut origins = Origins {
            file: Some(self.top.clone()),
            ..Origins::default()
        };
        let tree = toml::Value::try_from(workflow).expect("a Workflow converts to a TOML value");
        let mut keys = Vec::new();
        leaf_keys(&tree, String::new(), &mut keys);
        for key in keys {
            if let Ok(value) = figment.find_value(&key) {
                let origin = figment
                    .get_metadata(value.tag())
                    .map_or(Origin::Default, |m| self.origin_of(m));
                let written = value.as_str().map(str::to_string);
                origins.entries.insert(key, Entry { origin, written });
            }
        }
        origins
    }
}

fn leaf_keys(value: &toml::Value, prefix: String, out: &mut Vec<String>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaf_keys(v, key, out);
            }
        }
        _ => out.push(prefix),
    }
}

/// The allowed name closest to `found`, if it is close enough to be a typo.
pub(crate) fn closest<S: AsRef<str>>(found: &str, allowed: &[S]) -> Option<String> {
    allowed
        .iter()
        .map(|a| {
            (
                strsim::normalized_damerau_levenshtein(found, a.as_ref()),
                a.as_ref(),
            )
        })
        .filter(|(score, _)| *score >= 0.6)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, a)| a.to_string())
}

/// The keys that have no default: what they hold and how to add them.
fn required_key(key: &str) -> (String, String) {
    let (expected, example) = match key {
        "name" => ("a string naming the workflow", "name = \"my-workflow\""),
        "task" => (
            "a [task] table with kind and scene",
            "[task] with kind = \"button-press\" and scene = \"../scenes/button_press.xml\"",
        ),
        "task.kind" => (
            "one of: button-press, drawer-close, window-close, panda-shelf, custom",
            "kind = \"button-press\"",
        ),
        "task.scene" => (
            "the path of an MJCF scene file",
            "scene = \"../scenes/button_press.xml\"",
        ),
        _ => ("a value", ""),
    };
    (expected.to_string(), add_fix(key, example))
}

/// "add `example` under [table]" for `key`.
pub(crate) fn add_fix(key: &str, example: &str) -> String {
    let example = if example.is_empty() {
        format!("{} = ...", key.rsplit('.').next().unwrap_or(key))
    } else {
        example.to_string()
    };
    match key.rsplit_once('.') {
        Some((table, _)) => format!("add {example} under [{table}]"),
        None if example.starts_with('[') => format!("add a table {example}"),
        None => format!("add {example} at the top of the file"),
    }
}

/// The allowed values of every enum-valued key, as the enum itself spells
/// them ([`Choice`]). `llm.memory` is not a fixed set: see [`Memory::EXPECTED`].
pub(crate) fn enum_values(key: &str) -> Option<Vec<String>> {
    Some(match key {
        "method" => Method::spellings(),
        "task.kind" => TaskKind::spellings(),
        "task.goal_axis" => GoalAxis::spellings(),
        "llm.provider" => llm::Provider::spellings(),
        "llm.constrain" => Constrain::spellings(),
        "llm.numbers" => llm::Numbers::spellings(),
        "cost.ramp" => RampKind::spellings(),
        "cost.curvature" => Curvature::spellings(),
        "lqr.init" => InitKind::spellings(),
        "lqr.prior" => PriorKind::spellings(),
        "lqr.after_replay" => AfterReplay::spellings(),
        "lqr.init_around" => InitAround::spellings(),
        _ => return None,
    })
}

fn is_integer_type(expected: &str) -> bool {
    matches!(
        expected,
        "u8" | "u16"
            | "u32"
            | "u64"
            | "u128"
            | "usize"
            | "i8"
            | "i16"
            | "i32"
            | "i64"
            | "i128"
            | "isize"
    )
}

/// serde's expectation in the words of a workflow file.
fn expected_text(key: &str, expected: &str) -> String {
    if let Some(values) = enum_values(key) {
        return format!("a string (one of: {})", values.join(", "));
    }
    if key == "llm.memory" {
        return Memory::EXPECTED.into();
    }
    if is_integer_type(expected) {
        return "an integer".into();
    }
    match expected {
        "f32" | "f64" => "a number".into(),
        "a string" | "a str" => "a string".into(),
        "a boolean" => "a boolean".into(),
        "a sequence" => "an array".into(),
        e if e.starts_with("struct ") => "a table".into(),
        "path string" => "a path (a string)".into(),
        e => e.to_string(),
    }
}

fn describe_actual(actual: &Actual) -> String {
    match actual {
        Actual::Str(s) => format!("a string {s:?}"),
        Actual::Signed(v) => format!("the integer {v}"),
        Actual::Unsigned(v) => format!("the integer {v}"),
        Actual::Float(v) => format!("the number {v}"),
        Actual::Bool(b) => format!("the boolean {b}"),
        Actual::Char(c) => format!("a string {:?}", c.to_string()),
        Actual::Seq => "an array".into(),
        Actual::Map => "a table".into(),
        other => other.to_string(),
    }
}

pub(super) fn describe_toml(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => format!("a string {s:?}"),
        toml::Value::Integer(i) => format!("the integer {i}"),
        toml::Value::Float(f) => format!("the number {f}"),
        toml::Value::Boolean(b) => format!("the boolean {b}"),
        toml::Value::Datetime(d) => format!("the date {d}"),
        toml::Value::Array(_) => "an array".into(),
        toml::Value::Table(_) => "a table".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_only_suggests_near_names() {
        let allowed = ["iterations", "samples", "kl_step"];
        assert_eq!(
            closest("iteratons", &allowed).as_deref(),
            Some("iterations")
        );
        assert_eq!(closest("sample", &allowed).as_deref(), Some("samples"));
        assert_eq!(closest("banana", &allowed), None);
    }

    #[test]
    fn add_fix_names_the_table() {
        assert_eq!(
            add_fix("task.scene", "scene = \"s.xml\""),
            "add scene = \"s.xml\" under [task]"
        );
        assert_eq!(
            add_fix("name", "name = \"n\""),
            "add name = \"n\" at the top of the file"
        );
        assert_eq!(add_fix("lqr.samples", ""), "add samples = ... under [lqr]");
    }
}
