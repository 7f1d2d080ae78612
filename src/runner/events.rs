//! The typed event stream of a run.
//!
//! The runner emits every event once: it appends it to the run directory's
//! `events.jsonl` and hands it to a sink (the headless reporter, the terminal
//! UI). Consumers never touch runner state, so a slow one loses nothing.

use serde::{Deserialize, Serialize};

use super::metrics::BatchMetrics;
use crate::llm::Provider;
use crate::types::Clearance;
use crate::workflow::Method;

/// One event: when it happened (seconds since the run started) and what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEvent {
    pub elapsed_s: f64,
    pub event: RunEventKind,
}

/// Which part of a run a step belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// The LLM controls the arm (LCCT, and the first phase of CRTO).
    Llm,
    /// A rollout of the linear-Gaussian controller.
    Lqr,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum RunOutcome {
    /// Still going (or killed before it could say otherwise).
    Running,
    /// Every iteration ran.
    Completed,
    /// Stopped by the user (Ctrl-C, `q`) after the rollouts in flight.
    Interrupted,
    /// An error stopped the run; the run directory holds what was done.
    Failed { message: String },
}

impl RunOutcome {
    pub fn label(&self) -> &'static str {
        match self {
            RunOutcome::Running => "running",
            RunOutcome::Completed => "completed",
            RunOutcome::Interrupted => "interrupted",
            RunOutcome::Failed { .. } => "failed",
        }
    }
}

/// One row of the LQR loop (see [`super::metrics`]): row k is a batch of
/// fresh rollouts of the controller after k LGC updates, with the update
/// fitted to them (none on the last row, the final controller's
/// evaluation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationMetrics {
    /// k: the LGC updates behind the controller that drew this row's
    /// rollouts (0 = before any update; `lqr.iterations` = the final one).
    pub iteration: usize,
    /// Share of the rollouts solved after at least one step.
    pub success_any: f64,
    /// Share of the rollouts solved after the last step.
    pub success_last: f64,
    /// Means over the rollouts of goalDist and reachDist after the last
    /// step and at their smallest over the episode (m).
    pub goal_dist_last: f64,
    pub goal_dist_min: f64,
    pub reach_dist_last: f64,
    pub reach_dist_min: f64,
    /// Share of the rollouts in which the arm touched an obstacle (0 for a
    /// task without obstacles), and the mean TCP path length (m).
    #[serde(default)]
    pub collision_rate: f64,
    #[serde(default)]
    pub path_length: f64,
    /// Mean cost of the rollouts (eq. 11 summed over the horizon).
    pub sample_cost: f64,
    /// The optimiser's Laplace estimate of the new controller's cost (NaN
    /// where no update was fitted: the last row, a skipped update).
    #[serde(deserialize_with = "null_as_nan")]
    pub expected_cost: f64,
    /// KL multiplier found by the eta search.
    #[serde(deserialize_with = "null_as_nan")]
    pub eta: f64,
    /// KL between the new and the sampling controller, and its target.
    #[serde(deserialize_with = "null_as_nan")]
    pub kl: f64,
    #[serde(deserialize_with = "null_as_nan")]
    pub kl_target: f64,
    /// Step-size multiplier after adaptation (NaN on the last row).
    #[serde(deserialize_with = "null_as_nan")]
    pub step_mult: f64,
    /// Wall time of this row, split (s).
    pub simulate_s: f64,
    pub fit_s: f64,
    pub optimize_s: f64,
    /// Why the optimiser kept the previous controller after this row (a
    /// numerical failure of the update); the next row samples it again.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
}

