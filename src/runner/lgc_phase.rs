//! The LQR loop, counted in updates (see [`super::metrics`]): row k is a
//! batch of N fresh rollouts of the controller after k updates. Rows
//! 0..N-1 (N = `lqr.iterations`) are each followed by the optimiser's
//! update fitted to them ([`TrajectoryOptimizer::update`], KL-LQR's
//! `Lgc::iterate`) and a checkpoint; row N is the final controller's
//! evaluation, with no update after it. Row 0 is drawn before any update
//! (with CRTO: the LLM phase's replays, then exploration).
//!
//! Row k's noise is `noise_seed(seed, k + 1, n)`.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::RunError;
use super::artifacts::FileLengths;
use super::control::Control;
use super::crto::{LlmPrefix, ReplayThen};
use super::emitter::Emitter;
use super::events::{IterationMetrics, Phase};
use super::failpoint::failpoint;
use super::metrics::BatchMetrics;
use super::optimizer::{LgcPolicy, TrajectoryOptimizer};
use super::record::{record_batch, sample_set, trajectory_costs};
use super::rollout::{Policy, Sampler, noise_seed};
use crate::lgc::{CostSum, Lgc, LgcError};

/// What `--resume` restores: the optimiser after row `iteration`'s update
/// (the resumed run continues at row `iteration + 1`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "O: TrajectoryOptimizer")]
pub struct Checkpoint<O = Lgc> {
    /// The row k whose update the optimiser holds.
    pub iteration: usize,
    /// The optimiser's whole state (the key is `lgc` in the files).
    #[serde(rename = "lgc")]
    pub optimizer: O,
    /// The append-only files' lengths when this checkpoint was taken
    /// (absent in checkpoints of older crto builds).
    #[serde(default)]
    pub files: Option<FileLengths>,
}

/// Settings of the loop that are not the optimiser's.
#[derive(Debug, Clone)]
pub struct LoopConfig {
    pub iterations: usize,
    pub samples: usize,
    /// Rollouts of the last row, the final controller's evaluation.
    pub eval_samples: usize,
    pub seed: u64,
    /// The task cost the optimiser minimises (to report each rollout's).
    pub cost: CostSum,
    /// CRTO: the LLM phase's actions, replayed at the start of this many of
    /// row 0's rollouts.
    pub llm_prefix: Option<LlmPrefix>,
}

/// How the loop ended.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopEnd {
    Completed { evaluation: BatchMetrics },
    Interrupted,
}

/// Runs rows `first ..= iterations` (`first` is 0, or the row after a
/// resumed run's checkpoint).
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
    let mut evaluation = None;
    for iteration in first..=config.iterations {
        if control.checkpoint() {
            return Ok(LoopEnd::Interrupted);
        }
        let clock = Instant::now();
        let samples = if iteration == config.iterations {
            config.eval_samples
        } else {
            config.samples
        };
        let seeds: Vec<u64> = (0..samples)
            .map(|n| noise_seed(config.seed, iteration + 1, n))
            .collect();
        let controller = LgcPolicy(lgc.controller());
        let replay = config.llm_prefix.as_ref().map(|prefix| ReplayThen {
            prefix,
            controller: lgc.controller(),
        });
        let replays = match (&config.llm_prefix, iteration) {
            (Some(prefix), 0) => prefix.replays,
            _ => 0,
        };
        let policies: Vec<&dyn Policy> = (0..samples)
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
        failpoint("after-batch", iteration);
        let batch = BatchMetrics::of(&rollouts);
        let row = |sample_cost: f64, fit_s: f64, optimize_s: f64| IterationMetrics {
            iteration,
            success_any: batch.success_any,
            success_last: batch.success_last,
            goal_dist_last: batch.goal_dist_last,
            goal_dist_min: batch.goal_dist_min,
            reach_dist_last: batch.reach_dist_last,
            reach_dist_min: batch.reach_dist_min,
            collision_rate: batch.collision_rate,
            path_length: batch.path_length,
            sample_cost,
            expected_cost: f64::NAN,
            eta: f64::NAN,
            kl: f64::NAN,
            kl_target: f64::NAN,
            step_mult: f64::NAN,
            simulate_s,
            fit_s,
            optimize_s,
            skipped: None,
        };
        let mean_cost = costs.iter().sum::<f64>() / costs.len().max(1) as f64;
        if iteration == config.iterations {
            // The final controller's evaluation: no update after it.
            let metrics = row(mean_cost, 0.0, 0.0);
            emitter.iteration(&metrics)?;
            on_iteration(&metrics);
            evaluation = Some(batch);
            break;
        }
        let clock = Instant::now();
        let metrics = match sampler.install(|| lgc.update(&samples)) {
            Ok(update) => IterationMetrics {
                expected_cost: update.expected_cost,
                eta: update.eta,
                kl: update.kl,
                kl_target: update.kl_target,
                step_mult: update.step_mult,
                ..row(update.sample_cost, update.fit_s, update.optimize_s)
            },
            // Numerical trouble in the update is expected with poor data
            // (e.g. identical replayed LLM steps): `iterate` leaves the
            // optimiser as it was, so keep the controller and sample again.
            Err(
                e @ (LgcError::EtaLimit { .. }
                | LgcError::NotPositiveDefinite { .. }
                | LgcError::NonFiniteDynamics { .. }),
            ) => IterationMetrics {
                step_mult: lgc.step_mult(),
                skipped: Some(format!(
                    "the update failed and the controller was kept: {e}"
                )),
                ..row(mean_cost, clock.elapsed().as_secs_f64(), 0.0)
            },
            Err(e) => return Err(e.into()),
        };
        // The commit order (see `artifacts`): the row, then the checkpoint
        // with every file's length. A kill before the checkpoint's rename
        // resumes from the previous one, which cuts this iteration's lines
        // off and writes them again.
        emitter.iteration(&metrics)?;
        failpoint("before-checkpoint", iteration);
        let files = Some(emitter.lengths()?);
        emitter.checkpoint(
            iteration,
            &Checkpoint {
                iteration,
                optimizer: lgc.clone(),
                files,
            },
            lgc.controller(),
        )?;
        failpoint("after-checkpoint", iteration);
        on_iteration(&metrics);
    }
    Ok(match evaluation {
        Some(evaluation) => LoopEnd::Completed { evaluation },
        None => LoopEnd::Interrupted,
    })
}
