//! Where each value of a loaded workflow came from, so that errors found
//! after loading (ranges, files, sites) can still name their source.

use std::collections::BTreeMap;
use std::fmt;

/// The most characters of a `--set` an origin shows.
const MAX_SHOWN: usize = 80;

/// The layer that set a value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A workflow file, as the user named it (or as `extends` reached it).
    File(String),
    /// An environment variable, by name (`CRTO_LQR__ITERATIONS`).
    Env(String),
    /// A `--set`, as given (`lqr.iterations=0`).
    Set(String),
    /// No layer set it: the built-in default.
    Default,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::File(file) => write!(f, "{file}"),
            Origin::Env(name) => write!(f, "environment variable {name}"),
            Origin::Set(raw) => match raw.char_indices().nth(MAX_SHOWN) {
                // A huge --set is named, not repeated: messages stay short.
                Some((cut, _)) => write!(f, "--set {}... ({} bytes)", &raw[..cut], raw.len()),
                None => write!(f, "--set {raw}"),
            },
            Origin::Default => f.write_str("built-in default"),
        }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Entry {
    pub origin: Origin,
    /// A string value as written in its layer (a path before resolution).
    pub written: Option<String>,
}

/// The origin of every value of a loaded workflow, by dotted key path.
///
/// Metadata, not content: two `Origins` always compare equal, so a workflow
/// loaded from its own `to_toml` output equals the original.
#[derive(Debug, Clone, Default)]
pub struct Origins {
    /// The workflow file that was loaded, as named by the user.
    pub(crate) file: Option<String>,
    pub(crate) entries: BTreeMap<String, Entry>,
}

impl PartialEq for Origins {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Origins {
    /// The workflow file that was loaded, as the user named it.
    pub fn file(&self) -> Option<&str> {
        self.file.as_deref()
    }

    /// Which layer set `key` (a dotted path such as `lqr.iterations`);
    /// `None` for a workflow that was not loaded from a file.
    pub fn origin(&self, key: &str) -> Option<&Origin> {
        match self.entries.get(key) {
            Some(e) => Some(&e.origin),
            None if self.file.is_some() => Some(&Origin::Default),
            None => None,
        }
    }

    /// The keys some layer set (not left at the built-in default), sorted.
    pub fn set_keys(&self) -> impl Iterator<Item = (&str, &Origin)> {
        self.entries
            .iter()
            .filter(|(_, e)| e.origin != Origin::Default)
            .map(|(k, e)| (k.as_str(), &e.origin))
    }

    /// A string value as its layer wrote it (for paths: before resolution).
    pub fn written(&self, key: &str) -> Option<&str> {
        self.entries.get(key)?.written.as_deref()
    }
}
