//! The environment against real MuJoCo and the shipped scenes.

use std::path::PathBuf;
use std::sync::Arc;

use crto::sim::{Env, FRAME_SKIP, Model, ObjKind, SimError, TaskKind};

/// How far (rad) a soft joint limit may be passed when the arm is pushed
/// beyond its reach.
const LIMIT_SLACK: f64 = 0.25;

fn scenes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

fn env(kind: TaskKind) -> Env {
    let model =
        Arc::new(Model::from_xml(scenes().join(kind.scene_file())).expect("scene compiles"));
    Env::new(model, kind.spec()).expect("scene has the task's parts")
}

#[test]
fn every_scene_compiles_and_has_its_sites() {
    for kind in TaskKind::ALL {
        let model = Model::from_xml(scenes().join(kind.scene_file())).unwrap();
        let spec = kind.spec();
        for site in spec.required_sites() {
            assert!(
                model.id(ObjKind::Site, site).is_some(),
                "{kind}: site {site}"
            );
        }
        for name in ["hand", "mocap"] {
            assert!(
                model.id(ObjKind::Body, name).is_some(),
                "{kind}: body {name}"
            );
        }
        assert_eq!(model.timestep(), 0.0025, "{kind}: timestep");
        let env = Env::new(Arc::new(model), spec).unwrap();
        assert!((env.dt() - 0.0125).abs() < 1e-12);
    }
}

#[test]
fn reset_drives_the_hand_near_its_start() {
    for kind in TaskKind::ALL {
        let mut env = env(kind);
        let fb = env.reset(0);
        assert_eq!(fb.step, 0);
        // Meta-World v1 measures the hand 2-9 cm short of hand_init after
        // its 10 settle steps; ours must be as close or closer (the Panda's
        // weld puts its TCP on the mocap: checked tighter in panda_shelf.rs).
        let h = kind.spec().hand_init;
        let d =
            ((fb.tcp[0] - h[0]).powi(2) + (fb.tcp[1] - h[1]).powi(2) + (fb.tcp[2] - h[2]).powi(2))
                .sqrt();
        println!(
            "{kind}: tcp after reset {:?} ({d:.4} m from hand_init)",
            fb.tcp
        );
        assert!(d < 0.12, "{kind}: tcp {:?} is {d} m from hand_init", fb.tcp);
        assert!(!fb.success, "{kind}: success at reset");
        assert!(fb.goal_dist > kind.spec().success_threshold);
    }
}

#[test]
fn hand_follows_the_mocap() {
    // k steps of +x (then +y, +z) move the TCP by 0.01 k m. The weld is soft
    // (solref 0.02), so the hand lags its target: it settles at its target
    // with zero actions before and after the move, and the tolerance is
    // 10 % of the commanded distance.
    let mut env = env(TaskKind::ButtonPress);
    for axis in 0..3 {
        for k in [10usize, 20] {
            env.reset(3);
            let mut start = env.step([0.0; 4]).unwrap();
            for _ in 0..40 {
                start = env.step([0.0; 4]).unwrap();
            }
            // -y: +y would run into the fixture in front of the hand.
            let sign = if axis == 1 { -1.0 } else { 1.0 };
            let mut action = [0.0; 4];
            action[axis] = sign;
            let mut fb = start;
            for _ in 0..k {
                fb = env.step(action).unwrap();
            }
            for _ in 0..15 {
                fb = env.step([0.0; 4]).unwrap();
            }
            let moved = sign * (fb.tcp[axis] - start.tcp[axis]);
            let expected = 0.01 * k as f64;
            println!("axis {axis}, k {k}: moved {moved:.4} m, expected {expected:.3}");
            assert!(
                (moved - expected).abs() < 0.10 * expected,
                "axis {axis}, k {k}: moved {moved}, expected {expected}"
            );
            for other in (0..3).filter(|&o| o != axis) {
                let drift = (fb.tcp[other] - start.tcp[other]).abs();
                assert!(drift < 0.01, "axis {axis}: drift {drift} on axis {other}");
            }
        }
    }
}

