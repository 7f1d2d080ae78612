//! `WorkflowError`: every way a workflow can be wrong, each rendered as one
//! paragraph: where (file and key path, and the layer when it was not a
//! file), what is wrong, what was expected and found, and what to do.

use std::fmt;
use std::path::PathBuf;

use super::origin::{Origin, Origins};

/// Where a problem is: a key path and the layer that set it. (Boxed so a
/// `Result<_, WorkflowError>` stays small.)
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location(Box<Place>);

#[derive(Debug, Clone, PartialEq, Eq)]
struct Place {
    file: Option<String>,
    key: String,
    origin: Option<Origin>,
}

impl Location {
    /// `key` in `file` (the loaded workflow), set by `origin` (`None`: unknown).
    pub fn new(file: Option<String>, key: &str, origin: Option<Origin>) -> Location {
        Location(Box::new(Place {
            file,
            key: key.to_string(),
            origin,
        }))
    }

    /// `key` as set in `file`.
    pub fn in_file(file: &str, key: &str) -> Location {
        Location::new(
            Some(file.to_string()),
            key,
            Some(Origin::File(file.to_string())),
        )
    }

    /// The workflow file that was loaded, as the user named it.
    pub fn file(&self) -> Option<&str> {
        self.0.file.as_deref()
    }

    /// The dotted key path, e.g. `lqr.iterations`.
    pub fn key(&self) -> &str {
        &self.0.key
    }

    /// The layer that set the value, when known.
    pub fn origin(&self) -> Option<&Origin> {
        self.0.origin.as_ref()
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let key = self.key();
        match (self.origin(), self.file()) {
            (Some(Origin::File(file)), _) => write!(f, "{file}: {key}"),
            (origin, file) => {
                if let Some(file) = file {
                    write!(f, "{file}: ")?;
                }
                f.write_str(key)?;
                match origin {
                    Some(Origin::Default) => f.write_str(" (built-in default)"),
                    Some(o) => write!(f, " (from {o})"),
                    None => Ok(()),
                }
            }
        }
    }
}

impl Origins {
    /// The location of `key`'s value.
    pub fn at(&self, key: &str) -> Location {
        Location::new(self.file.clone(), key, self.origin(key).cloned())
    }

    /// The location for a key that no layer set but one must: the loaded file.
    pub fn at_missing(&self, key: &str) -> Location {
        Location::new(self.file.clone(), key, self.file.clone().map(Origin::File))
    }
}

/// A workflow that cannot be loaded or does not validate. All are
/// configuration or usage errors: [`WorkflowError::exit_code`] is 2.
#[derive(Debug, thiserror::Error)]
pub enum WorkflowError {
    /// More than one part of the workflow is wrong: each, one a line.
    #[error("{} problems:\n{}", .0.len(), .0.iter().map(|e| format!("  - {e}")).collect::<Vec<_>>().join("\n"))]
    Several(Vec<WorkflowError>),
    #[error("{file}: cannot read the workflow file {resolved}: {source}; check the path")]
    Read {
        file: String,
        resolved: PathBuf,
        source: std::io::Error,
    },

    #[error("{file}: invalid TOML at line {line}, column {column}: {message}; fix the syntax")]
    Syntax {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },

    #[error("{at}: unknown key{}; allowed keys {table}: {}; {}", did_you_mean(.suggestion), .allowed.join(", "), unknown_key_fix(.at))]
    UnknownKey {
        at: Location,
        suggestion: Option<String>,
        /// `in [lqr]` or `at the top level`.
        table: String,
        allowed: Vec<String>,
    },

    #[error("{at}: missing required key{}; expected {expected}; {fix}", required_by_text(.required_by))]
    MissingKey {
        at: Location,
        expected: String,
        /// Why it is required, e.g. `method = "crto"`.
        required_by: Option<String>,
        fix: String,
    },

    #[error("{at}: wrong type: expected {expected}, found {found}; write {} as {expected}", .at.key())]
    WrongType {
        at: Location,
        expected: String,
        found: String,
    },

