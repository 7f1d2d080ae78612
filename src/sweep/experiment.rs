//! The experiment file: several workflows and one grid, so that one sweep
//! can span tasks and methods (their scenes and prompts differ, so the
//! task is a workflow of its own, not an override).
//!
//! ```toml
//! name = "fig4"                                  # optional; default: the file stem
//! description = "LGC vs CRTO vs LCCT"            # optional
//! workflows = ["../button-press-lgc.toml"]       # relative to this file
//! [grid]                                         # swept: every key takes each value
//! seed = [1, 2, 3]
//! "lqr.prior_ratio" = [0.0, 0.5]                 # or [grid.lqr] prior_ratio = [...]
//! [set]                                          # fixed overrides of every run
//! "lqr.iterations" = 10
//! ```
//!
//! Strict like the workflow loader: an unknown key, a grid value that is
//! not an array, an empty array or a missing workflow file is an error
//! naming the file and the key. Grid keys are expanded in alphabetical
//! order (TOML tables are read sorted), the workflows in file order.

use std::path::{Component, Path, PathBuf};

use super::grid::{Assignment, Axis};
use crate::error::Error;

const KEYS: [&str; 5] = ["name", "description", "workflows", "grid", "set"];

/// What `crto sweep FILE` sweeps over: an experiment file, or a single
/// workflow file seen as an experiment of one workflow.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub name: String,
    /// The workflow files, relative to the current directory when the
    /// experiment file was named relatively.
    pub workflows: Vec<PathBuf>,
    /// `[grid]`, keys sorted.
    pub grid: Vec<Axis>,
    /// `[set]`, keys sorted.
    pub set: Vec<Assignment>,
}

impl Experiment {
    /// Reads `file`: an experiment file when it has a `workflows` key,
    /// else a workflow file (checked later by the workflow loader).
    pub fn read(file: &Path) -> Result<Experiment, Error> {
        let shown = file.display().to_string();
        let text = std::fs::read_to_string(file).map_err(|source| Error::Io {
            action: "read the sweep file",
            path: file.to_path_buf(),
            source,
        })?;
        let stem = file
            .file_stem()
            .map_or_else(|| "sweep".to_string(), |s| s.to_string_lossy().into_owned());
        let table: toml::Table = match toml::from_str(&text) {
            Ok(t) => t,
            Err(e) => {
                let offset = e.span().map_or(0, |s| s.start).min(text.len());
                let line = text[..offset].matches('\n').count() + 1;
                let message = e.message().lines().next().unwrap_or("").trim().to_string();
                return Err(Error::Usage(format!(
                    "{shown}: invalid TOML at line {line}: {message}; fix the syntax"
                )));
            }
        };
        if !table.contains_key("workflows") {
            return Ok(Experiment {
                name: stem,
                workflows: vec![file.to_path_buf()],
                grid: Vec::new(),
                set: Vec::new(),
            });
        }
        let bad = |key: &str, problem: String| Error::Usage(format!("{shown}: {key}: {problem}"));
        for key in table.keys() {
            if !KEYS.contains(&key.as_str()) {
                let hint = strsim_closest(key, &KEYS)
                    .map(|s| format!(" (did you mean `{s}`?)"))
                    .unwrap_or_default();
                return Err(Error::Usage(format!(
                    "{shown}: unknown key `{key}` in the experiment file{hint}; allowed keys: {}; \
                     rename or remove it (workflow keys go under [grid] or [set])",
                    KEYS.join(", ")
                )));
            }
        }
        let name = match table.get("name") {
            None => stem,
            Some(toml::Value::String(s)) if !s.trim().is_empty() => s.clone(),
            Some(other) => {
                return Err(bad(
                    "name",
                    format!("expected a non-empty string, found {other}; write name = \"fig4\""),
                ));
            }
        };
        if let Some(d) = table.get("description")
            && !d.is_str()
        {
            return Err(bad("description", format!("expected a string, found {d}")));
        }
        let base = file.parent().unwrap_or(Path::new(""));
        let list = match table.get("workflows") {
            Some(toml::Value::Array(a)) if !a.is_empty() => a,
            _ => {
                return Err(bad(
                    "workflows",
                    "expected a non-empty array of workflow files relative to this file, \
                     e.g. workflows = [\"../button-press-lgc.toml\"]"
                        .into(),
                ));
            }
        };
        let mut workflows = Vec::new();
        for (i, entry) in list.iter().enumerate() {
            let key = format!("workflows[{i}]");
            let Some(written) = entry.as_str() else {
                return Err(bad(
                    &key,
                    format!("expected a path (a string), found {entry}"),
                ));
            };
            let path = clean(&base.join(written));
            if !path.is_file() {
                return Err(bad(
                    &key,
                    format!(
                        "no workflow file \"{written}\" (resolved to {}); paths are relative to the experiment file",
                        path.display()
                    ),
                ));
            }
            workflows.push(path);
        }
        let mut grid = Vec::new();
        if let Some(value) = table.get("grid") {
            let t = value.as_table().ok_or_else(|| {
                bad(
                    "grid",
                    "expected a table: [grid] with key = [values]".into(),
                )
            })?;
            for (key, value) in crate::workflow::leaves(t) {
                let values = match value {
                    toml::Value::Array(a) if !a.is_empty() => {
                        a.iter().map(ToString::to_string).collect()
                    }
                    toml::Value::Array(_) => {
                        return Err(bad(
                            &format!("grid.{key}"),
                            "the array of values is empty; give at least one value".into(),
                        ));
                    }
                    other => {
                        return Err(bad(
                            &format!("grid.{key}"),
                            format!(
                                "expected an array of the values to sweep ({key} = [{other}, ...]), \
                                 found {other}; a fixed value goes under [set]"
                            ),
                        ));
                    }
                };
                grid.push(Axis { key, values });
            }
        }
        let mut set = Vec::new();
        if let Some(value) = table.get("set") {
            let t = value
                .as_table()
                .ok_or_else(|| bad("set", "expected a table: [set] with key = value".into()))?;
            for (key, value) in crate::workflow::leaves(t) {
                if grid.iter().any(|a| a.key == key) {
                    return Err(bad(
                        &format!("set.{key}"),
                        "the key is also under [grid]; keep it in one of the two".into(),
                    ));
                }
                set.push(Assignment {
                    key,
                    value: value.to_string(),
                });
            }
        }
        Ok(Experiment {
            name,
            workflows,
            grid,
            set,
        })
    }
}

fn strsim_closest(found: &str, allowed: &[&str]) -> Option<String> {
    allowed
        .iter()
        .map(|a| (strsim::normalized_damerau_levenshtein(found, a), a))
        .filter(|(score, _)| *score >= 0.6)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, a)| a.to_string())
}

/// `a/b/../c` as `a/c`, without touching the file system.
pub fn clean(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                let popped =
                    matches!(out.components().next_back(), Some(Component::Normal(_))) && out.pop();
                if !popped {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clean_folds_parent_components() {
        assert_eq!(
            clean(Path::new("workflows/experiments/../button-press-lgc.toml")),
            Path::new("workflows/button-press-lgc.toml")
        );
        assert_eq!(clean(Path::new("../a/./b")), Path::new("../a/b"));
        assert_eq!(clean(Path::new("/x/y/../z")), Path::new("/x/z"));
    }
}
