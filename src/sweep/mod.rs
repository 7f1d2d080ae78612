//! `crto sweep`: many `crto run`s from one grid, like Hydra's multirun.
//!
//! A sweep is a list of workflows (one workflow file, or the `workflows`
//! of an [experiment file](experiment)) times the Cartesian product of the
//! swept keys ([`grid`]). Each point is one run with a stable id
//! (`button-press-crto/lqr.prior_ratio=0.5,seed=2`) that is also its folder
//! under the sweep's out (`runs/sweeps/<name>` by default); the run itself
//! is `crto run WORKFLOW --headless --set ... --out <sweep out>/<id>`, a
//! child process of the same binary, so a run that fails does not end the
//! sweep and `--list` prints exactly the commands a sweep would start.
//!
//! Order and sharding: workflows in the order given, then the grid in
//! nested-loop order (first key slowest). Run i (0-based) belongs to shard
//! `I/N` when `i % N == I - 1`; the order never depends on what is on disk,
//! so N machines with `--shard 1/N` ... `--shard N/N` cover every run once.
//!
//! Restart: a run whose folder holds a run directory with `summary.json`
//! outcome `completed` is skipped; one that stopped (outcome `running` or
//! `interrupted`, or no readable summary) with a checkpoint is continued
//! with `crto run --resume RUN_DIR`; any other (failed, or killed before
//! its first checkpoint) is started again in a new run directory beside
//! the old one. `sweep-run.json` in each run folder records the run's
//! overrides: a restart with other fixed overrides refuses to reuse the
//! folder instead of skipping runs that were made with other settings
//! (keys that do not change results, such as `run.threads` or
//! `llm.base_url`, may differ).
//!
//! Threads: with `--jobs N > 1` every run gets `run.threads = max(1,
//! cores / N)` (unless the sweep sets `run.threads` itself), so N jobs
//! never ask for more threads than the machine has cores. Results do not
//! depend on the thread count. With `--jobs 1` the workflow's
//! `run.threads` stands (0: every core).
//!
//! Index: `<sweep out>/index.jsonl` (`index-shard-I-of-N.jsonl` for a
//! shard), one JSON line per run as it finishes or is skipped, appended
//! with one write each, so a killed sweep leaves whole lines; the last
//! line of an id is its latest state. Restarts read the run folders, not
//! the index.

pub mod experiment;
pub mod grid;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::runner::artifacts::{CHECKPOINT_DIR, SUMMARY_FILE, WORKFLOW_FILE};
use crate::runner::plan::MujocoInspector;
use crate::workflow::{self, Overrides};
use experiment::Experiment;
use grid::{Assignment, Axis};

/// The index of a sweep's runs, in the sweep's out (see [`index_file`]).
pub const INDEX_FILE: &str = "index.jsonl";

/// The index a sweep (or one shard of it) appends to: `index.jsonl`, or
/// `index-shard-I-of-N.jsonl` for `--shard I/N`, so shards on different
/// machines never append to one file over a network file system (where
/// appends from several clients can clobber each other).
pub fn index_file(shard: Option<(usize, usize)>) -> String {
    match shard {
        None => INDEX_FILE.to_string(),
        Some((i, n)) => format!("index-shard-{i}-of-{n}.jsonl"),
    }
}
/// The output of a run's `crto run`, in the run's folder.
pub const LOG_FILE: &str = "sweep.log";
/// The overrides a run folder was made with.
pub const RUN_FILE: &str = "sweep-run.json";

/// `crto sweep`'s arguments.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// A workflow file, or an experiment file naming several workflows and
    /// a grid (workflows/experiments/*.toml).
    pub file: PathBuf,
    /// Override a key (--set lqr.iterations=5) or sweep it over
    /// comma-separated TOML values (--set seed=1,2,3). Only top-level
    /// commas split: [1,2], {a=1,b=2} and "a,b" stay one value.
    #[arg(long = "set", value_name = "KEY=V1,V2,...")]
    pub sets: Vec<String>,
    /// Runs at the same time; each gets run.threads = cores / N.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub jobs: usize,
    /// Print the `crto run` command of every run still to do, one a line,
    /// and run nothing.
    #[arg(long)]
    pub list: bool,
    /// Only the runs i (0-based) with i % N == I - 1 (1 <= I <= N).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Root folder of the sweep (default: runs/sweeps/<name>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SweepRun {
    /// Position in the whole sweep (0-based), the same on every shard.
    pub index: usize,
    /// `<workflow stem>/<k=v,...>`, also the folder under the sweep's out.
    pub id: String,
    pub workflow: PathBuf,
    /// The run's `--set` arguments (`key=value`): fixed ones, then the
    /// swept ones.
    pub overrides: Vec<String>,
    /// `<sweep out>/<id>`, passed as `crto run --out`.
    pub dir: PathBuf,
}

