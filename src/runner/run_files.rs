//! The one reader of a run directory (the files [`super::artifacts`]
//! writes): its iterations, events, summary, resolved workflow and
//! checkpoints, typed. `report`, `ui`, `sweep` and `--resume` read runs
//! through [`RunFiles`] only.
//!
//! A run directory is read as it is, finished or not: a CSV row or an
//! events line cut short by a kill is skipped, never an error.

use std::fs::{self, File};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

use super::artifacts::{
    self, ArtifactError, CHECKPOINT_DIR, EVENTS_FILE, ITERATIONS_FILE, MEMORY_FILE, SUMMARY_FILE,
    TIMINGS_FILE, WORKFLOW_FILE, io,
};
use super::checkpoint;
use super::events::{IterationMetrics, RunEvent, RunSummary};
use super::line_file::Form;
use crate::workflow::Workflow;

/// A run directory, for reading.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunFiles {
    root: PathBuf,
}

impl RunFiles {
    pub fn new(root: &Path) -> RunFiles {
        RunFiles {
            root: root.to_path_buf(),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Whether the folder looks like a run directory: a `workflow.toml`
    /// next to an `events.jsonl` or an `iterations.csv`.
    pub fn is_run_dir(&self) -> bool {
        self.has_workflow()
            && (self.root.join(EVENTS_FILE).is_file() || self.root.join(ITERATIONS_FILE).is_file())
    }

    /// Whether it has its resolved `workflow.toml`.
    pub fn has_workflow(&self) -> bool {
        self.root.join(WORKFLOW_FILE).is_file()
    }

    /// The resolved workflow's file (`crto run --resume` loads it as a
    /// workflow, with its layers and `--set`s).
    pub fn workflow_path(&self) -> PathBuf {
        self.root.join(WORKFLOW_FILE)
    }

    pub fn events_path(&self) -> PathBuf {
        self.root.join(EVENTS_FILE)
    }

    /// The memory file and its form: `memory.jsonl`, or `memory.jsonl.zst`
    /// in a run with `run.compress_memory`.
    pub fn memory_file(&self) -> (PathBuf, Form) {
        let form = Form::found(&self.root, MEMORY_FILE);
        (self.root.join(form.file_name(MEMORY_FILE)), form)
    }

    /// The rows of `iterations.csv` with their `timings.csv` times (a
    /// missing or partial file reads as what it holds).
    pub fn iterations(&self) -> Vec<IterationMetrics> {
        let rows = |file: &str| -> Vec<Vec<f64>> {
            // Flexible: a file written before a column was added reads too.
            let Ok(mut reader) = csv::ReaderBuilder::new()
                .flexible(true)
                .from_path(self.root.join(file))
            else {
                return Vec::new();
            };
            reader
                .records()
                .filter_map(|r| r.ok())
                .filter_map(|r| {
                    r.iter()
                        .map(|f| f.parse().ok())
                        .collect::<Option<Vec<f64>>>()
                })
                .collect()
        };
        let timings = rows(TIMINGS_FILE);
        rows(ITERATIONS_FILE)
            .iter()
            .filter_map(|row| {
                let t = timings.iter().find(|t| t.first() == row.first());
                IterationMetrics::from_rows(row, t.map(Vec::as_slice))
            })
            .collect()
    }

    /// The resolved workflow's text.
    pub fn workflow_text(&self) -> Result<String, ArtifactError> {
        let path = self.root.join(WORKFLOW_FILE);
        fs::read_to_string(&path).map_err(io("read", &path))
    }

    /// The resolved workflow as a TOML table (for any dotted key, such as
    /// `compare --by`).
    pub fn workflow_table(&self) -> Result<toml::Table, ArtifactError> {
        self.workflow_text()?
            .parse()
            .map_err(|e: toml::de::Error| ArtifactError::Corrupt {
                path: self.root.join(WORKFLOW_FILE),
                message: e.message().to_owned(),
            })
    }

    /// The resolved workflow, typed (its paths are absolute already).
    pub fn workflow(&self) -> Result<Workflow, ArtifactError> {
        toml::from_str(&self.workflow_text()?).map_err(|e| ArtifactError::Corrupt {
            path: self.root.join(WORKFLOW_FILE),
            message: e.message().to_owned(),
        })
    }

    /// `summary.json`: written at the start and rewritten at the end.
    pub fn summary(&self) -> Result<RunSummary, ArtifactError> {
        read_json(&self.root.join(SUMMARY_FILE))
    }

    /// Streams `events.jsonl`, one item a line: `None` for a line that
    /// does not parse (cut short by a kill, or an event kind this build
    /// does not know). A missing file reads as no events.
    pub fn events(&self) -> impl Iterator<Item = Option<RunEvent>> {
        let lines = File::open(self.events_path())
            .map(|f| BufReader::new(f).split(b'\n'))
            .ok();
        lines
            .into_iter()
            .flatten()
            .map_while(Result::ok)
            .filter(|line| !line.iter().all(u8::is_ascii_whitespace))
            .map(|line| parse_event(&line))
    }

    /// The completed iterations that have a checkpoint, in order.
    pub fn checkpoints(&self) -> Vec<usize> {
        let mut found: Vec<usize> = fs::read_dir(self.root.join(CHECKPOINT_DIR))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| checkpoint_iteration(&e.file_name().to_string_lossy()))
            .collect();
        found.sort_unstable();
        // An iteration's .ckpt and an older build's .json count once.
        found.dedup();
        found
    }

    /// The last checkpoint: its iteration and contents (`--resume`).
    pub fn latest_checkpoint<T: DeserializeOwned>(&self) -> Result<(usize, T), ArtifactError> {
        let dir = self.root.join(CHECKPOINT_DIR);
        if !dir.is_dir() {
            return Err(ArtifactError::NotARun {
                path: self.root.clone(),
                missing: "checkpoint/",
            });
        }
        let n = *self
            .checkpoints()
            .last()
            .ok_or_else(|| ArtifactError::NothingToResume {
                path: self.root.clone(),
            })?;
        let binary = dir.join(artifacts::checkpoint_name(n));
        if !binary.exists() {
            // Written by a build from before binary checkpoints.
            return Ok((
                n,
                read_json(&dir.join(artifacts::legacy_checkpoint_name(n)))?,
            ));
        }
        let started = std::time::Instant::now();
        let bytes = fs::read(&binary).map_err(io("read", &binary))?;
        let value = checkpoint::decode(&binary, &bytes)?;
        tracing::debug!(
            "read checkpoint {} ({} bytes) in {:.1} ms",
            binary.display(),
            bytes.len(),
            started.elapsed().as_secs_f64() * 1e3
        );
        Ok((n, value))
    }
}

fn checkpoint_iteration(name: &str) -> Option<usize> {
    let stem = name.strip_prefix("iter-")?;
    let stem = (stem.strip_suffix(&format!(".{}", checkpoint::EXTENSION)))
        .or_else(|| stem.strip_suffix(".json"))?;
    stem.parse::<usize>().ok()
}

/// One line of `events.jsonl`, or `None` when it does not parse.
pub fn parse_event(line: &[u8]) -> Option<RunEvent> {
    serde_json::from_slice(line).ok()
}

/// Reads a JSON file whole.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, ArtifactError> {
    let text = fs::read_to_string(path).map_err(io("read", path))?;
    serde_json::from_str(&text).map_err(|e| ArtifactError::Corrupt {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;
    use crate::runner::artifacts::RunDir;
    use crate::runner::events::RunEventKind;
    use crate::workflow::Method;

    const WORKFLOW: &str = "name = \"t\"\nmethod = \"lgc\"\nseed = 3\n\n[task]\nkind = \"button-press\"\nscene = \"/s.xml\"\n";

    fn started() -> RunEvent {
        RunEvent {
            elapsed_s: 0.0,
            event: RunEventKind::RunStarted {
                name: "t".into(),
                method: Method::Lgc,
                provider: None,
                model: None,
                task: "button-press".into(),
                seed: 3,
                horizon: 2,
                iterations: 4,
                samples: 2,
                run_dir: "d".into(),
                resumed_after: None,
                llm_steps: None,
            },
        }
    }

    #[test]
    fn reads_what_the_writer_wrote_and_skips_a_line_cut_short() {
        let out = tempfile::tempdir().unwrap();
        let mut dir = RunDir::create(out.path(), "t", 3, WORKFLOW, Form::Plain).unwrap();
        dir.append_event(&started()).unwrap();
        for k in [2usize, 10, 9] {
            dir.write_checkpoint(k, &k).unwrap();
        }
        let files = RunFiles::new(dir.root());
        assert!(files.is_run_dir());
        // Each checkpoint removes the earlier ones; 9 was written after 10.
        assert_eq!(files.checkpoints(), [9, 10]);
        let (k, value): (usize, usize) = files.latest_checkpoint().unwrap();
        assert_eq!((k, value), (10, 10));

        let workflow = files.workflow().unwrap();
        assert_eq!((workflow.method, workflow.seed), (Method::Lgc, 3));
        assert_eq!(
            files.workflow_table().unwrap()["task"]["kind"].as_str(),
            Some("button-press")
        );
        assert!(files.summary().is_err(), "no summary.json yet");

        // A kill mid-write leaves half a line.
        let mut events = std::fs::OpenOptions::new()
            .append(true)
            .open(files.events_path())
            .unwrap();
        events.write_all(b"{\"elapsed_s\":0.1,\"ev").unwrap();
        let read: Vec<Option<RunEvent>> = files.events().collect();
        assert_eq!(read.len(), 2);
        assert_eq!(read[0], Some(started()));
        assert_eq!(read[1], None);
        assert!(files.iterations().is_empty(), "only the header");
    }

    #[test]
    fn a_folder_without_checkpoints_is_named() {
        let out = tempfile::tempdir().unwrap();
        let files = RunFiles::new(out.path());
        assert!(!files.is_run_dir());
        let err = files
            .latest_checkpoint::<serde_json::Value>()
            .unwrap_err()
            .to_string();
        assert!(
            err.ends_with("is not a crto run directory (no checkpoint/)"),
            "{err}"
        );
        std::fs::create_dir(out.path().join(CHECKPOINT_DIR)).unwrap();
        let err = files
            .latest_checkpoint::<serde_json::Value>()
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("has no completed iteration to resume from"),
            "{err}"
        );
    }
}
