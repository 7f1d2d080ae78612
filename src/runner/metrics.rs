//! What crto measures, defined once. `iterations.csv`, `summary.json`, the
//! events, the headless lines, the terminal UI, `crto compare`, the plots
//! and the README all use these names with these meanings.
//!
//! Over one episode of T steps, with the feedback after each step
//! t = 1..T (the reset's feedback at t = 0 is not the policy's doing):
//!
//! | name              | meaning                                                        |
//! |-------------------|----------------------------------------------------------------|
//! | `success_any`     | the task's success test held after at least one step (Meta-World's convention) |
//! | `success_last`    | it holds after the last step: the task is solved and stays so  |
//! | `goal_dist_last`  | goalDist after the last step (m)                               |
//! | `goal_dist_min`   | the smallest goalDist over steps 1..T (m)                      |
//! | `reach_dist_last` | reachDist (TCP to object) after the last step (m)              |
//! | `reach_dist_min`  | the smallest reachDist over steps 1..T (m)                     |
//! | `collided`        | the arm touched an obstacle after some step (never, for a task without obstacles) |
//! | `path_length`     | the TCP's path over the episode, Σ_t |tcp_t − tcp_{t−1}| for t = 1..T (m) |
//!
//! For a task with obstacles an episode in which the arm touched one at any
//! step is no success: `success_any` also requires `!collided`, and the
//! step's own test (`sim::env`) already fails every step after a contact.
//!
//! A batch of rollouts reports the mean of each over its rollouts (for the
//! two successes: the share of rollouts, a rate in [0, 1]).
//!
//! Iterations of the LQR loop are counted in updates: row k is a batch of
//! fresh rollouts of the controller after k LGC updates. Row 0 is the batch
//! drawn before any update (with CRTO: around the LLM's trajectory), and is
//! never counted in "updates to X"; the last row, k = `lqr.iterations`, is
//! the final controller's evaluation.

use serde::{Deserialize, Serialize};

use super::rollout::Rollout;

/// The metrics of one episode (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    pub success_any: bool,
    pub success_last: bool,
    /// The first step (1-based) after which the task was solved.
    pub first_success_step: Option<usize>,
    pub goal_dist_last: f64,
    pub goal_dist_min: f64,
    pub reach_dist_last: f64,
    pub reach_dist_min: f64,
    pub collided: bool,
    pub path_length: f64,
}

impl EpisodeMetrics {
    pub fn of(rollout: &Rollout) -> EpisodeMetrics {
        let steps = &rollout.feedback[1.min(rollout.feedback.len() - 1)..];
        let last = rollout.last();
        let min = |f: fn(&crate::types::Feedback) -> f64| {
            steps.iter().map(f).fold(f64::INFINITY, f64::min)
        };
        let first_success_step = rollout.first_success_step();
        let path_length = rollout
            .feedback
            .windows(2)
            .map(|w| distance(&w[0].tcp, &w[1].tcp))
            .sum();
        let collided = steps
            .iter()
            .any(|f| f.clearance.is_some_and(|c| c.collided));
        EpisodeMetrics {
            success_any: first_success_step.is_some() && !collided,
            success_last: rollout.horizon() > 0 && last.success,
            first_success_step,
            goal_dist_last: last.goal_dist,
            goal_dist_min: min(|f| f.goal_dist),
            reach_dist_last: last.reach_dist,
            reach_dist_min: min(|f| f.reach_dist),
            collided,
            path_length,
        }
    }
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// The metrics of a batch: each episode metric's mean over the rollouts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BatchMetrics {
    /// Share of the rollouts with `success_any`.
    pub success_any: f64,
    /// Share of the rollouts with `success_last`.
    pub success_last: f64,
    pub goal_dist_last: f64,
    pub goal_dist_min: f64,
    pub reach_dist_last: f64,
    pub reach_dist_min: f64,
    /// Share of the rollouts in which the arm touched an obstacle.
    #[serde(default)]
    pub collision_rate: f64,
    /// Mean TCP path length (m).
    #[serde(default)]
    pub path_length: f64,
}