impl IterationMetrics {
    /// The columns of `iterations.csv`: everything a seeded run reproduces
    /// exactly (wall times go to `timings.csv`, so two runs can be diffed).
    pub const CSV_HEADER: [&'static str; 15] = [
        "iteration",
        "success_any",
        "success_last",
        "goal_dist_last",
        "goal_dist_min",
        "reach_dist_last",
        "reach_dist_min",
        "sample_cost",
        "expected_cost",
        "eta",
        "kl",
        "kl_target",
        "step_mult",
        "collision_rate",
        "path_length",
    ];
    /// The columns of `iterations.csv` before `collision_rate` and
    /// `path_length` were added: such a file still reads.
    const OLD_CSV_COLUMNS: usize = 13;
    /// The columns of `timings.csv`.
    pub const TIMINGS_HEADER: [&'static str; 4] =
        ["iteration", "simulate_s", "fit_s", "optimize_s"];

    /// The row's batch metrics.
    pub fn batch(&self) -> BatchMetrics {
        BatchMetrics {
            success_any: self.success_any,
            success_last: self.success_last,
            goal_dist_last: self.goal_dist_last,
            goal_dist_min: self.goal_dist_min,
            reach_dist_last: self.reach_dist_last,
            reach_dist_min: self.reach_dist_min,
            collision_rate: self.collision_rate,
            path_length: self.path_length,
        }
    }

    pub fn csv_row(&self) -> [f64; 15] {
        [
            self.iteration as f64,
            self.success_any,
            self.success_last,
            self.goal_dist_last,
            self.goal_dist_min,
            self.reach_dist_last,
            self.reach_dist_min,
            self.sample_cost,
            self.expected_cost,
            self.eta,
            self.kl,
            self.kl_target,
            self.step_mult,
            self.collision_rate,
            self.path_length,
        ]
    }

    pub fn timings_row(&self) -> [f64; 4] {
        [
            self.iteration as f64,
            self.simulate_s,
            self.fit_s,
            self.optimize_s,
        ]
    }

    /// Rebuilds the metrics from the two CSV rows (timings may be missing).
    pub fn from_rows(row: &[f64], timings: Option<&[f64]>) -> Option<IterationMetrics> {
        if row.len() != Self::CSV_HEADER.len() && row.len() != Self::OLD_CSV_COLUMNS {
            return None;
        }
        let extra = |i: usize| row.get(i).copied().unwrap_or(0.0);
        let t = |i: usize| timings.and_then(|t| t.get(i).copied()).unwrap_or(0.0);
        Some(IterationMetrics {
            iteration: row[0] as usize,
            success_any: row[1],
            success_last: row[2],
            goal_dist_last: row[3],
            goal_dist_min: row[4],
            reach_dist_last: row[5],
            reach_dist_min: row[6],
            sample_cost: row[7],
            expected_cost: row[8],
            eta: row[9],
            kl: row[10],
            kl_target: row[11],
            step_mult: row[12],
            collision_rate: extra(13),
            path_length: extra(14),
            simulate_s: t(1),
            fit_s: t(2),
            optimize_s: t(3),
            skipped: None,
        })
    }
}

/// The final word of a run, also written as `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    pub name: String,
    pub method: Method,
    pub task: String,
    pub seed: u64,
    #[serde(flatten)]
    pub outcome: RunOutcome,
    /// The last row recorded (k, the updates behind it).
    pub iterations_completed: usize,
    /// `lqr.iterations`: the updates of a whole run (rows 0..=it).
    pub iterations_planned: usize,
    /// The final controller's evaluation (row `iterations_planned`; for
    /// LCCT its one rollout): none until that row exists.
    pub final_success_any: Option<f64>,
    pub final_success_last: Option<f64>,
    pub final_goal_dist_last: Option<f64>,
    pub final_goal_dist_min: Option<f64>,
    pub final_reach_dist_last: Option<f64>,
    pub final_reach_dist_min: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_collision_rate: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_path_length: Option<f64>,
    /// The highest `success_any` over rows k >= 1 (after an update).
    pub best_success_any: Option<f64>,
    /// The first row k >= 1 whose `success_any` reached the run's target
    /// (`--require-success`, else 0.9): the updates it took. Row 0 never
    /// counts.
    pub updates_to_target: Option<usize>,
    pub wall_s: f64,
    pub run_dir: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum RunEventKind {
    RunStarted {
        name: String,
        method: Method,
        /// The LLM provider, when the method has an LLM phase.
        #[serde(default)]
        provider: Option<Provider>,
        /// The LLM model, when the method has an LLM phase.
        #[serde(default)]
        model: Option<String>,
        task: String,
        seed: u64,
        horizon: usize,
        iterations: usize,
        samples: usize,
        run_dir: String,
        /// The row whose checkpoint a resumed run continues after.
        resumed_after: Option<usize>,
        /// The LLM phase's length in steps, when the method has one and
        /// runs it (not on a resumption).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        llm_steps: Option<usize>,
    },
    StepTaken {
        phase: Phase,
        /// The row k (none in the LLM phase).
        iteration: Option<usize>,
        rollout: usize,
        /// 1-based step within the rollout.
        step: usize,
        action: [f64; 4],
        reward: f64,
        reach_dist: f64,
        goal_dist: f64,
        success: bool,
        /// The arm's contact with the obstacles (tasks that have them).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        clearance: Option<Clearance>,
    },
    RolloutFinished {
        phase: Phase,
        iteration: Option<usize>,
        rollout: usize,
        success_any: bool,
        success_last: bool,
        first_success_step: Option<usize>,
        goal_dist_last: f64,
        goal_dist_min: f64,
        reach_dist_last: f64,
        reach_dist_min: f64,
        /// NaN (written as null) where there is none: the LLM phase's rollout.
        #[serde(deserialize_with = "null_as_nan")]
        cost: f64,
    },
    IterationFinished(IterationMetrics),
    /// One exchange with the LLM in the LLM phase: what was sent, what came
    /// back and how the reply was read.
    LlmReplied {
        /// 1-based LLM step.
        step: usize,
        /// 1-based attempt at this step (retries after a bad reply).
        attempt: usize,
        /// The feedback sent (the new part of the prompt).
        sent: String,
        /// The raw reply.
        reply: String,
        parse: ParseResult,
        latency_s: f64,
        prompt_tokens: u64,
        cached_tokens: u64,
        completion_tokens: u64,
    },
    RunFinished(RunSummary),
}

/// How an LLM reply was turned into an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParseResult {
    /// Parsed as it was.
    Ok,
    /// Parsed after a repair (stray text, missing bracket, ...).
    Repaired,
    /// Unreadable: a corrective turn follows.
    Rejected,
    /// Unreadable: the fallback action was used.
    Fallback,
    /// Parsed, with `count` components clipped to the action bounds.
    Clipped { count: usize },
}