/// Every run of a sweep, in order.
#[derive(Debug, Clone)]
pub struct Plan {
    pub name: String,
    pub out: PathBuf,
    pub runs: Vec<SweepRun>,
}

/// Expands an experiment and the command line's `--set`s into runs.
///
/// A command-line `--set` of a key that is in the grid replaces its values
/// (and stays in the ids, so `--set seed=2` reuses the folders of the full
/// sweep); one of another key with several values adds a swept key; one
/// with one value is a fixed override (replacing `[set]`'s).
pub fn plan(exp: &Experiment, sets: &[String], out: Option<&Path>) -> Result<Plan, Error> {
    let mut axes: Vec<Axis> = exp.grid.clone();
    let mut fixed: Vec<Assignment> = exp.set.clone();
    for raw in sets {
        let axis = grid::parse_set(raw).map_err(Error::Usage)?;
        if let Some(a) = axes.iter_mut().find(|a| a.key == axis.key) {
            a.values = axis.values;
            continue;
        }
        fixed.retain(|f| f.key != axis.key);
        if axis.values.len() > 1 {
            axes.push(axis);
        } else {
            fixed.push(Assignment {
                key: axis.key,
                value: axis.values[0].clone(),
            });
        }
    }
    let out = out.map_or_else(
        || Path::new("runs/sweeps").join(grid::sanitize(&exp.name)),
        Path::to_path_buf,
    );
    let points = grid::product(&axes);
    let mut runs: Vec<SweepRun> = Vec::new();
    for workflow in &exp.workflows {
        let stem = workflow
            .file_stem()
            .map_or_else(|| "workflow".into(), |s| s.to_string_lossy().into_owned());
        for point in &points {
            let id = grid::run_id(&stem, point);
            if let Some(other) = runs.iter().find(|r| r.id == id) {
                return Err(Error::Usage(format!(
                    "sweep {}: two runs have the id `{id}` ({} and {}); their folders would \
                     collide: give the workflow files different names or make the values differ \
                     in letters and digits",
                    exp.name,
                    other.workflow.display(),
                    workflow.display()
                )));
            }
            let overrides = fixed.iter().chain(point).map(Assignment::to_set).collect();
            runs.push(SweepRun {
                index: runs.len(),
                dir: out.join(&id),
                id,
                workflow: workflow.clone(),
                overrides,
            });
        }
    }
    Ok(Plan {
        name: exp.name.clone(),
        out,
        runs,
    })
}

/// `--shard I/N` as (I, N).
pub fn parse_shard(text: &str) -> Result<(usize, usize), Error> {
    let usage = |problem: &str| {
        Error::Usage(format!(
            "--shard {text}: {problem}; write --shard I/N with 1 <= I <= N, e.g. --shard 1/4 \
             ... --shard 4/4 for four machines (Slurm: --shard $SLURM_ARRAY_TASK_ID/N with \
             #SBATCH --array=1-N)"
        ))
    };
    let (i, n) = text
        .split_once('/')
        .ok_or_else(|| usage("no `/` between I and N"))?;
    let i: usize = i
        .trim()
        .parse()
        .map_err(|_| usage("I is not a whole number"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| usage("N is not a whole number"))?;
    if n == 0 {
        return Err(usage("N must be at least 1"));
    }
    if i == 0 || i > n {
        return Err(usage(&format!("I must be between 1 and N ({n})")));
    }
    Ok((i, n))
}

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
        .filter(|p| p.join(WORKFLOW_FILE).is_file())
        .collect();
    // Names start with the start time: sorted oldest first.
    run_dirs.sort();
    let outcome = |d: &Path| -> Option<String> {
        let text = fs::read_to_string(d.join(SUMMARY_FILE)).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        v.get("outcome")?.as_str().map(str::to_string)
    };
    let has_checkpoint = |d: &Path| {
        fs::read_dir(d.join(CHECKPOINT_DIR))
            .into_iter()
            .flatten()
            .flatten()
            .any(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.starts_with("iter-") && name.ends_with(".json")
            })
    };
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

