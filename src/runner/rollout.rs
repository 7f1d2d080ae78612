//! Rollouts: a policy driving the env for one episode, several in parallel.
//!
//! Each rollout resets the env with the run's seed (one object position per
//! run: the controller is local to one initial state, as in GPS's single
//! condition) and draws its exploration noise from its own seed, so results
//! do not depend on the number of threads or on scheduling.

use super::control::Control;
use std::sync::Arc;

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::sim::{Action, Env, Feedback, Model, SceneTap, SimError, TaskSpec};

/// Dimension of the optimiser's state.
pub const STATE_DIM: usize = 23;
/// Dimension of an action.
pub const ACTION_DIM: usize = 4;

/// The optimiser's state, built from one step's feedback:
///
/// | index  | meaning                                  |
/// |--------|------------------------------------------|
/// | 0..7   | arm joint angles right_j0..right_j6 (rad) |
/// | 7..14  | arm joint velocities (rad/s)             |
/// | 14..17 | TCP position (m)                         |
/// | 17..20 | object position (m)                      |
/// | 20..23 | the hand's mocap target (m)              |
///
/// The first 14 entries are the paper's state (what the LLM sees); the
/// positions make the cost's distances analytic in x. The mocap target makes
/// the state Markov: the action integrates into it (it can run ahead of a
/// hand that is blocked or held by friction), and without it the fitted
/// dynamics cannot tell a stuck hand from a free one.
pub type State = [f64; STATE_DIM];

/// Index of the TCP position in [`State`].
pub const TCP: usize = 14;
/// Index of the object position in [`State`].
pub const OBJECT: usize = 17;
/// Index of the hand's mocap target in [`State`].
pub const HAND_TARGET: usize = 20;

pub fn state_of(feedback: &Feedback) -> State {
    let mut x = [0.0; STATE_DIM];
    x[..7].copy_from_slice(&feedback.qpos);
    x[7..14].copy_from_slice(&feedback.qvel);
    x[TCP..TCP + 3].copy_from_slice(&feedback.tcp);
    x[OBJECT..OBJECT + 3].copy_from_slice(&feedback.object);
    x[HAND_TARGET..HAND_TARGET + 3].copy_from_slice(&feedback.hand_target);
    x
}

/// Anything that picks an action from the step, the state and a draw of
/// standard-normal noise.
pub trait Policy: Sync {
    fn act(&self, t: usize, x: &State, noise: &[f64; ACTION_DIM]) -> Action;
}

/// One episode: the feedback after reset and after each step, and the
/// actions applied (clipped to [-1, 1], as the env applies them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// `horizon + 1` entries: reset, then one per step.
    pub feedback: Vec<Feedback>,
    /// `horizon` entries.
    pub actions: Vec<Action>,
}

impl Rollout {
    pub fn horizon(&self) -> usize {
        self.actions.len()
    }

    /// The state before each action (`horizon` entries).
    pub fn states(&self) -> impl Iterator<Item = State> + '_ {
        self.feedback[..self.actions.len()].iter().map(state_of)
    }

    /// The first step (1-based) after which the task was solved.
    pub fn first_success_step(&self) -> Option<usize> {
        self.feedback
            .iter()
            .skip(1)
            .find(|f| f.success)
            .map(|f| f.step)
    }

    pub fn last(&self) -> &Feedback {
        self.feedback
            .last()
            .expect("a rollout holds its reset feedback")
    }
}

/// Runs rollouts of one task on a shared model, in parallel.
pub struct Sampler {
    model: Arc<Model>,
    spec: TaskSpec,
    env_seed: u64,
    pool: rayon::ThreadPool,
    /// A viewer's tap: the first rollout of each batch offers its states.
    tap: Option<Arc<SceneTap>>,
}

