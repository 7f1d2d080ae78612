//! One run of a workflow, start to finish: plan the method, open the run
//! directory, build the task, the cost and the optimiser, run the plan's
//! phases, write the summary. Methods (see [`MethodPlan`]): `lgc` (the LQR
//! loop from the initial controller), `crto` (the LLM phase, then the loop
//! seeded with it) and `lcct` (the LLM phase over the whole horizon).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::agent::{LlmAgent, llm_agent};
use super::artifacts::{RunDir, SUMMARY_FILE};
use super::control::Control;
use super::crto::seed_optimizer;
use super::emitter::Emitter;
use super::error::{RunError, RunFailure};
use super::events::{EventSink, IterationMetrics, RunEventKind, RunOutcome, RunSummary};
use super::lgc_phase::{Checkpoint, LoopConfig, LoopEnd, run_loop};
use super::line_file::Form;
use super::llm_phase::run_llm_phase;
use super::metrics::BatchMetrics;
use super::optimizer::TrajectoryOptimizer;
use super::plan::{MethodPlan, initial_controller, task_spec};
use super::provenance::{Start, record_end, record_start};
use super::rollout::{Sampler, state_of};
use super::run_files::RunFiles;
use super::task_cost::task_cost;
use crate::lgc::{CostSum, Lgc};
use crate::sim::Model;
use crate::workflow::Workflow;

/// How to run, beside the workflow itself.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Root of the run directories (else the workflow's `run.out`).
    pub out: Option<PathBuf>,
    /// Continue this run directory from its last checkpoint.
    pub resume: Option<PathBuf>,
    /// The success rate that counts as solved in the summary.
    pub target_success: f64,
    /// The command line that started this process (for `run.json`).
    pub command_line: Vec<String>,
    /// A viewer's tap on the simulation (the terminal UI's scene panel).
    pub scene_tap: Option<Arc<crate::sim::SceneTap>>,
}

