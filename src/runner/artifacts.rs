//! The run directory, written as the run goes so that a kill at any moment
//! leaves every file parseable (DESIGN.md section 7):
//!
//! ```text
//! runs/<name>/<timestamp>-s<seed>/
//!   workflow.toml        the fully resolved workflow
//!   events.jsonl         every RunEvent, one JSON object a line
//!   memory.jsonl         every transition (x, u, x', feedback); memory.jsonl.zst,
//!                        zstd frames, with run.compress_memory (`super::line_file`)
//!   llm.jsonl            every LLM request's digest, reply, parse result, latency, tokens
//!   iterations.csv       one row of IterationMetrics per row k = 0..=lqr.iterations (reproducible)
//!   timings.csv          the wall time of each row, split
//!   controller.json      the latest controller
//!   checkpoint/iter-NNNN.ckpt   optimiser state after row NNNN's update (for --resume;
//!                               binary, checked: `super::checkpoint`)
//!   summary.json         the outcome (rewritten at the end)
//!   run.json             provenance: command line, overrides, versions, host
//!   run.lock             while a process writes the directory: its pid and host
//!   crto.log             the log, with times (`crate::log`), appended by each start
//! ```
//!
//! JSONL and CSV lines are built whole in memory, written with one call and
//! flushed; a write that fails is cut back off, so no line is ever left torn
//! by this process. JSON files are written to a temporary name and renamed,
//! so a reader never sees half a file. Each iteration commits in one order:
//! its lines and rows first, then the checkpoint, which records every
//! append-only file's length ([`FileLengths`]); `--resume` cuts each file
//! back to those lengths, so a kill at any moment leaves nothing twice.
//! This module writes; [`super::run_files`] is the one reader.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::checkpoint;
use super::events::{IterationMetrics, RunEvent};
use super::failpoint;
use super::line_file::{Form, LineFile};
use super::lock::RunLock;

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
    #[error(
        "cannot resume from {}: {problem}; start a new run, or resume with the crto that wrote \
         it (run.json names its version)",
        path.display()
    )]
    Checkpoint { path: PathBuf, problem: String },
    #[error(
        "{} is being written by {holder}; wait for that run to end or stop it. If that process \
         is gone (it ran on another host, or the file was copied), remove {}",
        dir.display(), lock.display()
    )]
    Locked {
        dir: PathBuf,
        lock: PathBuf,
        holder: String,
    },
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

/// The length in bytes of each append-only file at a commit point: a
/// checkpoint records them, and `--resume` cuts the files back to them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileLengths {
    pub events: u64,
    pub memory: u64,
    pub llm: u64,
    pub iterations: u64,
    pub timings: u64,
}

/// A run directory being written.
pub struct RunDir {
    root: PathBuf,
    /// Held while this value lives (removed on drop).
    _lock: RunLock,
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
pub const RUN_FILE: &str = "run.json";
pub const LOCK_FILE: &str = "run.lock";

impl RunDir {
    /// Creates `<out>/<name>/<timestamp>-s<seed>/` (with a numeric suffix if
    /// two runs start in the same second) and writes the resolved workflow.
    pub fn create(
        out: &Path,
        name: &str,
        seed: u64,
        workflow_toml: &str,
        memory: Form,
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
        let lock = RunLock::acquire(&root)?;
        let checkpoints = root.join(CHECKPOINT_DIR);
        fs::create_dir(&checkpoints).map_err(io("create", &checkpoints))?;
        write_atomic(&root.join(WORKFLOW_FILE), workflow_toml.as_bytes())?;
        let mut dir = RunDir::open_files(root, lock, memory)?;
        dir.iterations
            .append(&IterationMetrics::CSV_HEADER.join(","))?;
        dir.timings
            .append(&IterationMetrics::TIMINGS_HEADER.join(","))?;
        Ok(dir)
    }

    /// Opens an existing run directory to continue it (`--resume`) after
    /// row `kept_rows - 1`, whose checkpoint recorded `lengths`: every
    /// append-only file is cut back to its recorded length, so what ran
    /// after that commit (and a line a kill cut short) is written again,
    /// once. A checkpoint from before crto recorded lengths keeps the first
    /// `kept_rows` rows of the CSVs and cuts a torn last line off the JSONL
    /// files.
    pub fn reopen(
        root: &Path,
        kept_rows: usize,
        lengths: Option<&FileLengths>,
    ) -> Result<RunDir, ArtifactError> {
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
        let lock = RunLock::acquire(root)?;
        // A resumed run goes on in the form its memory file has.
        let memory = Form::found(root, MEMORY_FILE);
        match lengths {
            Some(lengths) => {
                for (file, len) in lengths.by_file(memory) {
                    cut_to(&root.join(file), len)?;
                }
            }
            None => {
                for (file, header) in [
                    (ITERATIONS_FILE, IterationMetrics::CSV_HEADER.join(",")),
                    (TIMINGS_FILE, IterationMetrics::TIMINGS_HEADER.join(",")),
                ] {
                    let path = root.join(file);
                    let text = fs::read_to_string(&path).unwrap_or_default();
                    let mut body = header + "\n";
                    for line in text.lines().skip(1).take(kept_rows) {
                        body.push_str(line);
                        body.push('\n');
                    }
                    write_atomic(&path, body.as_bytes())?;
                }
                // Checkpoints without lengths predate compressed memory.
                for file in [EVENTS_FILE, MEMORY_FILE, LLM_FILE] {
                    cut_torn_line(&root.join(file))?;
                }
            }
        }
        RunDir::open_files(root.to_path_buf(), lock, memory)
    }