impl BatchMetrics {
    pub fn of(rollouts: &[Rollout]) -> BatchMetrics {
        let episodes: Vec<EpisodeMetrics> = rollouts.iter().map(EpisodeMetrics::of).collect();
        BatchMetrics::of_episodes(&episodes)
    }

    pub fn of_episodes(episodes: &[EpisodeMetrics]) -> BatchMetrics {
        let n = episodes.len().max(1) as f64;
        let mean = |f: &dyn Fn(&EpisodeMetrics) -> f64| episodes.iter().map(f).sum::<f64>() / n;
        BatchMetrics {
            success_any: mean(&|e| f64::from(u8::from(e.success_any))),
            success_last: mean(&|e| f64::from(u8::from(e.success_last))),
            goal_dist_last: mean(&|e| e.goal_dist_last),
            goal_dist_min: mean(&|e| e.goal_dist_min),
            reach_dist_last: mean(&|e| e.reach_dist_last),
            reach_dist_min: mean(&|e| e.reach_dist_min),
            collision_rate: mean(&|e| f64::from(u8::from(e.collided))),
            path_length: mean(&|e| e.path_length),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Feedback;

    /// An episode of `horizon` steps with the given goalDist after each
    /// step and success below `threshold`.
    fn episode(goal: impl Fn(usize) -> f64, horizon: usize, threshold: f64) -> Rollout {
        let feedback = (0..=horizon)
            .map(|step| {
                let goal_dist = goal(step);
                Feedback {
                    step,
                    qpos: [0.0; 7],
                    qvel: [0.0; 7],
                    reward: 0.0,
                    reach_dist: 0.5 / (1.0 + step as f64),
                    goal_dist,
                    success: step > 0 && goal_dist <= threshold,
                    tcp: [0.0; 3],
                    object: [0.0; 3],
                    goal: [0.0; 3],
                    hand_target: [0.0; 3],
                    clearance: None,
                }
            })
            .collect();
        Rollout {
            feedback,
            actions: vec![[0.0; 4]; horizon],
        }
    }

    #[test]
    fn a_goal_reached_at_step_50_and_lost_by_step_200_is_success_any_not_success_last() {
        // goalDist falls to 0.01 at step 50, then drifts back to 0.1035.
        let goal = |t: usize| match t {
            0..50 => 0.2 - 0.19 * t as f64 / 50.0,
            50..=100 => 0.01,
            _ => 0.01 + (0.1035 - 0.01) * (t - 100) as f64 / 100.0,
        };
        let rollout = episode(goal, 200, 0.05);
        let m = EpisodeMetrics::of(&rollout);
        assert!(m.success_any);
        assert!(!m.success_last);
        assert_eq!(m.first_success_step, Some(40));
        assert!((m.goal_dist_last - 0.1035).abs() < 1e-12);
        assert!((m.goal_dist_min - 0.01).abs() < 1e-12);
        // reachDist falls monotonically: its minimum is the last step's.
        assert_eq!(m.reach_dist_min, m.reach_dist_last);
    }

    #[test]
    fn the_reset_does_not_count_for_minima_or_success() {
        // Solved at reset only (goalDist 0 at t = 0), never after a step.
        let rollout = episode(|t| if t == 0 { 0.0 } else { 0.3 }, 5, 0.05);
        let m = EpisodeMetrics::of(&rollout);
        assert!(!m.success_any && !m.success_last);
        assert_eq!(m.goal_dist_min, 0.3);
        assert_eq!(m.reach_dist_min, 0.5 / 6.0);
    }

    #[test]
    fn a_batch_reports_rates_and_means_over_its_rollouts() {
        let held = episode(|_| 0.01, 10, 0.05);
        let lost = episode(|t| if t == 3 { 0.01 } else { 0.2 }, 10, 0.05);
        let never = episode(|_| 0.3, 10, 0.05);
        let b = BatchMetrics::of(&[held, lost, never]);
        assert!((b.success_any - 2.0 / 3.0).abs() < 1e-12);
        assert!((b.success_last - 1.0 / 3.0).abs() < 1e-12);
        assert!((b.goal_dist_last - (0.01 + 0.2 + 0.3) / 3.0).abs() < 1e-12);
        assert!((b.goal_dist_min - (0.01 + 0.01 + 0.3) / 3.0).abs() < 1e-12);
    }
}
