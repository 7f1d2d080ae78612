//! Layered loading: built-in defaults < `extends` chain < the file <
//! `CRTO_*` environment < `--set`, merged by figment, with figment's
//! errors turned into [`WorkflowError`]s that name the file, the key path
//! and the layer.

use std::fs;
use std::path::{Path, PathBuf};

use figment::error::{Actual, Kind};
use figment::providers::{Format, Toml};
use figment::value::{Dict, Map, Value};
use figment::{Figment, Metadata, Profile, Provider, Source};

use super::error::{Location, WorkflowError};
use super::origin::{Entry, Origin, Origins};
use super::schema::{Workflow, absolute_clean, clean};

/// The environment variable prefix; `__` separates levels
/// (`CRTO_LLM__MODEL` sets `llm.model`).
const ENV_PREFIX: &str = "CRTO_";
const SET_SOURCE: &str = "--set ";
const ENV_SOURCE: &str = "environment variable ";

/// Command-line overrides, applied last.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Overrides {
    /// Raw `key.path=value` strings from `--set`, in order (a later one wins).
    /// The value is TOML (`5`, `0.5`, `"text"`, `[1, 2]`, `{ a = 1 }`); a
    /// value that is not valid TOML, such as `gpt-4o`, is taken as a string.
    pub sets: Vec<String>,
}

/// Loads the workflow at `path` with every layer merged and every path made
/// absolute. Checks the schema only; [`validate`](super::validate) checks
/// values, files and scenes.
pub fn load(path: &Path, overrides: &Overrides) -> Result<Workflow, WorkflowError> {
    // Usage errors (a malformed --set or variable) first, then the files.
    let sets = overrides
        .sets
        .iter()
        .map(|raw| parse_set(raw))
        .collect::<Result<Vec<_>, _>>()?;
    let env = env_layers()?;
    let top = path.display().to_string();
    let chain = read_chain(path)?;
    let mut figment = Figment::new();
    for layer in &chain {
        figment = figment.merge(Toml::file_exact(&layer.abs));
    }
    for layer in env.into_iter().chain(sets) {
        figment = figment.merge(layer);
    }
    let ctx = Context { top, chain };
    let mut workflow: Workflow = figment.extract().map_err(|e| ctx.convert(&figment, e))?;
    workflow.origins = ctx.origins(&figment, &workflow);
    resolve_paths(&figment, &mut workflow);
    Ok(workflow)
}

/// Makes every path absolute: a relative path set by a file is relative to
/// that file's directory; one from the environment or `--set`, to the
/// current directory.
fn resolve_paths(figment: &Figment, workflow: &mut Workflow) {
    for (key, path) in workflow.paths_mut() {
        let file = figment
            .find_metadata(key)
            .and_then(|m| m.source.as_ref())
            .and_then(Source::file_path);
        let joined = match file.and_then(Path::parent) {
            Some(dir) => dir.join(&*path),
            None => path.clone(),
        };
        *path = absolute_clean(&joined);
    }
}

/// One file of the `extends` chain.
struct FileLayer {
    /// Absolute and cleaned; what figment reads and reports.
    abs: PathBuf,
    /// As the user named it, or the extending file's directory joined with
    /// the `extends` value.
    display: String,
}

