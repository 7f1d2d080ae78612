//! Reading run directories after the fact, for `crto plot` and `crto compare`.
//!
//! A run directory is read through the runner's one reader, [`RunFiles`],
//! as it is, finished or not: `workflow.toml` names the run (name, method,
//! task, seed and every other resolved key, for `compare --by`),
//! `iterations.csv` gives the per-iteration metrics (a row cut short by a
//! kill is skipped), `events.jsonl` gives the per-step feedback and the
//! final [`RunSummary`]. A line of
//! `events.jsonl` that does not parse (the last one of a killed run) is
//! skipped and counted, never an error: a partial run plots what it has.
//!
//! Only the steps the plots need are kept in memory: those of the LLM phase
//! and those of the last (and the one before the last) optimiser iteration,
//! so a long run's events file is streamed, not loaded whole.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::runner::artifacts::{ArtifactError, WORKFLOW_FILE};
use crate::runner::metrics::BatchMetrics;
use crate::runner::{IterationMetrics, Phase, RunEventKind, RunFiles, RunOutcome, RunSummary};
use crate::types::Clearance;
use crate::workflow::Method;

use super::ReportError;

/// Seeds below this pair as themselves; see [`RunData::replicate`].
pub const REPLICATE_STRIDE: u64 = 1 << 40;

/// "seed 101", or "configuration 3 seed 101".
pub fn replicate_label(replicate: u64) -> String {
    match (replicate / REPLICATE_STRIDE, replicate % REPLICATE_STRIDE) {
        (0, seed) => format!("seed {seed}"),
        (c, seed) => format!("configuration {c} seed {seed}"),
    }
}

/// One step of one rollout, as the runner reported it (`StepTaken`).
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub rollout: usize,
    /// 1-based step within the rollout.
    pub step: usize,
    pub action: [f64; 4],
    pub reward: f64,
    pub reach_dist: f64,
    pub goal_dist: f64,
    pub success: bool,
    /// The arm's contact with the obstacles (tasks that have them).
    pub clearance: Option<Clearance>,
}

/// The steps of the rollouts of one optimiser iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationSteps {
    /// 1-based iteration.
    pub iteration: usize,
    /// Whether `iterations.csv` has this iteration's row (else the run was
    /// stopped while its rollouts ran).
    pub complete: bool,
    pub steps: Vec<Step>,
}

/// A run's final values (see `runner::metrics`): its row
/// `lqr.iterations`, the final controller's evaluation, or for a run
/// without iterations (LCCT) its LLM phase's one rollout.
pub type FinalValues = BatchMetrics;

/// What `crto plot` and `crto compare` know of one run directory.
#[derive(Debug, Clone)]
pub struct RunData {
    pub dir: PathBuf,
    pub name: String,
    pub method: String,
    pub task: String,
    pub seed: u64,
    /// The resolved workflow (`workflow.toml`), for `--by` keys.
    pub workflow: toml::Table,
    /// The run's final summary (`RunFinished`), absent for a killed run.
    pub summary: Option<RunSummary>,
    /// Rows of `iterations.csv`, in order.
    pub iterations: Vec<IterationMetrics>,
    /// Iterations the run was set up for (0 for LCCT).
    pub iterations_planned: usize,
    /// Steps of the LLM phase (LCCT, CRTO), rollout 0.
    pub llm_steps: Vec<Step>,
    /// Steps of the last completed iteration, else of the last started one.
    pub last_iteration: Option<IterationSteps>,
    /// Lines of `events.jsonl` that did not parse (a line cut short by a kill).
    pub skipped_lines: usize,
}

/// Whether `dir` looks like a run directory: a `workflow.toml` next to an
/// `events.jsonl` or an `iterations.csv`.
pub fn is_run_dir(dir: &Path) -> bool {
    RunFiles::new(dir).is_run_dir()
}

