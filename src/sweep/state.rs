//! What a run folder holds, and whether a restart may reuse it.

use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{RUN_FILE, SweepRun};
use crate::error::Error;
use crate::runner::RunFiles;

/// What a run folder holds.
#[derive(Debug, Clone, PartialEq)]
pub enum RunState {
    /// No run directory yet.
    New,
    /// A run directory whose summary says `completed`.
    Completed { run_dir: PathBuf },
    /// A stopped run with a checkpoint: `crto run --resume`.
    Resumable {
        run_dir: PathBuf,
        /// The summary's outcome (`running`, `interrupted`) or `unknown`.
        outcome: String,
    },
    /// Only runs that cannot continue: start again.
    Restart { run_dir: PathBuf, why: String },
}

/// The state of the run folder `dir` (`<dir>/<name>/<timestamp>-s<seed>/`):
/// any completed run wins, then the newest resumable one, then the newest.
pub fn run_state(dir: &Path) -> RunState {
    let mut run_dirs: Vec<PathBuf> = fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().is_dir())
        .flat_map(|e| fs::read_dir(e.path()).into_iter().flatten().flatten())
        .map(|e| e.path())
        .filter(|p| RunFiles::new(p).has_workflow())
        .collect();
    // Names start with the start time: sorted oldest first.
    run_dirs.sort();
    let outcome = |d: &Path| -> Option<String> {
        let summary = RunFiles::new(d).summary().ok()?;
        Some(summary.outcome.label().to_owned())
    };
    let has_checkpoint = |d: &Path| !RunFiles::new(d).checkpoints().is_empty();
    if let Some(d) = run_dirs
        .iter()
        .find(|d| outcome(d).as_deref() == Some("completed"))
    {
        return RunState::Completed { run_dir: d.clone() };
    }
    for d in run_dirs.iter().rev() {
        let o = outcome(d);
        let stopped = matches!(o.as_deref(), None | Some("running" | "interrupted"));
        if stopped && has_checkpoint(d) {
            return RunState::Resumable {
                run_dir: d.clone(),
                outcome: o.unwrap_or_else(|| "unknown".into()),
            };
        }
    }
    match run_dirs.pop() {
        None => RunState::New,
        Some(d) => {
            let why = match outcome(&d).as_deref() {
                Some("failed") => "the last attempt failed".to_string(),
                _ => "the last attempt stopped before its first checkpoint".to_string(),
            };
            RunState::Restart { run_dir: d, why }
        }
    }
}

/// What `sweep-run.json` records.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub(super) struct RunRecord {
    pub id: String,
    pub workflow: String,
    pub overrides: Vec<String>,
}

/// A folder made by another sweep (other fixed overrides) is not reused.
pub(super) fn check_run_record(run: &SweepRun) -> Result<(), Error> {
    let path = run.dir.join(RUN_FILE);
    let Ok(text) = fs::read_to_string(&path) else {
        return Ok(());
    };
    let Ok(record) = serde_json::from_str::<RunRecord>(&text) else {
        return Ok(());
    };
    if comparable(&record.overrides) != comparable(&run.overrides) {
        return Err(Error::Usage(format!(
            "{}: this folder holds run {} made with --set {}, but this sweep's run has --set {}; \
             give the sweep another --out, or remove the folder to run it again",
            run.dir.display(),
            run.id,
            record.overrides.join(" --set "),
            run.overrides.join(" --set "),
        )));
    }
    Ok(())
}

/// Keys that say where and how fast a run runs, not what it computes: a
/// restart may change them (another LLM host, another thread count), and
/// `crto compare` pools runs that differ in them.
pub const RESULT_NEUTRAL_KEYS: [&str; 7] = [
    "run.threads",
    "run.out",
    "run.compress_memory",
    "llm.base_url",
    "llm.api_key_env",
    "llm.timeout_s",
    "llm.retries",
];

/// The overrides that decide a run's results.
fn comparable(overrides: &[String]) -> Vec<&str> {
    overrides
        .iter()
        .map(String::as_str)
        .filter(|o| {
            let key = o.split_once('=').map_or(*o, |(k, _)| k).trim();
            !RESULT_NEUTRAL_KEYS.contains(&key)
        })
        .collect()
}
