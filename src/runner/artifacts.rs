//! The run directory, written as the run goes so that a kill at any moment
//! leaves every file parseable (DESIGN.md section 7):
//!
//! ```text
//! runs/<name>/<timestamp>-s<seed>/
//!   workflow.toml        the fully resolved workflow
//!   events.jsonl         every RunEvent, one JSON object a line
//!   memory.jsonl         every transition (x, u, x', feedback)
//!   llm.jsonl            every LLM request's digest, reply, parse result, latency, tokens
//!   iterations.csv       one row of IterationMetrics per row k = 0..=lqr.iterations (reproducible)
//!   timings.csv          the wall time of each row, split
//!   controller.json      the latest controller
//!   checkpoint/iter-NNNN.json   optimiser state after row NNNN's update (for --resume)
//!   summary.json         the outcome (rewritten at the end)
//! ```
//!
//! JSONL and CSV lines are built whole in memory, written with one call and
//! flushed; JSON files are written to a temporary name and renamed, so a
//! reader never sees half a file. This module writes; [`super::run_files`]
//! is the one reader.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::events::{IterationMetrics, RunEvent};

#[derive(Debug, thiserror::Error)]
pub enum ArtifactError {
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} is not a crto run directory (no {missing})", path.display())]
    NotARun {
        path: PathBuf,
        missing: &'static str,
    },
    #[error("{} has no completed iteration to resume from (checkpoint/ is empty)", path.display())]
    NothingToResume { path: PathBuf },
    #[error("cannot read {}: {message}", path.display())]
    Corrupt { path: PathBuf, message: String },
}

pub(super) fn io(
    action: &'static str,
    path: &Path,
) -> impl FnOnce(std::io::Error) -> ArtifactError {
    let path = path.to_path_buf();
    move |source| ArtifactError::Io {
        action,
        path,
        source,
    }
}

/// An append-only line file: each line is written whole and flushed.
struct LineFile {
    file: File,
    path: PathBuf,
}

impl LineFile {
    fn open(path: PathBuf) -> Result<LineFile, ArtifactError> {
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(io("open", &path))?;
        Ok(LineFile { file, path })
    }

    fn append(&mut self, line: &str) -> Result<(), ArtifactError> {
        debug_assert!(!line.contains('\n'));
        let mut buf = String::with_capacity(line.len() + 1);
        buf.push_str(line);
        buf.push('\n');
        self.file
            .write_all(buf.as_bytes())
            .and_then(|()| self.file.flush())
            .map_err(io("append to", &self.path))
    }
}

/// A run directory being written.
pub struct RunDir {
    root: PathBuf,
    events: LineFile,
    memory: LineFile,
    llm: LineFile,
    iterations: LineFile,
    timings: LineFile,
}

pub const WORKFLOW_FILE: &str = "workflow.toml";
pub const EVENTS_FILE: &str = "events.jsonl";
pub const MEMORY_FILE: &str = "memory.jsonl";
pub const LLM_FILE: &str = "llm.jsonl";
pub const ITERATIONS_FILE: &str = "iterations.csv";
pub const TIMINGS_FILE: &str = "timings.csv";
pub const CONTROLLER_FILE: &str = "controller.json";
pub const SUMMARY_FILE: &str = "summary.json";
pub const CHECKPOINT_DIR: &str = "checkpoint";

impl RunDir {
    /// Creates `<out>/<name>/<timestamp>-s<seed>/` (with a numeric suffix if
    /// two runs start in the same second) and writes the resolved workflow.
    pub fn create(
        out: &Path,
        name: &str,
        seed: u64,
        workflow_toml: &str,
    ) -> Result<RunDir, ArtifactError> {
        let stamp = chrono::Local::now().format("%Y%m%d-%H%M%S");
        let parent = out.join(name);
        fs::create_dir_all(&parent).map_err(io("create", &parent))?;
        let mut root = parent.join(format!("{stamp}-s{seed}"));
        let mut n = 1;
        while root.exists() {
            n += 1;
            root = parent.join(format!("{stamp}-s{seed}-{n}"));
        }
        fs::create_dir(&root).map_err(io("create", &root))?;
        let checkpoints = root.join(CHECKPOINT_DIR);
        fs::create_dir(&checkpoints).map_err(io("create", &checkpoints))?;
        write_atomic(&root.join(WORKFLOW_FILE), workflow_toml.as_bytes())?;
        let mut dir = RunDir::open_files(root)?;
        dir.iterations
            .append(&IterationMetrics::CSV_HEADER.join(","))?;
        dir.timings
            .append(&IterationMetrics::TIMINGS_HEADER.join(","))?;
        Ok(dir)
    }

