//! The LLM phase (LCCT): an agent picks one action per step from the
//! latest feedback, for `steps` steps of one episode, and every transition
//! goes to memory (D_mem). CRTO then replays the agent's actions at the
//! start of a share of the first iteration's rollouts, and feeds D_mem to
//! the dynamics prior.

use super::RunError;
use super::emitter::Emitter;
use super::events::{ParseResult, Phase, RunEventKind};
use super::lgc_phase::{LgcPolicy, Transition};
use super::rollout::{ACTION_DIM, Policy, Rollout, STATE_DIM, State, state_of};
use crate::lgc::LinearGaussianController;
use crate::llm::ParseResult as LlmParse;
use crate::sim::{Action, Env, Feedback};
use crate::workflow::AfterReplay;

/// Whatever chooses the LLM phase's actions: an LLM behind a provider, or a
/// scripted expert through the same protocol.
pub trait StepAgent {
    /// The action to take after `feedback` (the reset feedback at t = 0).
    fn act(
        &mut self,
        t: usize,
        feedback: &Feedback,
        emitter: &mut Emitter,
    ) -> Result<Action, RunError>;
}

/// Runs the agent for `steps` steps from a reset with `seed`, recording each
/// transition in memory and as events. Returns the partial rollout.
pub fn run_llm_phase(
    env: &mut Env,
    seed: u64,
    steps: usize,
    agent: &mut dyn StepAgent,
    emitter: &mut Emitter,
    control: &super::Control,
) -> Result<Option<Rollout>, RunError> {
    let mut feedback = vec![env.reset(seed)];
    let mut actions = Vec::with_capacity(steps);
    for t in 0..steps.min(env.spec().horizon) {
        if control.checkpoint() {
            return Ok(None);
        }
        let action = agent
            .act(t, &feedback[t], emitter)?
            .map(|a| a.clamp(-1.0, 1.0));
        let next = env.step(action)?;
        let (x, x_next) = (state_of(&feedback[t]), state_of(&next));
        emitter.memory(&Transition {
            phase: Phase::Llm,
            iteration: None,
            rollout: 0,
            t,
            x: &x,
            u: &action,
            x_next: &x_next,
            reward: next.reward,
            reach_dist: next.reach_dist,
            goal_dist: next.goal_dist,
            success: next.success,
        })?;
        emitter.emit(RunEventKind::StepTaken {
            phase: Phase::Llm,
            iteration: None,
            rollout: 0,
            step: t + 1,
            action,
            reward: next.reward,
            reach_dist: next.reach_dist,
            goal_dist: next.goal_dist,
            success: next.success,
        })?;
        feedback.push(next);
        actions.push(action);
    }
    let rollout = Rollout { feedback, actions };
    let last = rollout.last();
    emitter.emit(RunEventKind::RolloutFinished {
        phase: Phase::Llm,
        iteration: None,
        rollout: 0,
        success: rollout.first_success_step().is_some(),
        first_success_step: rollout.first_success_step(),
        final_reach_dist: last.reach_dist,
        final_goal_dist: last.goal_dist,
        cost: f64::NAN,
    })?;
    Ok(Some(rollout))
}

/// What CRTO's first iteration takes from the LLM phase.
#[derive(Debug, Clone)]
pub struct LlmPrefix {
    /// The LLM's actions, replayed for the first `actions.len()` steps.
    pub actions: Vec<Action>,
    /// How many of the first iteration's rollouts replay them.
    pub replays: usize,
    /// The state the LLM left the arm in minus the start state.
    pub offset: State,
}

impl LlmPrefix {
    pub fn new(rollout: &Rollout, replays: usize, after: AfterReplay) -> LlmPrefix {
        let start = state_of(&rollout.feedback[0]);
        let end = state_of(rollout.last());
        LlmPrefix {
            actions: rollout.actions.clone(),
            replays,
            offset: match after {
                AfterReplay::HoldEnd => std::array::from_fn(|i| end[i] - start[i]),
                AfterReplay::HoldStart => [0.0; STATE_DIM],
            },
        }
    }
}

/// CRTO's initial samples: the LLM's actions for its `actions.len()` steps,
/// then the initial controller (with its exploration noise) for the rest.
///
/// The initial controller holds the start state (GPS's `init_lqr`); with
/// `lqr.after_replay = "hold_end"` (the default) it is evaluated after the
/// prefix on the state shifted back by the prefix's displacement, so it
/// explores around where the LLM left the arm instead of pulling the arm
/// back to the start and undoing the LLM's progress. (The replay is
/// deterministic: the same actions from the same reset reach the LLM's end
/// state.)
pub struct ReplayThen<'a> {
    pub prefix: &'a LlmPrefix,
    pub controller: &'a LinearGaussianController,
}

impl Policy for ReplayThen<'_> {
    fn act(&self, t: usize, x: &State, noise: &[f64; ACTION_DIM]) -> Action {
        match self.prefix.actions.get(t) {
            Some(action) => *action,
            None => {
                let shifted: State = std::array::from_fn(|i| x[i] - self.prefix.offset[i]);
                LgcPolicy(self.controller).act(t, &shifted, noise)
            }
        }
    }
}

