//! Running the runs: child processes, progress lines, the index.

use std::fs;
use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::time::Instant;

use nix::sys::signal::Signal;
use nix::unistd::Pid;
use serde::{Deserialize, Serialize};
use signal_hook::iterator::Signals;

use super::state::{RunRecord, RunState, run_state};
use super::{LOG_FILE, RUN_FILE, SweepRun, run_args, shell_quote};
use crate::error::Error;
use crate::runner::artifacts::SUMMARY_FILE;

/// One line of `index.jsonl`.
#[derive(Debug, Serialize, Deserialize)]
pub struct IndexLine {
    pub id: String,
    pub index: usize,
    pub workflow: String,
    pub overrides: Vec<String>,
    /// `run` (new), `restart`, `resume` or `skip` (already completed).
    pub action: String,
    /// The run's outcome: `completed`, `interrupted`, `failed`, `running`.
    pub outcome: String,
    pub exit_code: Option<i32>,
    pub run_dir: Option<String>,
    pub log: String,
    /// Seconds this sweep spent on the run (0 when skipped).
    pub wall_s: f64,
    pub finished_at: String,
}

pub(super) static STOP: AtomicBool = AtomicBool::new(false);

/// The signal that stopped the sweep (0: none yet).
pub(super) static STOP_SIGNAL: AtomicI32 = AtomicI32::new(0);

/// The pids of the runs in flight, to pass a signal on to.
static CHILDREN: Mutex<Vec<u32>> = Mutex::new(Vec::new());

/// Ctrl-C, SIGTERM, SIGHUP: no new runs; the signal is passed on to each
/// run in flight (each in its own process group, so a terminal's Ctrl-C
/// reaches it once, through the sweep), which stops after its rollouts. A
/// second signal exits at once; the runs, which die with the sweep
/// (`--sweep-parent`), then stop the same way.
pub(super) fn install_signals() {
    let Ok(mut signals) = Signals::new(crate::signals::STOP_SIGNALS) else {
        return;
    };
    let _ = std::thread::Builder::new()
        .name("crto-sweep-signals".into())
        .spawn(move || {
            for signal in signals.forever() {
                let name = crate::signals::signal_name(signal);
                if STOP.swap(true, Ordering::SeqCst) {
                    crate::say!("crto sweep: {name} again: aborted");
                    std::process::exit(128 + signal);
                }
                STOP_SIGNAL.store(signal, Ordering::SeqCst);
                let children = CHILDREN.lock().unwrap_or_else(|e| e.into_inner()).clone();
                for pid in &children {
                    if let (Ok(pid), Ok(sig)) = (i32::try_from(*pid), Signal::try_from(signal)) {
                        let _ = nix::sys::signal::kill(Pid::from_raw(pid), sig);
                    }
                }
                crate::say!(
                    "crto sweep: {name}: no new runs; {} run(s) in flight stop after their \
                     rollouts ({name} again to abort)",
                    children.len()
                );
            }
        });
}

/// What became of the runs of this sweep process.
#[derive(Default)]
pub(super) struct Tally {
    pub(super) ran: usize,
    pub(super) skipped: usize,
    pub(super) failed: usize,
    pub(super) interrupted: usize,
    pub(super) failed_ids: Vec<String>,
}

/// What every worker shares: the binary, the thread count to pass on,
/// the index, the tally.
pub(super) struct Exec {
    pub(super) exe: PathBuf,
    pub(super) threads: Option<usize>,
    pub(super) total: usize,
    pub(super) index_path: PathBuf,
    /// Progress lines and index lines, one writer at a time.
    pub(super) lock: Mutex<()>,
    pub(super) tally: Mutex<Tally>,
}

impl Exec {
    fn progress(&self, run: &SweepRun, text: &str) {
        let _guard = self.lock.lock().expect("no worker panicked");
        let width = self.total.to_string().len();
        crate::say!(
            "crto sweep: [{:>width$}/{}] {text}",
            run.index + 1,
            self.total
        );
    }