impl Sampler {
    /// `threads = 0` uses every core.
    pub fn new(
        model: Arc<Model>,
        spec: TaskSpec,
        env_seed: u64,
        threads: usize,
    ) -> Result<Sampler, SimError> {
        // Resolve the task's names once, so the workers' envs cannot fail.
        Env::new(model.clone(), spec.clone())?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("crto-rollout-{i}"))
            .build()
            .expect("a thread pool of the requested size can be built");
        Ok(Sampler {
            model,
            spec,
            env_seed,
            pool,
            tap: None,
        })
    }

    /// Lets a viewer watch: rollout 0 of each batch (and the LLM phase)
    /// offers its states to `tap`.
    pub fn with_tap(mut self, tap: Option<Arc<SceneTap>>) -> Sampler {
        self.tap = tap;
        self
    }

    pub fn tap(&self) -> Option<&SceneTap> {
        self.tap.as_deref()
    }

    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    pub fn horizon(&self) -> usize {
        self.spec.horizon
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Runs `work` on the rollout threads, so that the optimiser's parallel
    /// parts (GMM EM) use `run.threads` too, never more.
    pub fn install<R: Send>(&self, work: impl FnOnce() -> R + Send) -> R {
        self.pool.install(work)
    }

    /// A fresh env on the shared model (for a sequential phase such as the
    /// LLM's).
    pub fn env(&self) -> Env {
        Env::new(self.model.clone(), self.spec.clone()).expect("names resolved in Sampler::new")
    }

    pub fn env_seed(&self) -> u64 {
        self.env_seed
    }

    /// One rollout per noise seed, in order. A rollout not yet started when
    /// a stop is requested is skipped (`None`); those in flight finish. A
    /// pause holds the next rollouts until it is lifted.
    pub fn sample(
        &self,
        policy: &dyn Policy,
        noise_seeds: &[u64],
        control: &Control,
    ) -> Result<Vec<Option<Rollout>>, SimError> {
        let policies = vec![policy; noise_seeds.len()];
        self.sample_each(&policies, noise_seeds, control)
    }

    /// Like [`Sampler::sample`], with one policy per rollout.
    pub fn sample_each(
        &self,
        policies: &[&dyn Policy],
        noise_seeds: &[u64],
        control: &Control,
    ) -> Result<Vec<Option<Rollout>>, SimError> {
        assert_eq!(policies.len(), noise_seeds.len(), "one policy per rollout");
        self.pool.install(|| {
            noise_seeds
                .par_iter()
                .zip(policies.par_iter())
                .enumerate()
                .map_init(
                    || self.env(),
                    |env, (i, (&seed, &policy))| {
                        if control.checkpoint() {
                            return Ok(None);
                        }
                        let tap = if i == 0 { self.tap() } else { None };
                        rollout_watched(env, self.env_seed, policy, seed, tap).map(Some)
                    },
                )
                .collect()
        })
    }
}

/// One episode of `policy` with noise drawn from `noise_seed`.
pub fn rollout(
    env: &mut Env,
    env_seed: u64,
    policy: &dyn Policy,
    noise_seed: u64,
) -> Result<Rollout, SimError> {
    rollout_watched(env, env_seed, policy, noise_seed, None)
}

/// [`rollout`], offering each step's state to a viewer's tap.
fn rollout_watched(
    env: &mut Env,
    env_seed: u64,
    policy: &dyn Policy,
    noise_seed: u64,
    tap: Option<&SceneTap>,
) -> Result<Rollout, SimError> {
    let horizon = env.spec().horizon;
    let mut rng = Pcg64::seed_from_u64(noise_seed);
    let mut feedback = Vec::with_capacity(horizon + 1);
    let mut actions = Vec::with_capacity(horizon);
    feedback.push(env.reset(env_seed));
    if let Some(tap) = tap {
        tap.offer(env.data(), 0, horizon);
    }
    for t in 0..horizon {
        let noise: [f64; ACTION_DIM] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
        let x = state_of(&feedback[t]);
        let action = policy.act(t, &x, &noise).map(|a| a.clamp(-1.0, 1.0));
        feedback.push(env.step(action)?);
        actions.push(action);
        if let Some(tap) = tap {
            tap.offer(env.data(), t + 1, horizon);
        }
    }
    Ok(Rollout { feedback, actions })
}

/// A noise seed for rollout `index` of iteration `iteration` of a run.
pub fn noise_seed(run_seed: u64, iteration: usize, index: usize) -> u64 {
    // SplitMix64 of the three numbers: well spread, stable across versions.
    let mut z = run_seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((iteration as u64) << 32)
        .wrapping_add(index as u64);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