    /// Opens an existing run directory to continue it (`--resume`): keeps
    /// the first `keep_iterations` rows of `iterations.csv` (and
    /// `timings.csv`) and appends after them.
    pub fn reopen(root: &Path, keep_iterations: usize) -> Result<RunDir, ArtifactError> {
        for (file, missing) in [
            (WORKFLOW_FILE, "workflow.toml"),
            (EVENTS_FILE, "events.jsonl"),
        ] {
            if !root.join(file).is_file() {
                return Err(ArtifactError::NotARun {
                    path: root.to_path_buf(),
                    missing,
                });
            }
        }
        // Rows of iterations that ran after the checkpoint are dropped: the
        // resumed run writes them again.
        for (file, header) in [
            (ITERATIONS_FILE, IterationMetrics::CSV_HEADER.join(",")),
            (TIMINGS_FILE, IterationMetrics::TIMINGS_HEADER.join(",")),
        ] {
            let path = root.join(file);
            let text = fs::read_to_string(&path).unwrap_or_default();
            let mut body = header + "\n";
            for line in text.lines().skip(1).take(keep_iterations) {
                body.push_str(line);
                body.push('\n');
            }
            write_atomic(&path, body.as_bytes())?;
        }
        RunDir::open_files(root.to_path_buf())
    }

    fn open_files(root: PathBuf) -> Result<RunDir, ArtifactError> {
        Ok(RunDir {
            events: LineFile::open(root.join(EVENTS_FILE))?,
            memory: LineFile::open(root.join(MEMORY_FILE))?,
            llm: LineFile::open(root.join(LLM_FILE))?,
            iterations: LineFile::open(root.join(ITERATIONS_FILE))?,
            timings: LineFile::open(root.join(TIMINGS_FILE))?,
            root,
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn append_event(&mut self, event: &RunEvent) -> Result<(), ArtifactError> {
        let line = serde_json::to_string(event).expect("events serialise");
        self.events.append(&line)
    }

    pub fn append_memory(&mut self, record: &impl Serialize) -> Result<(), ArtifactError> {
        let line = serde_json::to_string(record).expect("memory records serialise");
        self.memory.append(&line)
    }

    /// One LLM exchange attempt (`llm.jsonl`, the replay provider's input).
    pub fn append_llm(&mut self, record: &impl Serialize) -> Result<(), ArtifactError> {
        let line = serde_json::to_string(record).expect("LLM records serialise");
        self.llm.append(&line)
    }

    pub fn append_iteration(&mut self, m: &IterationMetrics) -> Result<(), ArtifactError> {
        let row = |v: &[f64]| {
            v.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        self.iterations.append(&row(&m.csv_row()))?;
        self.timings.append(&row(&m.timings_row()))
    }

    pub fn write_json(&self, file: &str, value: &impl Serialize) -> Result<(), ArtifactError> {
        let text = serde_json::to_string_pretty(value).expect("artifacts serialise");
        write_atomic(&self.root.join(file), text.as_bytes())
    }

    /// Saves the optimiser state after row `iteration`'s update, then removes
    /// the previous one: a checkpoint holds the GMM prior and the fitted
    /// models (megabytes), and resuming needs only the last.
    pub fn write_checkpoint(
        &self,
        iteration: usize,
        value: &impl Serialize,
    ) -> Result<(), ArtifactError> {
        let text = serde_json::to_string(value).expect("checkpoints serialise");
        let dir = self.root.join(CHECKPOINT_DIR);
        write_atomic(&dir.join(checkpoint_name(iteration)), text.as_bytes())?;
        for earlier in 0..iteration {
            let old = dir.join(checkpoint_name(earlier));
            if old.exists() {
                fs::remove_file(&old).map_err(io("remove", &old))?;
            }
        }
        Ok(())
    }
}

pub(super) fn checkpoint_name(iteration: usize) -> String {
    format!("iter-{iteration:04}.json")
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ArtifactError> {
    let tmp = path.with_extension("tmp");
    let mut file = File::create(&tmp).map_err(io("write", &tmp))?;
    file.write_all(bytes)
        .and_then(|()| file.flush())
        .map_err(io("write", &tmp))?;
    drop(file);
    fs::rename(&tmp, path).map_err(io("write", path))
}