/// The files of the `extends` chain, base first.
fn read_chain(path: &Path) -> Result<Vec<FileLayer>, WorkflowError> {
    let mut chain: Vec<FileLayer> = Vec::new();
    let mut seen: Vec<PathBuf> = Vec::new();
    let mut abs = absolute_clean(path);
    let mut display = path.display().to_string();
    // The `extends` key that named the current file, with the value as written.
    let mut named_by: Option<(Location, String)> = None;
    loop {
        let text = match fs::read_to_string(&abs) {
            Ok(text) => text,
            Err(source) => {
                return Err(match named_by {
                    Some((at, written)) if source.kind() == std::io::ErrorKind::NotFound => {
                        WorkflowError::MissingFile {
                            at,
                            written,
                            resolved: abs,
                        }
                    }
                    _ => WorkflowError::Read {
                        file: display,
                        resolved: abs,
                        source,
                    },
                });
            }
        };
        let canonical = fs::canonicalize(&abs).unwrap_or_else(|_| abs.clone());
        if seen.contains(&canonical) {
            let (at, _) = named_by.expect("the first file cannot repeat: seen was empty");
            let mut names: Vec<String> = chain.iter().map(|l| l.display.clone()).collect();
            names.push(display);
            return Err(WorkflowError::ExtendsCycle { at, chain: names });
        }
        seen.push(canonical);
        let table: toml::Table =
            toml::from_str(&text).map_err(|e| syntax_error(&display, &text, &e))?;
        chain.push(FileLayer {
            abs: abs.clone(),
            display: display.clone(),
        });
        let written = match table.get("extends") {
            None => break,
            Some(toml::Value::String(s)) => s.clone(),
            Some(other) => {
                return Err(WorkflowError::WrongType {
                    at: Location::in_file(&display, "extends"),
                    expected: "a string (the path of another workflow file)".into(),
                    found: describe_toml(other),
                });
            }
        };
        let at = Location::in_file(&display, "extends");
        let parent_display = Path::new(&display).parent().unwrap_or(Path::new(""));
        display = clean_display(&parent_display.join(&written));
        abs = clean(
            &abs.parent()
                .expect("an absolute file path has a parent")
                .join(&written),
        );
        named_by = Some((at, written));
    }
    chain.reverse();
    Ok(chain)
}

/// A relative display path cleaned without making it absolute.
fn clean_display(path: &Path) -> String {
    clean(path).display().to_string()
}

fn syntax_error(file: &str, text: &str, e: &toml::de::Error) -> WorkflowError {
    let offset = e.span().map_or(0, |s| s.start).min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    let message = e
        .message()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    WorkflowError::Syntax {
        file: file.to_string(),
        line,
        column,
        message,
    }
}

/// One value from the environment or a `--set`, as a figment provider whose
/// metadata names it, so errors and origins can say where a value came from.
struct ValueLayer {
    key: Vec<String>,
    value: Value,
    source: String,
}

impl Provider for ValueLayer {
    fn metadata(&self) -> Metadata {
        Metadata::from(self.source.clone(), Source::Custom(self.source.clone()))
    }

    fn data(&self) -> Result<Map<Profile, Dict>, figment::Error> {
        let mut value = self.value.clone();
        for segment in self.key.iter().skip(1).rev() {
            let mut dict = Dict::new();
            dict.insert(segment.clone(), value);
            value = Value::from(dict);
        }
        let mut top = Dict::new();
        top.insert(self.key[0].clone(), value);
        let mut map = Map::new();
        map.insert(Profile::Default, top);
        Ok(map)
    }
}

/// Parses one `--set key.path=value`.
fn parse_set(raw: &str) -> Result<ValueLayer, WorkflowError> {
    let malformed = |problem: &str| WorkflowError::MalformedSet {
        raw: raw.to_string(),
        problem: problem.to_string(),
    };
    let (key, value) = raw
        .split_once('=')
        .ok_or_else(|| malformed("no `=` between key and value"))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(malformed("the key is empty"));
    }
    let segments = key_segments(key.split('.')).map_err(|p| malformed(&p))?;
    if segments == ["extends"] {
        return Err(malformed("extends can only be set in a workflow file"));
    }
    Ok(ValueLayer {
        key: segments,
        value: parse_value(value.trim()),
        source: format!("{SET_SOURCE}{raw}"),
    })
}

/// The `CRTO_*` variables, sorted by name.
fn env_layers() -> Result<Vec<ValueLayer>, WorkflowError> {
    let mut vars: Vec<(String, String)> = std::env::vars_os()
        .filter_map(|(k, v)| Some((k.into_string().ok()?, v.into_string().ok()?)))
        .filter(|(k, _)| k.starts_with(ENV_PREFIX))
        .collect();
    vars.sort();
    vars.into_iter()
        .map(|(name, value)| {
            let rest = name[ENV_PREFIX.len()..].to_ascii_lowercase();
            let malformed = |problem: String| WorkflowError::MalformedEnv {
                name: name.clone(),
                problem,
            };
            let segments = key_segments(rest.split("__")).map_err(malformed)?;
            if segments == ["extends"] {
                return Err(malformed(
                    "extends can only be set in a workflow file".into(),
                ));
            }
            Ok(ValueLayer {
                key: segments,
                value: parse_value(value.trim()),
                source: format!("{ENV_SOURCE}{name}"),
            })
        })
        .collect()
}