/// An LLM (or the scripted expert, or a replayed transcript) through the
/// text protocol: each attempt goes to `llm.jsonl` and out as an event.
pub struct LlmAgent(pub crate::llm::LlmSession);

impl StepAgent for LlmAgent {
    fn act(
        &mut self,
        t: usize,
        feedback: &Feedback,
        emitter: &mut Emitter,
    ) -> Result<Action, RunError> {
        let outcome = self.0.step(t, feedback)?;
        for record in &outcome.records {
            emitter.llm_record(record)?;
            emitter.emit(RunEventKind::LlmReplied {
                step: record.step + 1,
                attempt: record.attempt as usize + 1,
                sent: record.sent.clone(),
                reply: record.reply.clone(),
                parse: match &record.parse {
                    LlmParse::Ok => ParseResult::Ok,
                    LlmParse::Clipped { count } => ParseResult::Clipped { count: *count },
                    LlmParse::Repaired { .. } => ParseResult::Repaired,
                    LlmParse::Rejected { .. } => ParseResult::Rejected,
                    LlmParse::Fallback { .. } => ParseResult::Fallback,
                },
                latency_s: record.latency_s,
                prompt_tokens: record.prompt_tokens.unwrap_or(0),
                cached_tokens: record.cached_tokens.unwrap_or(0),
                completion_tokens: record.completion_tokens.unwrap_or(0),
            })?;
        }
        Ok(outcome.action)
    }
}

/// The LLM phase's transitions as (x, u, x') for the dynamics prior.
pub fn transitions(
    rollout: &Rollout,
) -> Vec<(
    nalgebra::DVector<f64>,
    nalgebra::DVector<f64>,
    nalgebra::DVector<f64>,
)> {
    rollout
        .actions
        .iter()
        .enumerate()
        .map(|(t, u)| {
            (
                nalgebra::DVector::from_column_slice(&state_of(&rollout.feedback[t])),
                nalgebra::DVector::from_column_slice(u),
                nalgebra::DVector::from_column_slice(&state_of(&rollout.feedback[t + 1])),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};

    use super::*;
    use crate::runner::rollout::TCP;

    fn feedback(step: usize, tcp: [f64; 3]) -> Feedback {
        Feedback {
            step,
            qpos: [0.0; 7],
            qvel: [0.0; 7],
            reward: 0.0,
            reach_dist: 0.1,
            goal_dist: 0.1,
            success: false,
            tcp,
            object: [0.0, 0.8, 0.1],
            goal: [0.0, 0.9, 0.1],
            hand_target: tcp,
        }
    }

    /// u = -(tcp - start): a controller that holds the start, as
    /// `init_lqr` builds it (zero covariance noise is not allowed, so the
    /// tests pass zero noise instead).
    fn hold(start: [f64; 3], horizon: usize) -> LinearGaussianController {
        let mut gain = DMatrix::zeros(ACTION_DIM, STATE_DIM);
        for i in 0..3 {
            gain[(i, TCP + i)] = -1.0;
        }
        let mut x0 = DVector::zeros(STATE_DIM);
        for i in 0..3 {
            x0[TCP + i] = start[i];
        }
        let bias = -(&gain * &x0);
        LinearGaussianController::new(
            vec![gain; horizon],
            vec![bias; horizon],
            vec![DMatrix::identity(ACTION_DIM, ACTION_DIM); horizon],
        )
        .unwrap()
    }

    #[test]
    fn replays_then_holds_where_the_llm_left_the_arm_or_the_start() {
        let start = [0.0, 0.6, 0.2];
        let end = [0.05, 0.7, 0.15];
        let llm = Rollout {
            feedback: vec![
                feedback(0, start),
                feedback(1, [0.02, 0.65, 0.18]),
                feedback(2, end),
            ],
            actions: vec![[1.0, 0.5, -0.5, -1.0], [0.3, 0.5, -0.2, -1.0]],
        };
        let controller = hold(start, 4);
        let zero = [0.0; ACTION_DIM];
        let at = |tcp: [f64; 3]| state_of(&feedback(2, tcp));
        for (after, expect_at_end) in [
            (AfterReplay::HoldEnd, [0.0, 0.0, 0.0, 0.0]),
            (AfterReplay::HoldStart, [-0.05, -0.1, 0.05, 0.0]),
        ] {
            let prefix = LlmPrefix::new(&llm, 5, after);
            let policy = ReplayThen {
                prefix: &prefix,
                controller: &controller,
            };
            // The LLM's actions first, whatever the state.
            assert_eq!(policy.act(0, &at([9.0, 9.0, 9.0]), &zero), llm.actions[0]);
            assert_eq!(policy.act(1, &at(start), &zero), llm.actions[1]);
            // Then the controller: at the LLM's end state it is at rest
            // (hold_end) or pulls back toward the start (hold_start).
            let u = policy.act(2, &at(end), &zero);
            for i in 0..ACTION_DIM {
                assert!((u[i] - expect_at_end[i]).abs() < 1e-12, "{after:?}: {u:?}");
            }
        }
    }
}
