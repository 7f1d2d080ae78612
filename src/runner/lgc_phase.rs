//! The LQR loop: sample N rollouts of the linear-Gaussian controller, record
//! them, improve the controller by one LGC iteration, checkpoint, repeat.
//!
//! One iteration `i` (1-based): the controller of iteration `i - 1` draws
//! the N rollouts (their success rate and distances are iteration `i`'s
//! metrics), then `Lgc::iterate` fits the dynamics to them and returns the
//! next controller. After the last iteration the final controller is
//! evaluated on N more rollouts.

use super::control::Control;
use std::time::Instant;

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use super::RunError;
use super::emitter::Emitter;
use super::events::{IterationMetrics, Phase, RunEventKind};
use super::llm_phase::{LlmPrefix, ReplayThen};
use super::rollout::{ACTION_DIM, Policy, Rollout, Sampler, State, noise_seed, state_of};
use crate::lgc::{Cost, CostSum, Lgc, LgcError, LinearGaussianController, SampleSet, Trajectory};
use crate::sim::Action;

/// A linear-Gaussian controller as a rollout policy.
pub struct LgcPolicy<'a>(pub &'a LinearGaussianController);

impl Policy for LgcPolicy<'_> {
    fn act(&self, t: usize, x: &State, noise: &[f64; ACTION_DIM]) -> Action {
        let u = self.0.act(
            t,
            &DVector::from_column_slice(x),
            &DVector::from_column_slice(noise),
        );
        [u[0], u[1], u[2], u[3]]
    }
}

/// What `--resume` restores: the optimiser after a completed iteration.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Iterations completed (1-based number of the last one).
    pub iteration: usize,
    pub lgc: Lgc,
}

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

/// Aggregates of a batch of rollouts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchStats {
    pub success_rate: f64,
    pub mean_final_reach_dist: f64,
    pub mean_final_goal_dist: f64,
}

pub fn batch_stats(rollouts: &[Rollout]) -> BatchStats {
    let n = rollouts.len().max(1) as f64;
    BatchStats {
        success_rate: rollouts
            .iter()
            .filter(|r| r.first_success_step().is_some())
            .count() as f64
            / n,
        mean_final_reach_dist: rollouts.iter().map(|r| r.last().reach_dist).sum::<f64>() / n,
        mean_final_goal_dist: rollouts.iter().map(|r| r.last().goal_dist).sum::<f64>() / n,
    }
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

/// Records a batch: every transition in memory, every step and rollout as
/// events, in rollout order (so the files do not depend on scheduling).
pub fn record_batch(
    emitter: &mut Emitter,
    phase: Phase,
    iteration: Option<usize>,
    rollouts: &[Rollout],
    costs: &[f64],
) -> Result<(), RunError> {
    for (index, rollout) in rollouts.iter().enumerate() {
        for (t, action) in rollout.actions.iter().enumerate() {
            let (before, after) = (&rollout.feedback[t], &rollout.feedback[t + 1]);
            let (x, x_next) = (state_of(before), state_of(after));
            emitter.memory(&Transition {
                phase,
                iteration,
                rollout: index,
                t,
                x: &x,
                u: action,
                x_next: &x_next,
                reward: after.reward,
                reach_dist: after.reach_dist,
                goal_dist: after.goal_dist,
                success: after.success,
            })?;
            emitter.emit(RunEventKind::StepTaken {
                phase,
                iteration,
                rollout: index,
                step: t + 1,
                action: *action,
                reward: after.reward,
                reach_dist: after.reach_dist,
                goal_dist: after.goal_dist,
                success: after.success,
            })?;
        }
        let last = rollout.last();
        emitter.emit(RunEventKind::RolloutFinished {
            phase,
            iteration,
            rollout: index,
            success: rollout.first_success_step().is_some(),
            first_success_step: rollout.first_success_step(),
            final_reach_dist: last.reach_dist,
            final_goal_dist: last.goal_dist,
            cost: costs.get(index).copied().unwrap_or(f64::NAN),
        })?;
    }
    Ok(())
}

/// Settings of the loop that are not the optimiser's.
#[derive(Debug, Clone)]
pub struct LoopConfig {
    pub iterations: usize,
    pub samples: usize,
    pub seed: u64,
    /// The task cost the optimiser minimises (to report each rollout's).
    pub cost: CostSum,
    /// CRTO: the LLM phase's actions, replayed at the start of this many of
    /// the first iteration's rollouts.
    pub llm_prefix: Option<LlmPrefix>,
}

/// Each sample's cost summed over the horizon.
pub fn trajectory_costs(cost: &CostSum, samples: &SampleSet) -> Vec<f64> {
    samples
        .trajectories()
        .iter()
        .map(|traj| cost.evaluate(traj).iter().map(|c| c.l).sum())
        .collect()
}

/// How the loop ended.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopEnd {
    Completed { evaluation: BatchStats },
    Interrupted,
}

