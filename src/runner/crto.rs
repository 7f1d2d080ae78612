//! CRTO's glue between the phases: what the LLM phase's trajectory gives
//! the LQR loop ([`seed_optimizer`]): its transitions for the optimiser's
//! dynamics prior, the initial controller built around it
//! (`lqr.init_around`), and its actions replayed exactly at the start of a
//! share of row 0's rollouts (the replay prefix, `lqr.prior_ratio`).

use nalgebra::DVector;

use super::error::RunError;
use super::optimizer::LgcPolicy;
use super::optimizer::TrajectoryOptimizer;
use super::rollout::{ACTION_DIM, Policy, Rollout, STATE_DIM, State, state_of};
use crate::lgc::{AfterReplay, InitAround, LinearGaussianController, along_trajectory};
use crate::types::Action;
use crate::workflow::LqrConfig;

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
    /// `after` applies to a controller that holds the start; one built
    /// around the LLM's trajectory already holds its end (no offset).
    pub fn new(
        rollout: &Rollout,
        replays: usize,
        around: InitAround,
        after: AfterReplay,
    ) -> LlmPrefix {
        let start = state_of(&rollout.feedback[0]);
        let end = state_of(rollout.last());
        LlmPrefix {
            actions: rollout.actions.clone(),
            replays,
            offset: match (around, after) {
                (InitAround::Start, AfterReplay::HoldEnd) => {
                    std::array::from_fn(|i| end[i] - start[i])
                }
                (InitAround::Start, AfterReplay::HoldStart) | (InitAround::Llm, _) => {
                    [0.0; STATE_DIM]
                }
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

/// Hands the LLM phase's `rollout` to the optimiser before its first
/// update, as `lqr` says: its transitions to the dynamics prior (once, or
/// pinned with `llm_prior_weight`), the initial controller carried along
/// its trajectory (`init_around = "llm"`), and the replay prefix for row 0.
pub fn seed_optimizer<O: TrajectoryOptimizer>(
    optimizer: &mut O,
    rollout: &Rollout,
    lqr: &LqrConfig,
    samples: usize,
) -> Result<LlmPrefix, RunError> {
    let llm = transitions(rollout);
    match lqr.llm_prior_weight {
        0 => optimizer.add_prior_transitions(&llm)?,
        weight => optimizer.pin_prior_transitions(&llm, weight)?,
    }
    if lqr.init_around == InitAround::Llm && !rollout.actions.is_empty() {
        let states: Vec<DVector<f64>> = rollout
            .feedback
            .iter()
            .map(|f| DVector::from_column_slice(&state_of(f)))
            .collect();
        let actions: Vec<DVector<f64>> = rollout
            .actions
            .iter()
            .map(|u| DVector::from_column_slice(u))
            .collect();
        let along = along_trajectory(optimizer.controller(), &states, &actions)?;
        optimizer.start_from(along)?;
    }
    let replays = (lqr.prior_ratio * samples as f64).round() as usize;
    Ok(LlmPrefix::new(
        rollout,
        replays,
        lqr.init_around,
        lqr.after_replay,
    ))
}

/// The LLM phase's transitions as (x, u, x') for the dynamics prior.
pub fn transitions(rollout: &Rollout) -> Vec<crate::lgc::Transition> {
    rollout
        .actions
        .iter()
        .enumerate()
        .map(|(t, u)| {
            (
                DVector::from_column_slice(&state_of(&rollout.feedback[t])),
                DVector::from_column_slice(u),
                DVector::from_column_slice(&state_of(&rollout.feedback[t + 1])),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};

    use super::*;
    use crate::runner::rollout::TCP;
    use crate::types::Feedback;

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
            clearance: None,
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
            let prefix = LlmPrefix::new(&llm, 5, InitAround::Start, after);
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
