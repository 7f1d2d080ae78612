//! The scripted experts against real MuJoCo and the shipped scenes: each
//! must reach success well inside the horizon on every seed 0..9.

use std::path::PathBuf;
use std::sync::Arc;

use crto::sim::{Env, Model, TaskKind, expert_action};

fn env(kind: TaskKind) -> Env {
    let scenes = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let model = Arc::new(Model::from_xml(scenes.join(kind.scene_file())).expect("scene compiles"));
    Env::new(model, kind.spec()).expect("scene has the task's parts")
}

/// The first step at which the expert succeeds, or `None` within the horizon.
fn first_success(env: &mut Env, kind: TaskKind, seed: u64) -> Option<usize> {
    let mut feedback = env.reset(seed);
    for _ in 0..env.spec().horizon {
        feedback = env.step(expert_action(kind, &feedback)).expect("step");
        if feedback.success {
            return Some(feedback.step);
        }
    }
    None
}

fn expert_succeeds_on_every_seed(kind: TaskKind) {
    let mut env = env(kind);
    let mut steps = Vec::new();
    for seed in 0..10 {
        let step = first_success(&mut env, kind, seed);
        println!(
            "{kind} seed {seed}: object {:?} first success {step:?}",
            env.object_position(seed)
        );
        let step = step.unwrap_or_else(|| panic!("{kind}: no success on seed {seed}"));
        steps.push(step);
    }
    let mean = steps.iter().sum::<usize>() as f64 / steps.len() as f64;
    println!(
        "{kind}: first success min {} mean {mean:.1} max {}",
        steps.iter().min().unwrap(),
        steps.iter().max().unwrap()
    );
    // Well inside the horizon: leaves room for the LGC phase to improve on it.
    assert!(steps.iter().all(|&s| s <= 150), "{kind}: {steps:?}");
}

#[test]
fn button_press_expert_succeeds_on_seeds_0_to_9() {
    expert_succeeds_on_every_seed(TaskKind::ButtonPress);
}

#[test]
fn drawer_close_expert_succeeds_on_seeds_0_to_9() {
    expert_succeeds_on_every_seed(TaskKind::DrawerClose);
}

#[test]
fn window_close_expert_succeeds_on_seeds_0_to_9() {
    expert_succeeds_on_every_seed(TaskKind::WindowClose);
}

#[test]
fn expert_actions_are_within_bounds() {
    for kind in TaskKind::ALL {
        let mut env = env(kind);
        let mut feedback = env.reset(1);
        for _ in 0..50 {
            let action = expert_action(kind, &feedback);
            assert!(
                action
                    .iter()
                    .all(|a| a.is_finite() && (-1.0..=1.0).contains(a)),
                "{kind}: {action:?}"
            );
            feedback = env.step(action).unwrap();
        }
    }
}
