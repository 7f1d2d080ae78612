//! What both phases record: each transition in `memory.jsonl` and as a
//! `StepTaken` event, and each rollout's end, with its
//! [`EpisodeMetrics`], as `RolloutFinished`. The LLM phase records one
//! partial rollout step by step; the LQR loop records whole batches, in
//! rollout order (so the files do not depend on scheduling).

use nalgebra::DVector;
use serde::Serialize;

use super::RunError;
use super::emitter::Emitter;
use super::events::{Phase, RunEventKind};
use super::metrics::EpisodeMetrics;
use super::rollout::{Rollout, state_of};
use crate::lgc::{Cost, CostSum, SampleSet, Trajectory};
use crate::types::{Action, Feedback};

/// One transition of `memory.jsonl`.
#[derive(Debug, Serialize)]
pub struct Transition<'a> {
    pub phase: Phase,
    pub iteration: Option<usize>,
    pub rollout: usize,
    pub t: usize,
    pub x: &'a [f64],
    pub u: &'a [f64],
    pub x_next: &'a [f64],
    pub reward: f64,
    pub reach_dist: f64,
    pub goal_dist: f64,
    pub success: bool,
}

/// Where a step belongs: its phase, LQR row k (none for the LLM phase) and
/// rollout index.
#[derive(Debug, Clone, Copy)]
pub struct StepOf {
    pub phase: Phase,
    pub iteration: Option<usize>,
    pub rollout: usize,
}

/// Records step `t` (0-based): `action` taken after `before`, giving `after`.
pub fn record_step(
    emitter: &mut Emitter,
    of: StepOf,
    t: usize,
    before: &Feedback,
    action: &Action,
    after: &Feedback,
) -> Result<(), RunError> {
    let (x, x_next) = (state_of(before), state_of(after));
    emitter.memory(&Transition {
        phase: of.phase,
        iteration: of.iteration,
        rollout: of.rollout,
        t,
        x: &x,
        u: action,
        x_next: &x_next,
        reward: after.reward,
        reach_dist: after.reach_dist,
        goal_dist: after.goal_dist,
        success: after.success,
    })?;
    if of.phase == Phase::Llm {
        // An LLM step costs seconds: its transition is on disk at once.
        emitter.flush_memory()?;
    }
    emitter.emit(RunEventKind::StepTaken {
        phase: of.phase,
        iteration: of.iteration,
        rollout: of.rollout,
        step: t + 1,
        action: *action,
        reward: after.reward,
        reach_dist: after.reach_dist,
        goal_dist: after.goal_dist,
        success: after.success,
        clearance: after.clearance,
    })
}

/// Records the end of a rollout with its cost (NaN when it has none).
pub fn record_rollout(
    emitter: &mut Emitter,
    of: StepOf,
    rollout: &Rollout,
    cost: f64,
) -> Result<(), RunError> {
    let m = EpisodeMetrics::of(rollout);
    emitter.emit(RunEventKind::RolloutFinished {
        phase: of.phase,
        iteration: of.iteration,
        rollout: of.rollout,
        success_any: m.success_any,
        success_last: m.success_last,
        first_success_step: m.first_success_step,
        goal_dist_last: m.goal_dist_last,
        goal_dist_min: m.goal_dist_min,
        reach_dist_last: m.reach_dist_last,
        reach_dist_min: m.reach_dist_min,
        cost,
    })?;
    emitter.flush_memory()
}

/// Records a batch: every transition in memory, every step and rollout as
/// events, in rollout order.
pub fn record_batch(
    emitter: &mut Emitter,
    phase: Phase,
    iteration: Option<usize>,
    rollouts: &[Rollout],
    costs: &[f64],
) -> Result<(), RunError> {
    for (index, rollout) in rollouts.iter().enumerate() {
        let of = StepOf {
            phase,
            iteration,
            rollout: index,
        };
        for (t, action) in rollout.actions.iter().enumerate() {
            let (before, after) = (&rollout.feedback[t], &rollout.feedback[t + 1]);
            record_step(emitter, of, t, before, action, after)?;
        }
        let cost = costs.get(index).copied().unwrap_or(f64::NAN);
        record_rollout(emitter, of, rollout, cost)?;
    }
    Ok(())
}

/// The rollouts as the optimiser's samples.
pub fn sample_set(rollouts: &[Rollout]) -> Result<SampleSet, RunError> {
    let trajectories = rollouts
        .iter()
        .map(|r| {
            Trajectory::new(
                r.states().map(|x| DVector::from_column_slice(&x)).collect(),
                r.actions
                    .iter()
                    .map(|u| DVector::from_column_slice(u))
                    .collect(),
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(SampleSet::new(trajectories)?)
}

/// Each sample's cost summed over the horizon.
pub fn trajectory_costs(cost: &CostSum, samples: &SampleSet) -> Vec<f64> {
    samples
        .trajectories()
        .iter()
        .map(|traj| cost.evaluate(traj).iter().map(|c| c.l).sum())
        .collect()
}