    pub(super) fn one(&self, run: &SweepRun) -> Result<(), Error> {
        let state = run_state(&run.dir);
        let log = run.dir.join(LOG_FILE);
        let Some(words) = run_args(run, &state, self.threads) else {
            let RunState::Completed { run_dir } = &state else {
                unreachable!("only a completed run has nothing to do")
            };
            self.progress(
                run,
                &format!("skip     {}: completed in {}", run.id, run_dir.display()),
            );
            self.tally.lock().expect("no worker panicked").skipped += 1;
            return self.index(IndexLine {
                id: run.id.clone(),
                index: run.index,
                workflow: run.workflow.display().to_string(),
                overrides: run.overrides.clone(),
                action: "skip".into(),
                outcome: "completed".into(),
                exit_code: None,
                run_dir: Some(run_dir.display().to_string()),
                log: log.display().to_string(),
                wall_s: 0.0,
                finished_at: now(),
            });
        };
        let (action, start_text) = match &state {
            RunState::New => ("run", format!("start    {}", run.id)),
            RunState::Restart { run_dir, why } => (
                "restart",
                format!(
                    "restart  {}: {why} ({}), starting again",
                    run.id,
                    run_dir.display()
                ),
            ),
            RunState::Resumable { run_dir, outcome } => (
                "resume",
                format!(
                    "resume   {}: outcome {outcome}, continuing {} from its last checkpoint",
                    run.id,
                    run_dir.display()
                ),
            ),
            RunState::Completed { .. } => unreachable!("handled above"),
        };
        let io = |action: &'static str, path: &Path| {
            let path = path.to_path_buf();
            move |source| Error::Io {
                action,
                path,
                source,
            }
        };
        fs::create_dir_all(&run.dir).map_err(io("create", &run.dir))?;
        let record = RunRecord {
            id: run.id.clone(),
            workflow: run.workflow.display().to_string(),
            overrides: run.overrides.clone(),
        };
        let record_path = run.dir.join(RUN_FILE);
        fs::write(
            &record_path,
            serde_json::to_string_pretty(&record).expect("plain data serialises") + "\n",
        )
        .map_err(io("write", &record_path))?;
        let mut log_file = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .map_err(io("open", &log))?;
        let command_line = std::iter::once(self.exe.display().to_string())
            .chain(words.iter().cloned())
            .map(|w| shell_quote(&w))
            .collect::<Vec<_>>()
            .join(" ");
        writeln!(log_file, "# crto sweep, {}: {command_line}", now()).map_err(io("write", &log))?;
        self.progress(run, &start_text);
        let started = Instant::now();
        let stderr = log_file.try_clone().map_err(io("open", &log))?;
        let mut child = Command::new(&self.exe)
            .args(&words)
            .arg("--sweep-parent")
            .arg(std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(log_file)
            .stderr(stderr)
            .process_group(0)
            .spawn()
            .map_err(io("start", &self.exe))?;
        CHILDREN
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(child.id());
        let status = child.wait();
        CHILDREN
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|&pid| pid != child.id());
        let status = status.map_err(io("wait for", &self.exe))?;
        let wall_s = started.elapsed().as_secs_f64();
        let exit_code = status.code();
        let (run_dir, summary) = match run_state(&run.dir) {
            RunState::Completed { run_dir } => {
                let s = read_summary(&run_dir);
                (Some(run_dir), s)
            }
            RunState::Resumable { run_dir, .. } | RunState::Restart { run_dir, .. } => {
                let s = read_summary(&run_dir);
                (Some(run_dir), s)
            }
            RunState::New => (None, None),
        };
        let mut outcome = summary
            .as_ref()
            .and_then(|s| s.get("outcome")?.as_str().map(str::to_string))
            .unwrap_or_else(|| "failed".into());
        if outcome == "running" || (exit_code != Some(0) && outcome == "completed") {
            outcome = "failed".into();
        }
        // 128 + SIGINT, SIGTERM or SIGHUP: the run stopped on a signal.
        if matches!(exit_code, Some(130 | 143 | 129)) {
            outcome = "interrupted".into();
        }
        {
            let mut tally = self.tally.lock().expect("no worker panicked");
            match outcome.as_str() {
                "completed" => tally.ran += 1,
                "interrupted" => tally.interrupted += 1,
                _ => {
                    tally.failed += 1;
                    tally.failed_ids.push(run.id.clone());
                }
            }
        }
        let exit_text =
            exit_code.map_or_else(|| "killed by a signal".into(), |c| format!("exit {c}"));
        let detail = match outcome.as_str() {
            "completed" => {
                let rate = summary
                    .as_ref()
                    .and_then(|s| s.get("final_success_any")?.as_f64())
                    .map_or_else(|| "-".into(), |r| format!("{r:.2}"));
                format!(
                    "completed {} in {wall_s:.1} s, final success_any {rate}",
                    run.id
                )
            }
            other => format!(
                "{other:<9} {} after {wall_s:.1} s ({exit_text}); see {}",
                run.id,
                log.display()
            ),
        };
        self.progress(run, &detail);
        self.index(IndexLine {
            id: run.id.clone(),
            index: run.index,
            workflow: run.workflow.display().to_string(),
            overrides: run.overrides.clone(),
            action: action.into(),
            outcome,
            exit_code,
            run_dir: run_dir.map(|d| d.display().to_string()),
            log: log.display().to_string(),
            wall_s,
            finished_at: now(),
        })
    }

    /// Appends one whole line to the index with a single write.
    fn index(&self, line: IndexLine) -> Result<(), Error> {
        let _guard = self.lock.lock().expect("no worker panicked");
        let mut text = serde_json::to_string(&line).expect("plain data serialises");
        text.push('\n');
        let mut file = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.index_path)
            .map_err(|source| Error::Io {
                action: "open the sweep index",
                path: self.index_path.clone(),
                source,
            })?;
        file.write_all(text.as_bytes()).map_err(|source| Error::Io {
            action: "append to the sweep index",
            path: self.index_path.clone(),
            source,
        })
    }
}

fn read_summary(run_dir: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&fs::read_to_string(run_dir.join(SUMMARY_FILE)).ok()?).ok()
}

fn now() -> String {
    chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, true)
}
