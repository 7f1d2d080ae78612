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

mod exec;
pub mod experiment;
pub mod grid;
mod state;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::Error;
use crate::runner::plan::MujocoInspector;
use crate::workflow::{self, Overrides};
pub use exec::IndexLine;
use exec::{Exec, STOP, STOP_SIGNAL, Tally, install_signals};
use experiment::Experiment;
use grid::{Assignment, Axis};
pub use state::RESULT_NEUTRAL_KEYS;
use state::check_run_record;
pub use state::{RunState, run_state};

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
            crate::say!(
                "crto sweep: {done} of {} runs already completed, not listed",
                mine.len()
            );
        }
        return Ok(());
    }

    let shard_text = shard.map_or_else(String::new, |(i, n)| format!(", shard {i}/{n}"));
    let threads_text = threads.map_or_else(String::new, |t| format!(", run.threads = {t} each"));
    crate::say!(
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
    install_signals();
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
    crate::say!("{line}; index {}", exec.index_path.display());
    if tally.interrupted > 0 || not_started > 0 {
        return Err(Error::SweepInterrupted {
            signal: match STOP_SIGNAL.load(Ordering::SeqCst) {
                0 => None,
                s => Some(s),
            },
        });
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