impl ParseResult {
    /// The word the reporters show: ok, clipped N, repaired, rejected, fallback.
    pub fn label(&self) -> String {
        match self {
            ParseResult::Ok => "ok".to_owned(),
            ParseResult::Clipped { count } => format!("clipped {count}"),
            ParseResult::Repaired => "repaired".to_owned(),
            ParseResult::Rejected => "rejected".to_owned(),
            ParseResult::Fallback => "fallback".to_owned(),
        }
    }
}

/// JSON has no NaN: serde_json writes it as null, and this reads null back
/// as NaN (for values that do not exist, such as a skipped iteration's KL).
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Where events go besides the run directory.
pub trait EventSink {
    fn emit(&mut self, event: &RunEvent);
}

/// A sink that drops events (a run without a reporter).
pub struct NoSink;

impl EventSink for NoSink {
    fn emit(&mut self, _event: &RunEvent) {}
}

/// A sink that keeps every event (for tests and tools).
#[derive(Default)]
pub struct CollectSink(pub Vec<RunEvent>);

impl EventSink for CollectSink {
    fn emit(&mut self, event: &RunEvent) {
        self.0.push(event.clone());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_fields_are_written_as_null_and_read_back_as_nan() {
        let event = RunEvent {
            elapsed_s: 1.5,
            event: RunEventKind::RolloutFinished {
                phase: Phase::Llm,
                iteration: None,
                rollout: 0,
                success_any: false,
                success_last: false,
                first_success_step: None,
                goal_dist_last: 0.2,
                goal_dist_min: 0.15,
                reach_dist_last: 0.1,
                reach_dist_min: 0.05,
                cost: f64::NAN,
            },
        };
        let line = serde_json::to_string(&event).unwrap();
        assert!(line.contains("\"cost\":null"), "{line}");
        let back: RunEvent = serde_json::from_str(&line).unwrap();
        let RunEventKind::RolloutFinished { cost, .. } = back.event else {
            panic!("{back:?}");
        };
        assert!(cost.is_nan());
        // A finite value is untouched.
        let finite = line.replace("\"cost\":null", "\"cost\":-2.5");
        let back: RunEvent = serde_json::from_str(&finite).unwrap();
        assert!(matches!(back.event, RunEventKind::RolloutFinished { cost, .. } if cost == -2.5));
    }
}