#[test]
fn hand_stays_in_bounds_and_joints_within_limits() {
    for kind in TaskKind::ALL {
        let mut env = env(kind);
        let model = env.data().model().clone();
        let spec = kind.spec();
        let joints = spec.arm_joints.clone();
        let limits: Vec<(&str, usize, [f64; 2])> = joints
            .iter()
            .map(|j| {
                let id = model.id(ObjKind::Joint, j).unwrap();
                (j.as_str(), model.joint_qpos_adr(id), model.joint_range(id))
            })
            .collect();
        env.reset(1);
        // Push hard towards every corner of the hand's box (some lie beyond
        // the arm's reach), with out-of-range actions that must be clipped.
        let corners = [
            [1.0, 1.0, 1.0],
            [-1.0, -1.0, -1.0],
            [1.0, -1.0, 1.0],
            [-1.0, 1.0, -1.0],
        ];
        let mut worst = vec![0.0f64; 7];
        for corner in corners {
            for _ in 0..(spec.horizon / 4).min(45) {
                let action = [corner[0] * 3.0, corner[1], corner[2], corner[0]];
                env.step(action).unwrap();
                let target = env.hand_target();
                for (i, t) in target.iter().enumerate() {
                    let (low, high) = (spec.hand_low[i], spec.hand_high[i]);
                    assert!(*t >= low - 1e-12 && *t <= high + 1e-12);
                }
                for (j, &(_, adr, [lo, hi])) in limits.iter().enumerate() {
                    let q = env.data().qpos()[adr];
                    worst[j] = worst[j].max(lo - q).max(q - hi);
                }
            }
        }
        println!("{kind}: worst limit violation per joint (rad) {worst:.3?}");
        for (j, &(name, _, _)) in limits.iter().enumerate() {
            // MuJoCo's limits are soft: a stretched arm may pass them a little.
            assert!(
                worst[j] < LIMIT_SLACK,
                "{kind}: {name} passes its limit by {} rad",
                worst[j]
            );
        }
    }
}

#[test]
fn same_seed_and_actions_are_bit_identical() {
    for kind in TaskKind::ALL {
        let run = |seed: u64| {
            let mut env = env(kind);
            let mut trace = vec![env.reset(seed)];
            for t in 0..60 {
                let s = (t as f64 * 0.37).sin();
                trace.push(env.step([s, 0.5 * s, -0.3, s.signum()]).unwrap());
            }
            trace
        };
        let a = run(7);
        let b = run(7);
        for (x, y) in a.iter().zip(&b) {
            // Bitwise: compare through to_bits, not with a tolerance.
            let bits = |f: &crto::sim::Feedback| {
                let mut v: Vec<u64> = f
                    .qpos
                    .iter()
                    .chain(&f.qvel)
                    .chain(&f.tcp)
                    .chain(&f.object)
                    .map(|x| x.to_bits())
                    .collect();
                v.extend([
                    f.reward.to_bits(),
                    f.reach_dist.to_bits(),
                    f.goal_dist.to_bits(),
                ]);
                v
            };
            assert_eq!(bits(x), bits(y), "{kind}: step {}", x.step);
        }
    }
}

#[test]
fn different_seeds_place_the_object_differently_within_its_range() {
    // panda-shelf's configurations are fixed (tests/panda_shelf.rs).
    for kind in TaskKind::ALL
        .into_iter()
        .filter(|k| k.configurations() == 1)
    {
        let mut env = env(kind);
        let spec = kind.spec();
        let mut positions = Vec::new();
        for seed in 0..10 {
            let drawn = env.object_position(seed);
            for (i, x) in drawn.iter().enumerate() {
                assert!(*x >= spec.object_low[i] && *x <= spec.object_high[i]);
            }
            let fb = env.reset(seed);
            positions.push(fb.object);
        }
        let distinct = positions
            .iter()
            .enumerate()
            .all(|(i, p)| positions[..i].iter().all(|q| q != p));
        assert!(distinct, "{kind}: objects {positions:?}");
        // The object moves with the drawn fixture position.
        let a = env.object_position(0);
        let b = env.object_position(1);
        let fa = env.reset(0).object;
        let fb = env.reset(1).object;
        for i in 0..3 {
            assert!(
                ((fb[i] - fa[i]) - (b[i] - a[i])).abs() < 1e-6,
                "{kind}: axis {i}"
            );
        }
    }
}

#[test]
fn non_finite_actions_are_refused() {
    let mut env = env(TaskKind::DrawerClose);
    env.reset(0);
    let before = env.data().qpos().to_vec();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let err = env.step([0.0, bad, 0.0, 0.0]).unwrap_err();
        assert!(
            matches!(
                err,
                SimError::NonFiniteAction {
                    index: 1,
                    step: 0,
                    ..
                }
            ),
            "{err}"
        );
    }
    assert_eq!(
        env.data().qpos(),
        &before[..],
        "a refused action must not reach MuJoCo"
    );
    assert_eq!(env.steps_taken(), 0);
}

#[test]
fn stepping_past_the_horizon_is_an_error() {
    let mut env = env(TaskKind::ButtonPress);
    env.reset(0);
    for _ in 0..env.spec().horizon {
        env.step([0.0; 4]).unwrap();
    }
    assert!(matches!(
        env.step([0.0; 4]),
        Err(SimError::EpisodeOver { horizon: 200 })
    ));
    assert_eq!(FRAME_SKIP, 5);
}