/// Runs a validated workflow: plans the method once ([`MethodPlan`]), opens
/// (or reopens, for `--resume`) the run directory, runs the plan's phases
/// and writes the summary. Errors before the run directory exists are
/// returned; errors after it are written into the summary and returned too.
pub fn run_workflow(
    wf: &Workflow,
    options: &RunOptions,
    sink: &mut dyn EventSink,
    control: &Control,
) -> Result<RunSummary, RunFailure> {
    let spec = task_spec(wf);
    let plan = MethodPlan::of(wf, &spec);
    let agent = match plan.llm_steps {
        Some(_) => Some(
            llm_agent(&wf.llm, &wf.prompts, &spec, control.stop_flag()).map_err(RunError::from)?,
        ),
        None => None,
    };
    let model = Arc::new(Model::from_xml(&wf.task.scene).map_err(RunError::from)?);
    let sampler = Sampler::new(model, spec.clone(), wf.seed, wf.run.threads)
        .map_err(RunError::from)?
        .with_tap(options.scene_tap.clone());

    // The start and the goal are fixed for the run (one object position).
    let mut env = sampler.env();
    let start = env.reset(wf.seed);
    env.check_start(&start).map_err(RunError::from)?;
    let cost = task_cost(&wf.cost, start.goal, spec.goal_axis, &env.obstacle_boxes());

    let (dir, lgc, resumed_after, offset_s) = match &options.resume {
        Some(root) => {
            let files = RunFiles::new(root);
            let (k, checkpoint): (usize, Checkpoint) =
                files.latest_checkpoint().map_err(RunError::from)?;
            let previous = files.summary().ok();
            // Rows 0..=k are done; the run continues at row k + 1.
            let dir =
                RunDir::reopen(root, k + 1, checkpoint.files.as_ref()).map_err(RunError::from)?;
            (
                dir,
                checkpoint.optimizer,
                Some(k),
                previous.map_or(0.0, |s| s.wall_s),
            )
        }
        None => {
            let out = options.out.clone().unwrap_or_else(|| wf.run.out.clone());
            let dir = RunDir::create(&out, &wf.name, wf.seed, &wf.to_toml(), memory_form(&wf.run))
                .map_err(RunError::from)?;
            let controller = initial_controller(
                wf.lqr.init,
                spec.horizon,
                wf.lqr.init_var,
                &state_of(&start),
            )?;
            let config = wf.lqr.lgc_config(wf.seed);
            (
                dir,
                Lgc::new(config, controller, cost.clone()).map_err(RunError::from)?,
                None,
                0.0,
            )
        }
    };
    let run_dir = dir.root().display().to_string();
    // Detached when run_workflow returns, however it returns.
    let _log = crate::log::attach(dir.root())
        .map_err(|e| {
            let log = dir.root().join(crate::log::LOG_FILE);
            tracing::warn!("cannot write {}: {e}", log.display());
        })
        .ok();
    let mut summary = RunSummary {
        name: wf.name.clone(),
        method: wf.method,
        task: spec.name.clone(),
        seed: wf.seed,
        outcome: RunOutcome::Running,
        iterations_completed: resumed_after.unwrap_or(0),
        iterations_planned: plan.iterations,
        final_success_any: None,
        final_success_last: None,
        final_goal_dist_last: None,
        final_goal_dist_min: None,
        final_reach_dist_last: None,
        final_reach_dist_min: None,
        final_collision_rate: None,
        final_path_length: None,
        best_success_any: None,
        updates_to_target: None,
        wall_s: offset_s,
        run_dir: run_dir.clone(),
    };
    let mut tracker = Tracker::new(
        options.target_success,
        plan.iterations,
        resumed_after.map(|_| dir.root()),
    );
    let mut emitter = Emitter::new(dir, sink, offset_s);
    emitter
        .dir()
        .write_json(SUMMARY_FILE, &summary)
        .map_err(RunError::from)?;

    let start = Start::now(
        wf,
        &options.command_line,
        resumed_after,
        sampler.threads(),
        plan.llm_steps.is_some() && resumed_after.is_none(),
    );
    tracing::debug!(
        "crto {} ({}), MuJoCo {}, {} threads on {} ({}); command line: {}",
        start.crto_version,
        start.git_commit,
        start.mujoco_version,
        start.threads,
        start.host,
        start.os,
        start.command_line.join(" ")
    );
    let mut provenance = record_start(emitter.dir(), start).map_err(RunError::from)?;

    let started = RunEventKind::RunStarted {
        name: wf.name.clone(),
        method: wf.method,
        provider: plan.llm_steps.map(|_| wf.llm.provider),
        model: plan.llm_steps.map(|_| wf.llm.model.clone()),
        task: spec.name.clone(),
        seed: wf.seed,
        horizon: spec.horizon,
        iterations: plan.iterations,
        samples: wf.lqr.samples,
        run_dir: run_dir.clone(),
        resumed_after,
        llm_steps: plan.llm_steps.filter(|_| resumed_after.is_none()),
    };
    let phases = Phases {
        wf,
        plan,
        sampler: &sampler,
        control,
        resumed_after,
    };
    let result = emitter
        .emit(started)
        .and_then(|()| phases.run(agent, lgc, cost, &mut emitter, &mut |m| tracker.see(m)));

    if let Err(e) = &result {
        tracing::error!("the run failed: {e}");
    }
    summary.outcome = match &result {
        Ok(LoopEnd::Completed { .. }) => RunOutcome::Completed,
        Ok(LoopEnd::Interrupted) => RunOutcome::Interrupted,
        Err(e) => RunOutcome::Failed {
            message: e.to_string(),
        },
    };
    tracker.fill(&mut summary);
    if let Ok(LoopEnd::Completed { evaluation }) = &result {
        set_final(&mut summary, evaluation);
    }
    summary.wall_s = emitter.elapsed_s();
    let recorded = emitter
        .dir()
        .write_json(SUMMARY_FILE, &summary)
        .and_then(|()| record_end(emitter.dir(), &mut provenance, summary.outcome.label()))
        .map_err(RunError::from)
        .and_then(|()| emitter.emit(RunEventKind::RunFinished(summary.clone())));
    match (result, recorded) {
        (Ok(_), Ok(())) => Ok(summary),
        (Ok(_), Err(e)) => Err(e.into()),
        // The error that stopped the run is the one to report, not a
        // later one from recording it (a full disk fails both).
        (Err(e), Ok(())) => Err(RunFailure::Failed {
            error: e,
            summary: Box::new(summary),
        }),
        (Err(e), Err(also)) => {
            tracing::warn!("the run's end could not be recorded either: {also}");
            Err(RunFailure::Failed {
                error: e,
                summary: Box::new(summary),
            })
        }
    }
}

/// The phases of one run, as its [`MethodPlan`] says.
struct Phases<'a> {
    wf: &'a Workflow,
    plan: MethodPlan,
    sampler: &'a Sampler,
    control: &'a Control,
    /// The row whose checkpoint a resumed run continues after.
    resumed_after: Option<usize>,
}