/// The run directories `path` names: itself when it is one, else every run
/// directory below it (sorted, so groups and tables come out the same way
/// every time). Symbolic links to folders are not followed.
pub fn find_run_dirs(path: &Path) -> Vec<PathBuf> {
    if is_run_dir(path) {
        return vec![path.to_path_buf()];
    }
    let mut found = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if !kind.is_dir() {
                continue;
            }
            let sub = entry.path();
            if is_run_dir(&sub) {
                found.push(sub);
            } else {
                stack.push(sub);
            }
        }
    }
    found.sort();
    found
}

/// Every run under `paths` (each a run directory or a folder searched for
/// them, see [`find_run_dirs`]), in the order given. A path that is missing
/// or holds no run, a run directory that does not load, a run met a second
/// time (through two of the paths) and a run for which `skip` gives a reason
/// are reported through `warn` (one line each) and left out.
pub fn load_runs(
    paths: &[PathBuf],
    skip: &dyn Fn(&RunData) -> Option<String>,
    warn: &mut dyn FnMut(&str),
) -> Vec<RunData> {
    let mut runs: Vec<RunData> = Vec::new();
    let mut seen: Vec<PathBuf> = Vec::new();
    for path in paths {
        if !path.exists() {
            warn(&format!("{} does not exist; skipped", path.display()));
            continue;
        }
        let dirs = find_run_dirs(path);
        if dirs.is_empty() {
            warn(&format!(
                "{} is not a crto run directory and holds none (no folder with workflow.toml and events.jsonl or iterations.csv); skipped",
                path.display()
            ));
            continue;
        }
        for dir in dirs {
            let same = std::fs::canonicalize(&dir).unwrap_or_else(|_| dir.clone());
            if seen.contains(&same) {
                warn(&format!(
                    "{} was given more than once; used once",
                    dir.display()
                ));
                continue;
            }
            seen.push(same);
            match RunData::load(&dir) {
                Ok(run) => match skip(&run) {
                    Some(reason) => warn(&format!("{} {reason}; skipped", dir.display())),
                    None => runs.push(run),
                },
                Err(e) => warn(&format!("{e}; skipped")),
            }
        }
    }
    runs
}