/// A word for a shell: as is when it is plain, else in single quotes.
pub fn shell_quote(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c));
    if plain {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// The arguments of `crto` (after the program) for a run in `state`;
/// `None` when there is nothing to do.
pub fn run_args(run: &SweepRun, state: &RunState, threads: Option<usize>) -> Option<Vec<String>> {
    let threads_set = threads.map(|t| format!("run.threads={t}"));
    let mut args: Vec<String> = match state {
        RunState::Completed { .. } => return None,
        RunState::Resumable { run_dir, .. } => {
            // The run's workflow.toml holds its settings; only those that
            // may change between starts (the LLM host, threads) are set.
            let mut a = vec![
                "run".into(),
                "--resume".into(),
                run_dir.display().to_string(),
                "--headless".into(),
            ];
            for o in &run.overrides {
                let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
                if RESULT_NEUTRAL_KEYS.contains(&key) && key != "run.out" {
                    a.push("--set".into());
                    a.push(o.clone());
                }
            }
            a
        }
        RunState::New | RunState::Restart { .. } => {
            let mut a = vec![
                "run".into(),
                run.workflow.display().to_string(),
                "--headless".into(),
            ];
            for o in &run.overrides {
                a.push("--set".into());
                a.push(o.clone());
            }
            a
        }
    };
    if let Some(t) = threads_set {
        args.push("--set".into());
        args.push(t);
    }
    if !matches!(state, RunState::Resumable { .. }) {
        args.push("--out".into());
        args.push(run.dir.display().to_string());
    }
    Some(args)
}

/// What `sweep-run.json` records.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct RunRecord {
    id: String,
    workflow: String,
    overrides: Vec<String>,
}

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

/// `crto sweep`.
pub fn run(args: &SweepArgs, out: &mut dyn Write) -> Result<(), Error> {
    if args.jobs == 0 {
        return Err(Error::Usage(
            "--jobs 0: at least one run at a time; write --jobs 1 or more".into(),
        ));
    }
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let exp = Experiment::read(&args.file)?;
    let plan = plan(&exp, &args.sets, args.out.as_deref())?;
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let sets_threads = plan
        .runs
        .first()
        .is_some_and(|r| r.overrides.iter().any(|o| o.starts_with("run.threads=")));
    let threads = (args.jobs > 1 && !sets_threads).then(|| (cores / args.jobs).max(1));

    // Every run's workflow, resolved and validated, before any starts.
    for run in &plan.runs {
        let overrides = Overrides {
            sets: run.overrides.clone(),
        };
        workflow::check(&run.workflow, &overrides, &MujocoInspector).map_err(|e| {
            Error::Usage(format!(
                "sweep {}: run {} ({} of {}) does not validate, so no run was started: {e}",
                plan.name,
                run.id,
                run.index + 1,
                plan.runs.len()
            ))
        })?;
        check_run_record(run)?;
    }
    let mine: Vec<&SweepRun> = plan
        .runs
        .iter()
        .filter(|r| shard.is_none_or(|(i, n)| r.index % n == i - 1))
        .collect();
    let exe = std::env::current_exe().map_err(|source| Error::Io {
        action: "find the crto binary at",
        path: PathBuf::from("/proc/self/exe"),
        source,
    })?;

    if args.list {
        let mut done = 0;
        for run in &mine {
            let state = run_state(&run.dir);
            let Some(words) = run_args(run, &state, threads) else {
                done += 1;
                continue;
            };
            let line = std::iter::once(exe.display().to_string())
                .chain(words)
                .map(|w| shell_quote(&w))
                .collect::<Vec<_>>()
                .join(" ");
            match writeln!(out, "{line}") {
                Ok(()) => {}
                // `crto sweep --list | head`: the reader has what it wanted.
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()),
                Err(source) => {
                    return Err(Error::Io {
                        action: "write to",
                        path: PathBuf::from("<stdout>"),
                        source,
                    });
                }
            }
        }
        if done > 0 {
            eprintln!(
                "crto sweep: {done} of {} runs already completed, not listed",
                mine.len()
            );
        }
        return Ok(());
    }

    let shard_text = shard.map_or_else(String::new, |(i, n)| format!(", shard {i}/{n}"));
    let threads_text = threads.map_or_else(String::new, |t| format!(", run.threads = {t} each"));
    eprintln!(
        "crto sweep: {}: {} of {} runs{shard_text}, {} at a time{threads_text} -> {}",
        plan.name,
        mine.len(),
        plan.runs.len(),
        args.jobs,
        plan.out.display()
    );
    fs::create_dir_all(&plan.out).map_err(|source| Error::Io {
        action: "create",
        path: plan.out.clone(),
        source,
    })?;
    let index_path = plan.out.join(index_file(shard));
    let exec = Exec {
        exe,
        threads,
        total: plan.runs.len(),
        index_path,
        lock: Mutex::new(()),
        tally: Mutex::new(Tally::default()),
    };
    install_ctrl_c();
    let next = AtomicUsize::new(0);
    let workers = args.jobs.min(mine.len()).max(1);
    let result: Result<(), Error> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| -> Result<(), Error> {
                    loop {
                        if STOP.load(Ordering::SeqCst) {
                            return Ok(());
                        }
                        let k = next.fetch_add(1, Ordering::SeqCst);
                        let Some(run) = mine.get(k) else {
                            return Ok(());
                        };
                        exec.one(run)?;
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .try_for_each(|h| h.join().expect("a sweep worker does not panic"))
    });
    result?;
    let tally = exec.tally.into_inner().expect("no worker panicked");
    let not_started = mine.len() - tally.ran - tally.skipped - tally.failed - tally.interrupted;
    let mut line = format!(
        "crto sweep: {}{shard_text}: {} runs: {} ran, {} skipped, {} failed",
        plan.name,
        mine.len(),
        tally.ran,
        tally.skipped,
        tally.failed
    );
    if tally.interrupted > 0 || not_started > 0 {
        line.push_str(&format!(
            ", {} interrupted, {not_started} not started",
            tally.interrupted
        ));
    }
    eprintln!("{line}; index {}", exec.index_path.display());
    if tally.interrupted > 0 || not_started > 0 {
        eprintln!("crto sweep: run the same command again to continue the sweep");
        return Err(Error::Interrupted);
    }
    if tally.failed > 0 {
        return Err(Error::Failed(format!(
            "{} of {} runs failed: {}; each run's output is in its folder's {LOG_FILE}, and \
             running the same sweep again starts only the runs not completed",
            tally.failed,
            mine.len(),
            tally.failed_ids.join(", ")
        )));
    }
    Ok(())
}

