//! Consumers of the run's events that are not the terminal UI: the headless
//! reporter while a run goes, and after it the figures and tables of
//! `crto plot` and `crto compare` (DESIGN.md section 8), read back from run
//! directories.

pub mod compare;
mod compare_figure;
mod compare_pool;
mod compare_table;
pub mod figure;
pub mod headless;
pub mod llm_timings;
mod overlay;
pub mod plot;
pub mod runs;
pub mod stats;
mod table1;
pub mod video;

use std::path::PathBuf;

pub use headless::Headless;

/// What stops `crto plot` or `crto compare`.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(
        "{} is not a crto run directory (no {missing}); pass a run directory such as runs/<name>/<timestamp>-s<seed>",
        path.display()
    )]
    NotARun {
        path: PathBuf,
        missing: &'static str,
    },
    #[error("cannot read {}: {message}; fix or remove the file", path.display())]
    Corrupt { path: PathBuf, message: String },
    #[error(
        "nothing to plot in {}: {} has no step and {} has no row (was the run stopped before its first step?); run it again or resume it with crto run --resume",
        dir.display(), dir.join(crate::runner::artifacts::EVENTS_FILE).display(),
        dir.join(crate::runner::artifacts::ITERATIONS_FILE).display()
    )]
    NothingToPlot { dir: PathBuf },
    #[error(
        "nothing to compare: no usable crto run directory in {paths} (a folder with workflow.toml and iterations.csv or events.jsonl that has at least one iteration or LLM step); pass run directories or folders holding them"
    )]
    NothingUsable { paths: String },
    #[error(
        "nothing to plot: no usable crto run directory in {paths} (a folder with workflow.toml and events.jsonl or iterations.csv that has at least one step or iteration); pass run directories or folders holding them"
    )]
    NothingToPlotIn { paths: String },
    #[error(
        "{flag} {key}: no run's workflow.toml sets this key; name a resolved workflow key such as lqr.prior_ratio or llm.model (crto check --print FILE lists them)"
    )]
    UnknownKey { flag: &'static str, key: String },
    #[error("{0}")]
    Mixed(Box<MixedRuns>),
    #[error(
        "--baseline {label}: no group on any task has this label; name a group as the table's group column shows it, e.g. --baseline lgc"
    )]
    UnknownBaseline { label: String },
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot draw {}: {message}", path.display())]
    Draw { path: PathBuf, message: String },
}

/// Two runs of one group that differ in a result-affecting key.
#[derive(Debug, thiserror::Error)]
#[error(
    "cannot pool the runs of group \"{group}\" on {task}: they differ in {key} ({} in {}, {} in {}){}; a mean over seeds is only one over runs that differ in nothing but their seed. Compare them side by side with --by {key}, or pass only the runs that belong together",
    values[0], dirs[0].display(), values[1], dirs[1].display(),
    if others.is_empty() { String::new() } else { format!(", and also in {}", others.join(", ")) }
)]
pub struct MixedRuns {
    pub task: String,
    pub group: String,
    pub key: String,
    pub values: [String; 2],
    pub dirs: [PathBuf; 2],
    /// Further keys the two runs differ in.
    pub others: Vec<String>,
}

/// "1 run", "2 runs": `n` and the noun, plural unless `n` is 1.
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// The paths given on the command line, for an error message.
fn joined(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

impl ReportError {
    /// 2 for what the user fixes on the command line (a wrong path, a wrong
    /// key, a run with nothing in it yet), 1 for a failure to write.
    pub fn exit_code(&self) -> i32 {
        match self {
            ReportError::Io { .. } | ReportError::Draw { .. } => 1,
            _ => 2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::count;

    #[test]
    fn counts_are_singular_for_one() {
        assert_eq!(count(1, "run"), "1 run");
        assert_eq!(count(0, "run"), "0 runs");
        assert_eq!(count(3, "task"), "3 tasks");
    }
}