    #[error("{at}: unknown value {found:?}{}; allowed: {}; use one of the allowed values", did_you_mean(.suggestion), .allowed.join(", "))]
    UnknownValue {
        at: Location,
        found: String,
        suggestion: Option<String>,
        allowed: Vec<String>,
    },

    #[error("{at}: invalid value: expected {expected}, found {found}; {fix}")]
    InvalidValue {
        at: Location,
        expected: String,
        found: String,
        fix: String,
    },

    #[error("{at}: key not allowed {reason}; {fix}")]
    NotAllowed {
        at: Location,
        reason: String,
        fix: String,
    },

    #[error("{at}: file not found: {written:?} (resolved to {}); create the file or fix the path ({})", .resolved.display(), relative_to(.at))]
    MissingFile {
        at: Location,
        written: String,
        resolved: PathBuf,
    },

    #[error("{at}: extends cycle: {}; remove one of the extends", .chain.join(" -> "))]
    ExtendsCycle { at: Location, chain: Vec<String> },

    #[error("{at}: cannot read the scene {}: {message}; check that it is a valid MJCF file", .scene.display())]
    Scene {
        at: Location,
        scene: PathBuf,
        message: String,
    },

    #[error("{at}: unknown {what} {name:?} in scene {}; the scene defines: {}; use one of the scene's {}", .scene.display(), list_or_none(.available), plural_of(.what))]
    UnknownName {
        at: Location,
        /// `site`, `body`, `joint` or `actuator`.
        what: &'static str,
        name: String,
        scene: PathBuf,
        available: Vec<String>,
    },

    #[error("{at}: the scene {} lacks the site{} {} that kind {kind:?} needs; the scene defines: {}; use a {kind} scene, or kind = \"custom\" and name its sites", .scene.display(), plural(.missing.len()), .missing.join(", "), list_or_none(.available))]
    MissingSites {
        at: Location,
        kind: String,
        scene: PathBuf,
        missing: Vec<String>,
        available: Vec<String>,
    },

    #[error(
        "malformed --set {raw:?}: {problem}; write --set key.path=value, e.g. --set lqr.iterations=5"
    )]
    MalformedSet { raw: String, problem: String },

    #[error(
        "malformed environment variable {name}: {problem}; name it CRTO_<TABLE>__<KEY>, e.g. CRTO_LQR__ITERATIONS=5, or unset it"
    )]
    MalformedEnv { name: String, problem: String },

    #[error("{file}: {message}; check the workflow")]
    Other { file: String, message: String },
}

impl WorkflowError {
    /// The process exit code: 2, as for every configuration or usage error.
    pub fn exit_code(&self) -> i32 {
        2
    }
}

/// What to do about an unknown key: a `CRTO_*` variable is config, so
/// one left in the shell from something else must be unset.
fn unknown_key_fix(at: &Location) -> String {
    match &at.0.origin {
        Some(Origin::Env(name)) => format!(
            "every CRTO_* variable is read as a workflow key (CRTO_LQR__ITERATIONS sets \
             lqr.iterations), so rename it or remove it from the environment: unset {name}"
        ),
        _ => "rename or remove it".into(),
    }
}

fn did_you_mean(suggestion: &Option<String>) -> String {
    match suggestion {
        Some(s) => format!(" (did you mean `{s}`?)"),
        None => String::new(),
    }
}

fn required_by_text(reason: &Option<String>) -> String {
    match reason {
        Some(r) => format!(" (required by {r})"),
        None => String::new(),
    }
}

fn relative_to(at: &Location) -> &'static str {
    match at.origin() {
        Some(Origin::Env(_) | Origin::Set(_)) => {
            "a relative path from the environment or --set is relative to the current directory"
        }
        _ => "a relative path is relative to the file that sets it",
    }
}

fn list_or_none(names: &[String]) -> String {
    if names.is_empty() {
        "(none)".into()
    } else {
        names.join(", ")
    }
}

fn plural_of(what: &str) -> String {
    match what {
        "body" => "bodies".into(),
        w => format!("{w}s"),
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}
