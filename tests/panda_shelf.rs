//! panda-shelf against real MuJoCo and the shipped scene: the scene and its
//! ten configurations, the expert that solves them, the collision measure
//! and the success test it feeds, and a short CRTO run end to end.

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use crto::runner::metrics::EpisodeMetrics;
use crto::runner::{Rollout, RunSummary};
use crto::sim::panda_shelf::{CONFIGURATIONS, NOMINAL_POSTURE};
use crto::sim::{Action, Env, Feedback, Model, ObjKind, TaskKind, expert_action};

const TASK: TaskKind = TaskKind::PandaShelf;

fn model() -> Arc<Model> {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/panda_shelf.xml");
    Arc::new(Model::from_xml(scene).expect("the scene compiles"))
}

/// One episode of `policy` on configuration `c`, as the runner records it.
fn episode(c: usize, policy: impl Fn(&Feedback) -> Action) -> (Env, Rollout) {
    let mut env = Env::new(model(), TASK.spec_at(c)).expect("the scene has the task's parts");
    let mut feedback = vec![env.reset(0)];
    let mut actions = Vec::new();
    for _ in 0..env.spec().horizon {
        let action = policy(feedback.last().unwrap());
        feedback.push(env.step(action).unwrap());
        actions.push(action);
    }
    (env, Rollout { feedback, actions })
}

/// Proportional control straight at the goal: the action keeps the
/// direction of goal - tcp (scaled so its largest entry is at most 1).
fn straight(f: &Feedback) -> Action {
    let d: [f64; 3] = std::array::from_fn(|i| 10.0 * (f.goal[i] - f.tcp[i]));
    let scale = d.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    [d[0] / scale, d[1] / scale, d[2] / scale, -1.0]
}

#[test]
fn the_scene_binds_with_the_published_joint_limits() {
    let model = model();
    let low = [
        -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
    ];
    let high = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
    for (j, name) in TASK.spec().arm_joints.iter().enumerate() {
        let id = model.require(ObjKind::Joint, name).unwrap();
        assert!(model.joint_limited(id), "{name} is limited");
        assert_eq!(model.joint_range(id), [low[j], high[j]], "{name}");
        assert!(
            (low[j]..=high[j]).contains(&NOMINAL_POSTURE[j]),
            "the nominal posture is within {name}'s limits"
        );
    }
    let env = Env::new(model, TASK.spec()).unwrap();
    // The table and the shelf: one box each for the table and 10 shelf parts.
    assert_eq!(env.obstacle_boxes().len(), 11);
}