/// A folder made by another sweep (other fixed overrides) is not reused.
fn check_run_record(run: &SweepRun) -> Result<(), Error> {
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
/// restart may change them (another LLM host, another thread count).
const RESULT_NEUTRAL_KEYS: [&str; 6] = [
    "run.threads",
    "run.out",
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

static STOP: AtomicBool = AtomicBool::new(false);

/// Ctrl-C: no new runs; the runs in flight (which get the terminal's
/// Ctrl-C too) stop after their rollouts. A second Ctrl-C exits at once.
fn install_ctrl_c() {
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("crto sweep: aborted");
            std::process::exit(130);
        }
        eprintln!(
            "crto sweep: stopping: no new runs, the runs in flight stop after their rollouts \
             (Ctrl-C again to abort)"
        );
    });
}

#[derive(Default)]
struct Tally {
    ran: usize,
    skipped: usize,
    failed: usize,
    interrupted: usize,
    failed_ids: Vec<String>,
}

struct Exec {
    exe: PathBuf,
    threads: Option<usize>,
    total: usize,
    index_path: PathBuf,
    /// Progress lines and index lines, one writer at a time.
    lock: Mutex<()>,
    tally: Mutex<Tally>,
}

impl Exec {
    fn progress(&self, run: &SweepRun, text: &str) {
        let _guard = self.lock.lock().expect("no worker panicked");
        let width = self.total.to_string().len();
        eprintln!(
            "crto sweep: [{:>width$}/{}] {text}",
            run.index + 1,
            self.total
        );
    }

    fn one(&self, run: &SweepRun) -> Result<(), Error> {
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
        let status = Command::new(&self.exe)
            .args(&words)
            .stdin(Stdio::null())
            .stdout(log_file)
            .stderr(stderr)
            .status()
            .map_err(io("start", &self.exe))?;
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
        if exit_code == Some(130) {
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
                    .and_then(|s| s.get("final_success_rate")?.as_f64())
                    .map_or_else(|| "-".into(), |r| format!("{r:.2}"));
                format!("completed {} in {wall_s:.1} s, success {rate}", run.id)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quote_quotes_only_what_needs_it() {
        assert_eq!(shell_quote("lqr.iterations=1"), "lqr.iterations=1");
        assert_eq!(
            shell_quote("llm.provider=\"scripted\""),
            "'llm.provider=\"scripted\"'"
        );
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }

    #[test]
    fn shards_are_validated() {
        assert_eq!(parse_shard("2/4").unwrap(), (2, 4));
        for bad in ["0/3", "5/4", "1/0", "x/2", "3"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }
}
