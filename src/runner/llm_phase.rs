//! The LLM phase (LCCT): an agent picks one action per step from the
//! latest feedback, for `steps` steps of one episode, and every transition
//! goes to memory (D_mem). CRTO then replays the agent's actions at the
//! start of a share of the first iteration's rollouts (`crto`), and feeds
//! D_mem to the dynamics prior.

use super::RunError;
use super::agent::StepAgent;
use super::control::Control;
use super::emitter::Emitter;
use super::events::Phase;
use super::record::{StepOf, record_rollout, record_step};
use super::rollout::Rollout;
use crate::llm::LlmError;
use crate::sim::{Env, SceneTap};

/// Runs the agent for `steps` steps from a reset with `seed`, recording each
/// transition in memory and as events. Returns the partial rollout.
pub fn run_llm_phase(
    env: &mut Env,
    tap: Option<&SceneTap>,
    seed: u64,
    steps: usize,
    agent: &mut dyn StepAgent,
    emitter: &mut Emitter,
    control: &Control,
) -> Result<Option<Rollout>, RunError> {
    let of = StepOf {
        phase: Phase::Llm,
        iteration: None,
        rollout: 0,
    };
    let mut feedback = vec![env.reset(seed)];
    let mut actions = Vec::with_capacity(steps);
    if let Some(tap) = tap {
        tap.show_now(env.data(), 0);
    }
    for t in 0..steps.min(env.spec().horizon) {
        if control.checkpoint() {
            return Ok(None);
        }
        let action = match agent.act(t, &feedback[t], emitter) {
            Ok(action) => action.map(|a| a.clamp(-1.0, 1.0)),
            // A stop cancelled the request in flight: the run is
            // interrupted, not failed.
            Err(RunError::Llm(LlmError::Cancelled { .. })) => return Ok(None),
            Err(e) => return Err(e),
        };
        let next = env.step(action)?;
        if let Some(tap) = tap {
            tap.show_now(env.data(), t + 1);
        }
        record_step(emitter, of, t, &feedback[t], &action, &next)?;
        feedback.push(next);
        actions.push(action);
    }
    let rollout = Rollout { feedback, actions };
    record_rollout(emitter, of, &rollout, f64::NAN)?;
    Ok(Some(rollout))
}