    fn open_files(root: PathBuf, lock: RunLock, memory: Form) -> Result<RunDir, ArtifactError> {
        let plain = |file: &str| LineFile::open(root.join(file), Form::Plain);
        Ok(RunDir {
            _lock: lock,
            events: plain(EVENTS_FILE)?,
            memory: LineFile::open(root.join(memory.file_name(MEMORY_FILE)), memory)?,
            llm: plain(LLM_FILE)?,
            iterations: plain(ITERATIONS_FILE)?,
            timings: plain(TIMINGS_FILE)?,
            root,
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The append-only files' lengths now (a checkpoint records them),
    /// after the memory lines still buffered are written as a frame.
    pub fn lengths(&mut self) -> Result<FileLengths, ArtifactError> {
        self.memory.flush()?;
        Ok(FileLengths {
            events: self.events.bytes(),
            memory: self.memory.bytes(),
            llm: self.llm.bytes(),
            iterations: self.iterations.bytes(),
            timings: self.timings.bytes(),
        })
    }

    /// Writes the memory lines still buffered (a compressed file's frame):
    /// at the end of each rollout and after each LLM step.
    pub fn flush_memory(&mut self) -> Result<(), ArtifactError> {
        self.memory.flush()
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
        let bytes = checkpoint::encode(value);
        let dir = self.root.join(CHECKPOINT_DIR);
        write_atomic(&dir.join(checkpoint_name(iteration)), &bytes)?;
        for earlier in 0..iteration {
            for old in [
                dir.join(checkpoint_name(earlier)),
                dir.join(legacy_checkpoint_name(earlier)),
            ] {
                if old.exists() {
                    fs::remove_file(&old).map_err(io("remove", &old))?;
                }
            }
        }
        Ok(())
    }
}

pub(super) fn checkpoint_name(iteration: usize) -> String {
    format!("iter-{iteration:04}.{}", checkpoint::EXTENSION)
}

/// The JSON checkpoints of older builds, still read by `--resume`.
pub(super) fn legacy_checkpoint_name(iteration: usize) -> String {
    format!("iter-{iteration:04}.json")
}

impl FileLengths {
    fn by_file(&self, memory: Form) -> [(String, u64); 5] {
        [
            (EVENTS_FILE.to_owned(), self.events),
            (memory.file_name(MEMORY_FILE), self.memory),
            (LLM_FILE.to_owned(), self.llm),
            (ITERATIONS_FILE.to_owned(), self.iterations),
            (TIMINGS_FILE.to_owned(), self.timings),
        ]
    }
}

/// Cuts `path` back to `len` bytes; a file shorter than its checkpoint
/// says was changed by something other than crto.
fn cut_to(path: &Path, len: u64) -> Result<(), ArtifactError> {
    let file = match OpenOptions::new().write(true).open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && len == 0 => return Ok(()),
        Err(e) => return Err(io("open", path)(e)),
    };
    let now = file.metadata().map_err(io("read", path))?.len();
    if now < len {
        return Err(ArtifactError::Corrupt {
            path: path.to_path_buf(),
            message: format!(
                "it holds {now} bytes, but the checkpoint was written when it held {len}; \
                 something other than crto shortened it, so the run cannot be resumed \
                 safely: start it again"
            ),
        });
    }
    file.set_len(len).map_err(io("cut back", path))
}

/// Cuts a last line without its newline (a kill mid-write) off `path`.
fn cut_torn_line(path: &Path) -> Result<(), ArtifactError> {
    let Ok(bytes) = fs::read(path) else {
        return Ok(());
    };
    let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    if whole < bytes.len() {
        cut_to(path, whole as u64)?;
    }
    Ok(())
}

/// Writes `path` whole or not at all: to `<path>.tmp`, then renamed. A
/// failed write removes the temporary file and names `path`.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ArtifactError> {
    let tmp = path.with_extension("tmp");
    let written = File::create(&tmp)
        .and_then(|mut file| failpoint::write_all(&mut file, bytes).and_then(|()| file.flush()))
        .and_then(|()| fs::rename(&tmp, path));
    written.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io("write", path)(e)
    })
}