impl RunData {
    /// Reads a run directory; fails only when it is not one (no
    /// `workflow.toml`, or neither `events.jsonl` nor `iterations.csv`) or
    /// its `workflow.toml` does not parse.
    pub fn load(dir: &Path) -> Result<RunData, ReportError> {
        let files = RunFiles::new(dir);
        if !files.is_run_dir() {
            let missing = if files.has_workflow() {
                "events.jsonl or iterations.csv"
            } else {
                "workflow.toml"
            };
            return Err(ReportError::NotARun {
                path: dir.to_path_buf(),
                missing,
            });
        }
        let workflow = files.workflow_table().map_err(|e| match e {
            ArtifactError::Io { action, source, .. } => ReportError::Io {
                action,
                path: dir.join(WORKFLOW_FILE),
                source,
            },
            other => ReportError::Corrupt {
                path: dir.join(WORKFLOW_FILE),
                message: match other {
                    ArtifactError::Corrupt { message, .. } => message,
                    e => e.to_string(),
                },
            },
        })?;
        let iterations = files.iterations();
        let events = read_events(&files, iterations.last().map(|m| m.iteration));

        let string = |key: &str| {
            workflow
                .get(key)
                .and_then(|v| v.as_str())
                .map(str::to_owned)
        };
        let task = workflow
            .get("task")
            .and_then(|t| t.get("kind"))
            .and_then(|k| k.as_str())
            .map(str::to_owned);
        let started = events.started.as_ref();
        let name = string("name")
            .or_else(|| started.map(|s| s.name.clone()))
            .unwrap_or_else(|| dir_label(dir));
        // A workflow.toml always names its method; else the events do, else
        // it is the built-in default.
        let method = string("method")
            .or_else(|| started.map(|s| s.method.as_str().to_owned()))
            .unwrap_or_else(|| Method::default().as_str().to_owned());
        let task = task
            .or_else(|| started.map(|s| s.task.clone()))
            .unwrap_or_else(|| "unknown-task".to_owned());
        // A custom task is known by its scene: `custom: sawyer_drawer`.
        let scene = (workflow.get("task").and_then(|t| t.get("scene")))
            .and_then(|s| s.as_str())
            .and_then(|s| Path::new(s).file_stem())
            .map(|s| s.to_string_lossy().into_owned());
        let task = match scene {
            Some(scene) if task == "custom" => format!("custom: {scene}"),
            _ => task,
        };
        let seed = workflow
            .get("seed")
            .and_then(|s| s.as_integer())
            .map(|s| s as u64)
            .or_else(|| started.map(|s| s.seed))
            .unwrap_or(0);
        let iterations_planned = events
            .summary
            .as_ref()
            .map(|s| s.iterations_planned)
            .or_else(|| started.map(|s| s.iterations))
            .or_else(|| {
                (method == Method::Lcct.as_str()).then_some(0).or_else(|| {
                    lookup(&workflow, "lqr.iterations")
                        .and_then(|v| v.as_integer())
                        .map(|n| n as usize)
                })
            })
            .unwrap_or(iterations.len());
        let completed: Vec<usize> = iterations.iter().map(|m| m.iteration).collect();
        // The last completed iteration's steps, else (a run stopped in its
        // first iteration) those of the last one started.
        let last_iteration = events
            .lqr
            .into_iter()
            .rev()
            .map(|(iteration, steps)| IterationSteps {
                iteration,
                complete: completed.contains(&iteration),
                steps,
            })
            .find(|it| it.complete || completed.is_empty());
        Ok(RunData {
            dir: dir.to_path_buf(),
            name,
            method,
            task,
            seed,
            workflow,
            summary: events.summary,
            iterations,
            iterations_planned,
            llm_steps: events.llm,
            last_iteration,
            skipped_lines: events.skipped,
        })
    }

    /// Whether the run did not finish: killed (no final summary), stopped,
    /// failed, or short of its planned iterations.
    pub fn is_partial(&self) -> bool {
        match &self.summary {
            Some(s) => {
                s.outcome != RunOutcome::Completed
                    || (self.method != Method::Lcct.as_str()
                        && self.iterations.len() <= self.iterations_planned)
            }
            None => true,
        }
    }