#[test]
fn every_configuration_starts_and_ends_clear_and_the_expert_solves_it() {
    for (c, config) in CONFIGURATIONS.iter().enumerate() {
        let (env, rollout) = episode(c, |f| expert_action(TASK, f));
        let start = rollout.feedback[0];
        // The weld puts the TCP on the mocap: the reset reaches the start.
        let error = (0..3)
            .map(|i| (start.tcp[i] - config.start[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            error < 1e-3,
            "configuration {c}: the TCP starts {error} m from its start"
        );
        let clear = start.clearance.unwrap();
        assert!(
            clear.contacts == 0 && clear.distance > 0.0,
            "configuration {c} starts in contact: {clear:?}"
        );
        assert!(
            start.goal_dist > 0.3,
            "configuration {c}: the goal is {} m away",
            start.goal_dist
        );
        assert_eq!(start.goal, config.goal);

        let m = EpisodeMetrics::of(&rollout);
        let end = rollout.last();
        println!(
            "configuration {c}: first success {:?}, path {:.3} m, final goalDist {:.4}, clearance {:.3}",
            m.first_success_step,
            m.path_length,
            end.goal_dist,
            rollout
                .feedback
                .iter()
                .filter_map(|f| f.clearance)
                .map(|c| c.distance)
                .fold(1.0, f64::min)
        );
        assert!(
            m.success_any && m.success_last,
            "configuration {c}: the expert fails"
        );
        assert!(
            !m.collided,
            "configuration {c}: the expert touches an obstacle"
        );
        assert!(end.goal_dist < 0.01 && end.clearance.unwrap().contacts == 0);
        // Joint limits hold (MuJoCo's are soft: a hair's slack).
        let model = env.model();
        for (j, name) in env.spec().arm_joints.iter().enumerate() {
            let [lo, hi] = model.joint_range(model.require(ObjKind::Joint, name).unwrap());
            for f in &rollout.feedback {
                assert!(
                    f.qpos[j] >= lo - 0.02 && f.qpos[j] <= hi + 0.02,
                    "configuration {c}: {name} = {}",
                    f.qpos[j]
                );
            }
        }
    }
}

#[test]
fn a_straight_line_through_a_board_collides_and_is_no_success() {
    for c in [0, 1, 4, 6, 9] {
        let (_, rollout) = episode(c, straight);
        let m = EpisodeMetrics::of(&rollout);
        let deepest = rollout
            .feedback
            .iter()
            .filter_map(|f| f.clearance)
            .map(|c| c.depth)
            .fold(0.0, f64::max);
        println!(
            "configuration {c}: straight line, deepest penetration {deepest:.4} m, final goalDist {:.4}",
            rollout.last().goal_dist
        );
        assert!(
            m.collided && deepest > 0.0,
            "configuration {c}: the straight line is clear"
        );
        // The TCP still gets to the goal, but the episode is no success.
        assert!(m.goal_dist_min < 0.05);
        assert!(
            !m.success_any && !m.success_last,
            "configuration {c}: {m:?}"
        );
    }
    // Where the line is clear, it is a success: the measure is not blanket.
    let (_, rollout) = episode(2, straight);
    let m = EpisodeMetrics::of(&rollout);
    assert!(!m.collided && m.success_any, "configuration 2: {m:?}");
}

#[test]
fn the_seed_draws_nothing_and_the_configuration_everything() {
    let mut env = Env::new(model(), TASK.spec_at(3)).unwrap();
    let a = env.reset(0);
    let b = env.reset(17);
    assert_eq!(a.goal, b.goal);
    assert_eq!(a.tcp, b.tcp);
    let other = Env::new(model(), TASK.spec_at(4)).unwrap().reset(0);
    assert_ne!(a.goal, other.goal);
}

#[test]
fn a_short_crto_run_records_the_collision_columns() {
    let out = tempfile::tempdir().unwrap();
    common::assert_ok(
        common::crto()
            .args([
                "run",
                "workflows/panda-shelf-crto.toml",
                "--headless",
                "--out",
            ])
            .arg(out.path())
            .args([
                "--set",
                "llm.provider=\"oracle\"",
                "--set",
                "task.configuration=6",
            ])
            .args(["--set", "lqr.iterations=2", "--set", "lqr.eval_samples=8"]),
    );
    let dir = common::only_run_dir(out.path());
    let csv = std::fs::read_to_string(dir.join("iterations.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (rate, path) = (column("collision_rate"), column("path_length"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 3, "rows 0, 1 and the final evaluation");
    for row in &rows {
        assert!((0.0..=1.0).contains(&row[rate]), "{row:?}");
        // Every rollout moves the TCP towards a goal at least 0.4 m away.
        assert!(row[path] > 0.2, "{row:?}");
    }
    let summary: RunSummary =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary.final_collision_rate, Some(rows[2][rate]));
    assert_eq!(summary.final_path_length, Some(rows[2][path]));
    // The LLM's messages carry the collision measure.
    let llm = std::fs::read_to_string(dir.join("llm.jsonl")).unwrap();
    assert!(
        llm.contains("contacts = 0, clearance = "),
        "{}",
        &llm[..llm.len().min(2000)]
    );
}

#[test]
fn a_configuration_the_task_lacks_is_a_clear_exit_2() {
    let check = |workflow: &str, set: &str| {
        let out = common::crto()
            .args(["check", workflow, "--set", set])
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = check("workflows/panda-shelf-lgc.toml", "task.configuration=10");
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("task.configuration") && err.contains("from 0 to 9"),
        "{err}"
    );
    let (code, err) = check("workflows/button-press-lgc.toml", "task.configuration=1");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("remove task.configuration"), "{err}");
    let (code, err) = check("workflows/panda-shelf-lgc.toml", "task.configuration=9");
    assert_eq!(code, Some(0), "{err}");
}