fn key_segments<'a>(parts: impl Iterator<Item = &'a str>) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    for part in parts {
        if part.is_empty() {
            return Err("a part of the key path is empty".into());
        }
        if let Some(c) = part
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
        {
            return Err(format!(
                "the key contains {c:?}; keys are letters, digits, `_` and `-`"
            ));
        }
        out.push(part.to_string());
    }
    Ok(out)
}

/// A TOML value, or the text itself as a string when it is not one.
fn parse_value(text: &str) -> Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut table) if table.len() == 1 => to_figment(
            table
                .remove("v")
                .expect("a one-entry table parsed from `v = ...` has `v`"),
        ),
        _ => Value::from(text.to_string()),
    }
}

fn to_figment(value: toml::Value) -> Value {
    match value {
        toml::Value::String(s) => Value::from(s),
        toml::Value::Integer(i) => Value::from(i),
        toml::Value::Float(f) => Value::from(f),
        toml::Value::Boolean(b) => Value::from(b),
        toml::Value::Datetime(d) => Value::from(d.to_string()),
        toml::Value::Array(a) => Value::from(a.into_iter().map(to_figment).collect::<Vec<_>>()),
        toml::Value::Table(t) => {
            let dict: Dict = t.into_iter().map(|(k, v)| (k, to_figment(v))).collect();
            Value::from(dict)
        }
    }
}

/// What is needed to turn figment's view into the user's.
struct Context {
    top: String,
    chain: Vec<FileLayer>,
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
    fn convert(&self, figment: &Figment, error: figment::Error) -> WorkflowError {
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
    fn origins(&self, figment: &Figment, workflow: &Workflow) -> Origins {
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
            "one of: button-press, drawer-close, window-close, custom",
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

/// The allowed values of every enum-valued key.
pub(crate) fn enum_values(key: &str) -> Option<&'static [&'static str]> {
    Some(match key {
        "method" => &["crto", "lgc", "lcct"],
        "task.kind" => &["button-press", "drawer-close", "window-close", "custom"],
        "task.goal_axis" => &["x", "y", "z", "all"],
        "llm.provider" => &["openai", "scripted", "replay", "feedback"],
        "llm.constrain" => &["grammar", "json_schema", "none"],
        "cost.ramp" => &["constant", "linear", "quadratic", "final_only"],
        "cost.curvature" => &["exact", "non_negative"],
        "lqr.init" => &["pd", "lqr"],
        "lqr.prior" => &["none", "gmm"],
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

fn describe_toml(value: &toml::Value) -> String {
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
    fn set_values_are_toml_else_strings() {
        assert_eq!(parse_value("5"), Value::from(5i64));
        assert_eq!(parse_value("0.5"), Value::from(0.5));
        assert_eq!(parse_value("\"a b\""), Value::from("a b".to_string()));
        assert_eq!(parse_value("gpt-4o"), Value::from("gpt-4o".to_string()));
        assert_eq!(parse_value("last:3"), Value::from("last:3".to_string()));
        // Text that would smuggle in a second key stays one string.
        assert_eq!(parse_value("1\nx = 2"), Value::from("1\nx = 2".to_string()));
    }

    #[test]
    fn set_keys_split_on_dots() {
        let layer = parse_set("llm.model=gpt-4o").unwrap();
        assert_eq!(layer.key, ["llm", "model"]);
        assert_eq!(layer.source, "--set llm.model=gpt-4o");
        let layer = parse_set("name = x=y").unwrap();
        assert_eq!(layer.key, ["name"]);
        assert_eq!(layer.value, Value::from("x=y".to_string()));
    }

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