    /// `running` (killed), `interrupted`, `failed` or `completed`.
    pub fn outcome_label(&self) -> &'static str {
        self.summary
            .as_ref()
            .map_or(RunOutcome::Running.label(), |s| s.outcome.label())
    }

    /// How the run ended, in words: a run without a final summary was
    /// killed (or is still going).
    pub fn ending(&self) -> &'static str {
        match self.outcome_label() {
            "running" => "killed or still running",
            other => other,
        }
    }

    /// The run's final values: its row `iterations_planned` (the final
    /// controller's evaluation), else for a run without rows its LLM
    /// phase's rollout, else the summary's. A run stopped before its last
    /// row has none.
    pub fn final_values(&self) -> Option<FinalValues> {
        if !self.iterations.is_empty() {
            return self
                .iterations
                .iter()
                .find(|m| m.iteration == self.iterations_planned)
                .map(IterationMetrics::batch);
        }
        if let Some(last) = self.llm_steps.last() {
            let min =
                |f: fn(&Step) -> f64| self.llm_steps.iter().map(f).fold(f64::INFINITY, f64::min);
            let rate = |b: bool| if b { 1.0 } else { 0.0 };
            return Some(FinalValues {
                success_any: rate(self.llm_steps.iter().any(|s| s.success)),
                success_last: rate(last.success),
                goal_dist_last: last.goal_dist,
                goal_dist_min: min(|s| s.goal_dist),
                reach_dist_last: last.reach_dist,
                reach_dist_min: min(|s| s.reach_dist),
                collision_rate: rate(
                    self.llm_steps
                        .iter()
                        .any(|s| s.clearance.is_some_and(|c| c.collided)),
                ),
                // The events do not carry the TCP's positions.
                path_length: f64::NAN,
            });
        }
        let s = self.summary.as_ref()?;
        Some(FinalValues {
            success_any: s.final_success_any?,
            success_last: s.final_success_last?,
            goal_dist_last: s.final_goal_dist_last?,
            goal_dist_min: s.final_goal_dist_min?,
            reach_dist_last: s.final_reach_dist_last?,
            reach_dist_min: s.final_reach_dist_min?,
            collision_rate: s.final_collision_rate.unwrap_or(f64::NAN),
            path_length: s.final_path_length.unwrap_or(f64::NAN),
        })
    }

    /// Whether the run has anything to show: a row, an LLM step or final
    /// values in its summary.
    pub fn has_results(&self) -> bool {
        !self.iterations.is_empty() || !self.llm_steps.is_empty() || self.final_values().is_some()
    }

    /// A resolved workflow key (`lqr.prior_ratio`) as text, or `None` when
    /// the workflow does not set it.
    pub fn key(&self, key: &str) -> Option<String> {
        lookup(&self.workflow, key).map(|v| match v {
            toml::Value::String(s) => s.clone(),
            other => other.to_string(),
        })
    }

    /// What pairs this run with another group's: the same seed and, for a
    /// task with several configurations, the same configuration
    /// (`configuration * REPLICATE_STRIDE + seed`; the seed alone for
    /// configuration 0). [`replicate_label`] spells it.
    pub fn replicate(&self) -> u64 {
        let configuration = self
            .key("task.configuration")
            .and_then(|c| c.parse::<u64>().ok())
            .unwrap_or(0);
        configuration * REPLICATE_STRIDE + self.seed
    }

    /// "name (method on task, seed N)".
    pub fn label(&self) -> String {
        format!(
            "{} ({} on {}, seed {})",
            self.name, self.method, self.task, self.seed
        )
    }
}

/// A dotted key (`lqr.prior_ratio`) in a TOML table.
pub fn lookup<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut value = table.get(parts.next()?)?;
    for part in parts {
        value = value.as_table()?.get(part)?;
    }
    Some(value)
}

fn dir_label(dir: &Path) -> String {
    dir.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string())
}

/// The `RunStarted` fields the reader needs.
struct Started {
    name: String,
    method: Method,
    task: String,
    seed: u64,
    iterations: usize,
}

#[derive(Default)]
struct Events {
    started: Option<Started>,
    summary: Option<RunSummary>,
    llm: Vec<Step>,
    /// The LQR steps kept, by iteration.
    lqr: BTreeMap<usize, Vec<Step>>,
    skipped: usize,
}

