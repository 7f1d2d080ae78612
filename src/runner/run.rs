//! One run of a workflow, start to finish: open the run directory, build the
//! task, the cost and the optimiser, run the method's phases, write the
//! summary. Methods: `lgc` (the LQR loop from the initial controller).

use super::control::Control;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::RunError;
use super::artifacts::{self, RunDir, SUMMARY_FILE};
use super::emitter::Emitter;
use super::events::{EventSink, IterationMetrics, RunEventKind, RunOutcome, RunSummary};
use super::lgc_phase::{Checkpoint, LoopConfig, LoopEnd, batch_stats, run_loop};
use super::llm_phase::{LlmAgent, LlmPrefix, StepAgent, run_llm_phase, transitions};
use super::plan::{cost_weights, initial_controller, lgc_config, task_spec};
use super::rollout::{Sampler, state_of};
use super::task_cost::task_cost;
use crate::lgc::Lgc;
use crate::sim::{Model, TaskSpec};
use crate::workflow::{Method, Workflow};

/// How to run, beside the workflow itself.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Root of the run directories (else the workflow's `run.out`).
    pub out: Option<PathBuf>,
    /// Continue this run directory from its last checkpoint.
    pub resume: Option<PathBuf>,
    /// The success rate that counts as solved in the summary.
    pub target_success: f64,
}

/// A part of the workflow this build cannot run yet.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UnsupportedMethod(pub &'static str);

/// Runs a validated workflow. Errors before the run directory exists are
/// returned; errors after it are written into the summary and returned too.
pub fn run_workflow(
    wf: &Workflow,
    options: &RunOptions,
    sink: &mut dyn EventSink,
    control: &Control,
) -> Result<RunSummary, RunFailure> {
    let method = wf.method.as_str();
    let spec = task_spec(wf);
    let mut agent = match wf.method {
        Method::Lgc => None,
        Method::Crto | Method::Lcct => Some(agent_for(wf, &spec)?),
    };
    let iterations = match wf.method {
        Method::Lcct => 0,
        Method::Lgc | Method::Crto => wf.lqr.iterations,
    };
    let model = Arc::new(Model::from_xml(&wf.task.scene).map_err(RunError::from)?);
    let sampler =
        Sampler::new(model, spec.clone(), wf.seed, wf.run.threads).map_err(RunError::from)?;

    // The start and the goal are fixed for the run (one object position).
    let start = sampler.env().reset(wf.seed);
    let cost = task_cost(&cost_weights(wf), start.goal, spec.goal_axis);

    let (dir, lgc, resumed_after, offset_s) = match &options.resume {
        Some(root) => {
            let (k, checkpoint): (usize, Checkpoint) =
                artifacts::latest_checkpoint(root).map_err(RunError::from)?;
            let previous: Option<RunSummary> = artifacts::read_json(&root.join(SUMMARY_FILE)).ok();
            let dir = RunDir::reopen(root, k).map_err(RunError::from)?;
            (
                dir,
                checkpoint.lgc,
                Some(k),
                previous.map_or(0.0, |s| s.wall_s),
            )
        }
        None => {
            let out = options.out.clone().unwrap_or_else(|| wf.run.out.clone());
            let dir =
                RunDir::create(&out, &wf.name, wf.seed, &wf.to_toml()).map_err(RunError::from)?;
            let controller = initial_controller(
                wf.lqr.init,
                spec.horizon,
                wf.lqr.init_var,
                &state_of(&start),
            )?;
            (
                dir,
                Lgc::new(lgc_config(wf), controller, cost.clone()).map_err(RunError::from)?,
                None,
                0.0,
            )
        }
    };
    let run_dir = dir.root().display().to_string();
    let mut summary = RunSummary {
        name: wf.name.clone(),
        method: method.to_owned(),
        task: spec.name.clone(),
        seed: wf.seed,
        outcome: RunOutcome::Running,
        iterations_completed: resumed_after.unwrap_or(0),
        iterations_planned: iterations,
        final_success_rate: None,
        best_success_rate: None,
        final_goal_dist: None,
        final_reach_dist: None,
        first_iteration_at_target: None,
        wall_s: offset_s,
        run_dir: run_dir.clone(),
    };
    let mut tracker = Tracker::new(options.target_success, resumed_after.map(|_| dir.root()));
    let mut emitter = Emitter::new(dir, sink, offset_s);
    emitter
        .dir()
        .write_json(SUMMARY_FILE, &summary)
        .map_err(RunError::from)?;

    let result = (|| -> Result<LoopEnd, RunError> {
        emitter.emit(RunEventKind::RunStarted {
            name: wf.name.clone(),
            method: method.to_owned(),
            task: spec.name.clone(),
            seed: wf.seed,
            horizon: spec.horizon,
            iterations,
            samples: wf.lqr.samples,
            run_dir: run_dir.clone(),
            resumed_after,
        })?;
        let mut lgc = lgc;
        let mut config = LoopConfig {
            iterations,
            samples: wf.lqr.samples,
            seed: wf.seed,
            cost,
            llm_prefix: None,
        };
        // The LLM phase runs once, before the first iteration (a resumed
        // run has its transitions in the optimiser's prior already).
        if let (Some(agent), None) = (agent.as_mut(), resumed_after) {
            let steps = match wf.method {
                Method::Lcct => spec.horizon,
                _ => wf.llm.steps,
            };
            let mut env = sampler.env();
            let Some(rollout) = run_llm_phase(
                &mut env,
                wf.seed,
                steps,
                agent.as_mut(),
                &mut emitter,
                control,
            )?
            else {
                return Ok(LoopEnd::Interrupted);
            };
            if wf.method == Method::Lcct {
                return Ok(LoopEnd::Completed {
                    evaluation: batch_stats(std::slice::from_ref(&rollout)),
                });
            }
            lgc.add_prior_transitions(&transitions(&rollout))?;
            let replays = (wf.lqr.prior_ratio * wf.lqr.samples as f64).round() as usize;
            config.llm_prefix = Some(LlmPrefix::new(&rollout, replays, wf.lqr.after_replay));
        }
        run_loop(
            &config,
            &sampler,
            &mut lgc,
            resumed_after.unwrap_or(0) + 1,
            &mut emitter,
            control,
            &mut |m| tracker.see(m),
        )
    })();

    summary.outcome = match &result {
        Ok(LoopEnd::Completed { .. }) => RunOutcome::Completed,
        Ok(LoopEnd::Interrupted) => RunOutcome::Interrupted,
        Err(e) => RunOutcome::Failed {
            message: e.to_string(),
        },
    };
    tracker.fill(&mut summary);
    if let Ok(LoopEnd::Completed { evaluation }) = &result {
        summary.final_success_rate = Some(evaluation.success_rate);
        summary.final_goal_dist = Some(evaluation.mean_final_goal_dist);
        summary.final_reach_dist = Some(evaluation.mean_final_reach_dist);
    }
    summary.wall_s = emitter.elapsed_s();
    emitter
        .dir()
        .write_json(SUMMARY_FILE, &summary)
        .map_err(RunError::from)?;
    emitter.emit(RunEventKind::RunFinished(summary.clone()))?;
    match result {
        Ok(_) => Ok(summary),
        Err(e) => Err(RunFailure::Failed {
            error: e,
            summary: Box::new(summary),
        }),
    }
}

