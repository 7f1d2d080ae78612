//! The LQR loop: sample N rollouts of the linear-Gaussian controller, record
//! them, improve the controller by one optimiser update, checkpoint, repeat.
//!
//! One iteration `i` (1-based): the controller of iteration `i - 1` draws
//! the N rollouts (their success rate and distances are iteration `i`'s
//! metrics), then the optimiser ([`TrajectoryOptimizer::update`], KL-LQR's
//! `Lgc::iterate`) fits the dynamics to them and returns the next
//! controller. After the last iteration the final controller is evaluated
//! on N more rollouts.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::RunError;
use super::control::Control;
use super::crto::{LlmPrefix, ReplayThen};
use super::emitter::Emitter;
use super::events::{IterationMetrics, Phase};
use super::optimizer::{LgcPolicy, TrajectoryOptimizer};
use super::record::{BatchStats, batch_stats, record_batch, sample_set, trajectory_costs};
use super::rollout::{Policy, Sampler, noise_seed};
use crate::lgc::{CostSum, Lgc, LgcError};

/// What `--resume` restores: the optimiser after a completed iteration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "O: TrajectoryOptimizer")]
pub struct Checkpoint<O = Lgc> {
    /// Iterations completed (1-based number of the last one).
    pub iteration: usize,
    /// The optimiser's whole state (the key is `lgc` in the files).
    #[serde(rename = "lgc")]
    pub optimizer: O,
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

/// How the loop ended.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopEnd {
    Completed { evaluation: BatchStats },
    Interrupted,
}

/// Runs iterations `first ..= iterations` (1-based; `first` is 1, or the
/// iteration after a resumed run's checkpoint).
pub fn run_loop<O: TrajectoryOptimizer>(
    config: &LoopConfig,
    sampler: &Sampler,
    lgc: &mut O,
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
        let metrics = match lgc.update(&samples) {
            Ok(update) => IterationMetrics {
                iteration,
                mean_final_reach_dist: stats.mean_final_reach_dist,
                mean_final_goal_dist: stats.mean_final_goal_dist,
                success_rate: stats.success_rate,
                sample_cost: update.sample_cost,
                expected_cost: update.expected_cost,
                eta: update.eta,
                kl: update.kl,
                kl_target: update.kl_target,
                step_mult: update.step_mult,
                simulate_s,
                fit_s: update.fit_s,
                optimize_s: update.optimize_s,
                skipped: None,
            },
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
                optimizer: lgc.clone(),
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
