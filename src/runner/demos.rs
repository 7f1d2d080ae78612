//! D_dem generation: the shipped files `prompts/<task>/demos.jsonl` are
//! made by [`generate`] with [`DEMO_STEPS`], [`DEMO_NOISE`] and
//! [`DEMO_SEED`]: the scripted expert plus Gaussian noise on the shipped
//! scene. A test regenerates them and compares bytes, so the data and the
//! code cannot drift; to rewrite them:
//! `CRTO_WRITE_DEMOS=1 cargo test --lib runner::demos`.

use std::path::Path;
use std::sync::Arc;

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;

use crate::llm::LlmError;
use crate::llm::demos::DemoStep;
use crate::sim::{Clearance, Env, Model, TaskKind, expert_action};

/// Steps per shipped demonstration.
pub const DEMO_STEPS: usize = 20;
/// Standard deviation of the Gaussian noise added to the expert's action.
pub const DEMO_NOISE: f64 = 0.3;
/// Seed of both the episode and the noise.
pub const DEMO_SEED: u64 = 7;

fn round6(v: f64) -> f64 {
    let r = (v * 1e6).round() / 1e6;
    if r == 0.0 { 0.0 } else { r }
}

/// Runs the task's expert with Gaussian noise (std `noise`, clipped to
/// [-1, 1]) for `steps` steps from `reset(seed)`, on `scenes/<scene>` under
/// the current directory (the crate root in tests).
pub fn generate(
    task: TaskKind,
    steps: usize,
    noise: f64,
    seed: u64,
) -> Result<Vec<DemoStep>, LlmError> {
    let fail = |message: String| LlmError::DemoGeneration {
        task: task.name().into(),
        message,
    };
    let scene = Path::new("scenes").join(task.scene_file());
    let model = Model::from_xml(&scene).map_err(|e| fail(e.to_string()))?;
    let mut env = Env::new(Arc::new(model), task.spec()).map_err(|e| fail(e.to_string()))?;
    let normal = Normal::new(0.0, noise).map_err(|e| fail(format!("noise {noise}: {e}")))?;
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut feedback = env.reset(seed);
    let mut out = Vec::with_capacity(steps);
    for step in 0..steps {
        let expert = expert_action(task, &feedback);
        let action = expert.map(|a| round6((a + normal.sample(&mut rng)).clamp(-1.0, 1.0)));
        out.push(DemoStep {
            step,
            state: feedback.joint_state().map(round6),
            reward: round6(feedback.reward),
            goal_dist: round6(feedback.goal_dist),
            reach_dist: round6(feedback.reach_dist),
            success: feedback.success,
            clearance: feedback.clearance.map(|c| Clearance {
                depth: round6(c.depth),
                distance: round6(c.distance),
                ..c
            }),
            action,
        });
        feedback = env.step(action).map_err(|e| fail(e.to_string()))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::demos::{load, to_jsonl};

    #[test]
    fn shipped_demos_regenerate_exactly() {
        let write = std::env::var_os("CRTO_WRITE_DEMOS").is_some();
        for task in TaskKind::ALL {
            let steps = generate(task, DEMO_STEPS, DEMO_NOISE, DEMO_SEED).unwrap();
            assert_eq!(steps.len(), DEMO_STEPS);
            let text = to_jsonl(&steps);
            let path = Path::new("prompts").join(task.name()).join("demos.jsonl");
            if write {
                std::fs::write(&path, &text).unwrap();
            }
            let committed = std::fs::read_to_string(&path).unwrap();
            assert!(
                committed == text,
                "{} differs from what generate() makes now",
                path.display()
            );
            assert_eq!(load(&path).unwrap(), steps);
        }
    }

    #[test]
    fn demos_are_noisy_not_the_expert() {
        let noisy = generate(TaskKind::ButtonPress, 5, DEMO_NOISE, DEMO_SEED).unwrap();
        let clean = generate(TaskKind::ButtonPress, 5, 0.0, DEMO_SEED).unwrap();
        assert_eq!(noisy[0].state, clean[0].state);
        assert_ne!(noisy[0].action, clean[0].action);
        assert!(
            noisy
                .iter()
                .flat_map(|s| s.action)
                .all(|a| (-1.0..=1.0).contains(&a))
        );
    }
}