/// The agent of the LLM phase: the workflow's provider behind the text
/// protocol (prompts, demos, memory, repairs).
fn agent_for(wf: &Workflow, spec: &TaskSpec) -> Result<Box<dyn StepAgent>, RunFailure> {
    let session = crate::llm::session(&wf.llm, &wf.prompts, spec).map_err(RunError::from)?;
    Ok(Box::new(LlmAgent(session)))
}

/// Why a run did not produce a summary of a finished run.
#[derive(Debug, thiserror::Error)]
pub enum RunFailure {
    #[error(transparent)]
    Unsupported(#[from] UnsupportedMethod),
    /// Before the run directory existed.
    #[error(transparent)]
    Setup(#[from] RunError),
    /// During the run; the summary on disk says `failed`.
    #[error("{error}")]
    Failed {
        error: RunError,
        summary: Box<RunSummary>,
    },
}

/// Follows the iterations for the summary (also across a resume).
struct Tracker {
    target: f64,
    completed: usize,
    last: Option<IterationMetrics>,
    best: Option<f64>,
    first_at_target: Option<usize>,
}

impl Tracker {
    fn new(target: f64, resumed: Option<&Path>) -> Tracker {
        let mut tracker = Tracker {
            target,
            completed: 0,
            last: None,
            best: None,
            first_at_target: None,
        };
        // A resumed run counts the iterations already in iterations.csv.
        if let Some(root) = resumed {
            for m in read_iterations(root) {
                tracker.see(&m);
            }
        }
        tracker
    }

    fn see(&mut self, m: &IterationMetrics) {
        self.completed = m.iteration;
        self.best = Some(
            self.best
                .map_or(m.success_rate, |b: f64| b.max(m.success_rate)),
        );
        if self.first_at_target.is_none() && m.success_rate >= self.target {
            self.first_at_target = Some(m.iteration);
        }
        self.last = Some(m.clone());
    }

    fn fill(&self, summary: &mut RunSummary) {
        summary.iterations_completed = self.completed;
        summary.best_success_rate = self.best;
        summary.first_iteration_at_target = self.first_at_target;
        if let Some(m) = &self.last {
            summary.final_success_rate = Some(m.success_rate);
            summary.final_goal_dist = Some(m.mean_final_goal_dist);
            summary.final_reach_dist = Some(m.mean_final_reach_dist);
        }
    }
}

/// The rows of a run's `iterations.csv` with their `timings.csv` times (a
/// missing or partial file reads as what it holds).
pub fn read_iterations(root: &Path) -> Vec<IterationMetrics> {
    let rows = |file: &str| -> Vec<Vec<f64>> {
        let Ok(mut reader) = csv::Reader::from_path(root.join(file)) else {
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
    let timings = rows(artifacts::TIMINGS_FILE);
    rows(artifacts::ITERATIONS_FILE)
        .iter()
        .filter_map(|row| {
            let t = timings.iter().find(|t| t.first() == row.first());
            IterationMetrics::from_rows(row, t.map(Vec::as_slice))
        })
        .collect()
}