/// Runs iterations `first ..= iterations` (1-based; `first` is 1, or the
/// iteration after a resumed run's checkpoint).
#[allow(clippy::too_many_arguments)]
pub fn run_loop(
    config: &LoopConfig,
    sampler: &Sampler,
    lgc: &mut Lgc,
    first: usize,
    emitter: &mut Emitter,
    control: &Control,
    on_iteration: &mut dyn FnMut(&IterationMetrics),
) -> Result<LoopEnd, RunError> {
    let cost = &config.cost;
    for iteration in first..=config.iterations {
        if control.checkpoint() {
            return Ok(LoopEnd::Interrupted);
        }
        let clock = Instant::now();
        let seeds: Vec<u64> = (0..config.samples)
            .map(|n| noise_seed(config.seed, iteration, n))
            .collect();
        let controller = LgcPolicy(lgc.controller());
        let replay = config.llm_prefix.as_ref().map(|prefix| ReplayThen {
            prefix,
            controller: lgc.controller(),
        });
        let replays = match (&config.llm_prefix, iteration) {
            (Some(prefix), 1) => prefix.replays,
            _ => 0,
        };
        let policies: Vec<&dyn Policy> = (0..config.samples)
            .map(|n| match &replay {
                Some(replay) if n < replays => replay as &dyn Policy,
                _ => &controller as &dyn Policy,
            })
            .collect();
        let batch = sampler.sample_each(&policies, &seeds, control)?;
        let Some(rollouts) = batch.into_iter().collect::<Option<Vec<_>>>() else {
            return Ok(LoopEnd::Interrupted);
        };
        let simulate_s = clock.elapsed().as_secs_f64();
        let samples = sample_set(&rollouts)?;
        let costs = trajectory_costs(cost, &samples);
        record_batch(emitter, Phase::Lqr, Some(iteration), &rollouts, &costs)?;
        let stats = batch_stats(&rollouts);
        let clock = Instant::now();
        let metrics = match lgc.iterate(&samples) {
            Ok(report) => {
                let timings = report.timings;
                IterationMetrics {
                    iteration,
                    mean_final_reach_dist: stats.mean_final_reach_dist,
                    mean_final_goal_dist: stats.mean_final_goal_dist,
                    success_rate: stats.success_rate,
                    sample_cost: report.sample_cost,
                    expected_cost: report.expected_cost,
                    eta: report.eta,
                    kl: report.kl,
                    kl_target: report.kl_target,
                    step_mult: report.step_mult,
                    simulate_s,
                    fit_s: (timings.gmm + timings.dynamics).as_secs_f64(),
                    optimize_s: (timings.cost + timings.eta_search).as_secs_f64(),
                    skipped: None,
                }
            }
            // Numerical trouble in the update is expected with poor data
            // (e.g. identical replayed LLM steps): `iterate` leaves the
            // optimiser as it was, so keep the controller and sample again.
            Err(
                e @ (LgcError::EtaLimit { .. }
                | LgcError::NotPositiveDefinite { .. }
                | LgcError::NonFiniteDynamics { .. }),
            ) => IterationMetrics {
                iteration,
                mean_final_reach_dist: stats.mean_final_reach_dist,
                mean_final_goal_dist: stats.mean_final_goal_dist,
                success_rate: stats.success_rate,
                sample_cost: costs.iter().sum::<f64>() / costs.len().max(1) as f64,
                expected_cost: f64::NAN,
                eta: f64::NAN,
                kl: f64::NAN,
                kl_target: f64::NAN,
                step_mult: lgc.step_mult(),
                simulate_s,
                fit_s: clock.elapsed().as_secs_f64(),
                optimize_s: 0.0,
                skipped: Some(format!(
                    "the update failed and the controller was kept: {e}"
                )),
            },
            Err(e) => return Err(e.into()),
        };
        emitter.checkpoint(
            iteration,
            &Checkpoint {
                iteration,
                lgc: lgc.clone(),
            },
            lgc.controller(),
        )?;
        emitter.iteration(&metrics)?;
        on_iteration(&metrics);
    }
    // Evaluate the final controller on fresh noise.
    let seeds: Vec<u64> = (0..config.samples)
        .map(|n| noise_seed(config.seed, config.iterations + 1, n))
        .collect();
    let batch = sampler.sample(&LgcPolicy(lgc.controller()), &seeds, control)?;
    let Some(rollouts) = batch.into_iter().collect::<Option<Vec<_>>>() else {
        return Ok(LoopEnd::Interrupted);
    };
    let samples = sample_set(&rollouts)?;
    let costs = trajectory_costs(cost, &samples);
    record_batch(emitter, Phase::Lqr, None, &rollouts, &costs)?;
    Ok(LoopEnd::Completed {
        evaluation: batch_stats(&rollouts),
    })
}