impl Phases<'_> {
    /// The LLM phase (once, before row 0: a resumed run has
    /// its transitions in the optimiser's prior already), then the loop.
    fn run<O: TrajectoryOptimizer>(
        &self,
        agent: Option<LlmAgent>,
        mut optimizer: O,
        cost: CostSum,
        emitter: &mut Emitter,
        on_iteration: &mut dyn FnMut(&IterationMetrics),
    ) -> Result<LoopEnd, RunError> {
        let (wf, plan) = (self.wf, self.plan);
        let mut config = LoopConfig {
            iterations: plan.iterations,
            samples: wf.lqr.samples,
            eval_samples: match wf.lqr.eval_samples {
                0 => wf.lqr.samples,
                n => n,
            },
            seed: wf.seed,
            cost,
            llm_prefix: None,
        };
        if let (Some(steps), Some(mut agent), None) = (plan.llm_steps, agent, self.resumed_after) {
            let mut env = self.sampler.env();
            let tap = self.sampler.tap();
            let phase = run_llm_phase(
                &mut env,
                tap,
                wf.seed,
                steps,
                &mut agent,
                emitter,
                self.control,
            )?;
            let Some(rollout) = phase else {
                return Ok(LoopEnd::Interrupted);
            };
            if !plan.lqr {
                return Ok(LoopEnd::Completed {
                    evaluation: BatchMetrics::of(std::slice::from_ref(&rollout)),
                });
            }
            config.llm_prefix = Some(seed_optimizer(
                &mut optimizer,
                &rollout,
                &wf.lqr,
                wf.lqr.samples,
            )?);
        }
        let first = self.resumed_after.map_or(0, |k| k + 1);
        run_loop(
            &config,
            self.sampler,
            &mut optimizer,
            first,
            emitter,
            self.control,
            on_iteration,
        )
    }
}

/// The summary's `final_*`: the final controller's evaluation.
fn set_final(summary: &mut RunSummary, m: &BatchMetrics) {
    summary.final_success_any = Some(m.success_any);
    summary.final_success_last = Some(m.success_last);
    summary.final_goal_dist_last = Some(m.goal_dist_last);
    summary.final_goal_dist_min = Some(m.goal_dist_min);
    summary.final_reach_dist_last = Some(m.reach_dist_last);
    summary.final_reach_dist_min = Some(m.reach_dist_min);
    summary.final_collision_rate = Some(m.collision_rate);
    summary.final_path_length = Some(m.path_length);
}

/// Follows the rows for the summary (also across a resume).
struct Tracker {
    target: f64,
    /// The last row's k (the final controller's evaluation).
    last_row: usize,
    completed: usize,
    evaluation: Option<BatchMetrics>,
    best: Option<f64>,
    updates_to_target: Option<usize>,
}

impl Tracker {
    fn new(target: f64, last_row: usize, resumed: Option<&Path>) -> Tracker {
        let mut tracker = Tracker {
            target,
            last_row,
            completed: 0,
            evaluation: None,
            best: None,
            updates_to_target: None,
        };
        // A resumed run counts the rows already in iterations.csv.
        if let Some(root) = resumed {
            for m in RunFiles::new(root).iterations() {
                tracker.see(&m);
            }
        }
        tracker
    }

    fn see(&mut self, m: &IterationMetrics) {
        self.completed = m.iteration;
        if m.iteration == self.last_row {
            self.evaluation = Some(m.batch());
        }
        // Row 0 is before any update: it counts for neither.
        if m.iteration == 0 {
            return;
        }
        self.best = Some(self.best.map_or(m.success_any, |b| b.max(m.success_any)));
        if self.updates_to_target.is_none() && m.success_any >= self.target {
            self.updates_to_target = Some(m.iteration);
        }
    }

    fn fill(&self, summary: &mut RunSummary) {
        summary.iterations_completed = self.completed;
        summary.best_success_any = self.best;
        summary.updates_to_target = self.updates_to_target;
        if let Some(m) = &self.evaluation {
            set_final(summary, m);
        }
    }
}

/// How `memory.jsonl` is written (`run.compress_memory`).
fn memory_form(run: &crate::workflow::RunConfig) -> Form {
    if run.compress_memory {
        Form::Zstd
    } else {
        Form::Plain
    }
}