/// Streams `events.jsonl`; a missing file reads as no events. Of the LQR
/// steps only those of `last_completed` (the last row of `iterations.csv`)
/// and of any iteration after it (one stopped while it ran) are kept.
fn read_events(files: &RunFiles, last_completed: Option<usize>) -> Events {
    let mut events = Events::default();
    for event in files.events() {
        let Some(event) = event else {
            events.skipped += 1;
            continue;
        };
        match event.event {
            RunEventKind::RunStarted {
                name,
                method,
                task,
                seed,
                iterations,
                resumed_after,
                ..
            } => {
                // A resumed run starts again after its checkpoint: the steps
                // of the iteration it was stopped in are taken again, and its
                // first start names it.
                if let Some(after) = resumed_after {
                    events.lqr.retain(|&it, _| it <= after);
                }
                if events.started.is_none() {
                    events.started = Some(Started {
                        name,
                        method,
                        task,
                        seed,
                        iterations,
                    });
                }
            }
            RunEventKind::StepTaken {
                phase,
                iteration,
                rollout,
                step,
                action,
                reward,
                reach_dist,
                goal_dist,
                success,
                clearance,
            } => {
                let s = Step {
                    rollout,
                    step,
                    action,
                    reward,
                    reach_dist,
                    goal_dist,
                    success,
                    clearance,
                };
                match (phase, iteration) {
                    (Phase::Llm, _) => events.llm.push(s),
                    (Phase::Lqr, Some(it)) if last_completed.is_none_or(|c| it >= c) => {
                        events.lqr.entry(it).or_default().push(s);
                    }
                    (Phase::Lqr, _) => {}
                }
            }
            RunEventKind::RunFinished(summary) => events.summary = Some(summary),
            _ => {}
        }
    }
    events
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runner::artifacts::EVENTS_FILE;

    fn step_line(phase: &str, iteration: Option<usize>, rollout: usize, step: usize) -> String {
        let iteration = iteration.map_or("null".to_owned(), |i| i.to_string());
        format!(
            r#"{{"elapsed_s":0.0,"event":{{"type":"step_taken","phase":"{phase}","iteration":{iteration},"rollout":{rollout},"step":{step},"action":[0.5,0.0,0.0,0.0],"reward":1.0,"reach_dist":0.1,"goal_dist":0.05,"success":false}}}}"#
        )
    }

    fn started(resumed_after: Option<usize>) -> String {
        let r = resumed_after.map_or("null".to_owned(), |i| i.to_string());
        format!(
            r#"{{"elapsed_s":0.0,"event":{{"type":"run_started","name":"n","method":"lgc","task":"button-press","seed":4,"horizon":2,"iterations":3,"samples":1,"run_dir":"d","resumed_after":{r}}}}}"#
        )
    }

    #[test]
    fn a_line_cut_short_is_skipped_and_only_the_last_iterations_are_kept() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(EVENTS_FILE);
        let mut text = started(None) + "\n";
        for it in 1..=3 {
            for step in 1..=2 {
                text += &(step_line("lqr", Some(it), 0, step) + "\n");
            }
        }
        text += &step_line("lqr", Some(4), 0, 1)[..40];
        std::fs::write(&path, text).unwrap();
        let events = read_events(&RunFiles::new(dir.path()), Some(3));
        assert_eq!(events.skipped, 1);
        assert_eq!(events.lqr.keys().copied().collect::<Vec<_>>(), [3]);
        assert_eq!(events.lqr[&3].len(), 2);
        assert_eq!(events.started.unwrap().iterations, 3);
        assert!(events.summary.is_none());
    }

    #[test]
    fn a_resumed_run_replaces_the_steps_of_the_iteration_it_was_stopped_in() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(EVENTS_FILE);
        let lines = [
            started(None),
            step_line("llm", None, 0, 1),
            step_line("lqr", Some(1), 0, 1),
            step_line("lqr", Some(2), 0, 1), // stopped here
            started(Some(1)),
            step_line("lqr", Some(2), 0, 1),
            step_line("lqr", Some(2), 0, 2),
        ];
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        let events = read_events(&RunFiles::new(dir.path()), Some(2));
        assert_eq!(events.llm.len(), 1);
        let steps: Vec<usize> = events.lqr[&2].iter().map(|s| s.step).collect();
        assert_eq!(steps, [1, 2]);
        assert!(!events.lqr.contains_key(&1));
    }

    #[test]
    fn dotted_keys_look_into_tables() {
        let table: toml::Table = "seed = 3\n[lqr]\nprior_ratio = 0.5\n".parse().unwrap();
        assert_eq!(
            lookup(&table, "lqr.prior_ratio").unwrap().as_float(),
            Some(0.5)
        );
        assert!(lookup(&table, "lqr.nope").is_none());
        assert!(lookup(&table, "seed.x").is_none());
        assert_eq!(lookup(&table, "seed").unwrap().as_integer(), Some(3));
    }
}
