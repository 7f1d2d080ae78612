//! Env step vs raw `mj_step` on the same scene, measured in one run.
//!
//! Prints env steps per second, raw MuJoCo steps per second (an env step is
//! FRAME_SKIP of them) and the env's overhead over raw MuJoCo. Both loops
//! drive the same hand targets and finger controls through 200-step episodes
//! and reset the same way, so they simulate the same physics.
//!
//! Then the sampler's batch of rollouts at `run.threads` 1 and 2, and the
//! speed-up (the LQR loop's rollouts run in parallel on its rayon pool).
//!
//! `cargo bench --bench sim`

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crto::runner::control::Control;
use crto::runner::rollout::{Policy, Sampler, State};
use crto::sim::{Action, Data, Env, FRAME_SKIP, Model, ObjKind, RESET_SETTLE_STEPS, TaskKind};

const EPISODES: usize = 20;

fn action(t: usize) -> Action {
    let s = (t as f64 * 0.05).sin();
    let c = (t as f64 * 0.03).cos();
    [
        0.8 * s,
        0.5 * c,
        -0.3 * s,
        if t % 80 < 40 { 1.0 } else { -1.0 },
    ]
}

fn env_loop(env: &mut Env) -> (Duration, Vec<f64>) {
    let start = Instant::now();
    for episode in 0..EPISODES {
        env.reset(episode as u64);
        for t in 0..env.spec().horizon {
            black_box(env.step(action(t)).expect("finite actions"));
        }
    }
    (start.elapsed(), env.data().qpos().to_vec())
}

/// The same work with nothing but array writes around `mj_step`.
fn raw_loop(env: &Env) -> (Duration, Vec<f64>) {
    let model = env.data().model();
    let spec = env.spec();
    let quat = [
        std::f64::consts::FRAC_1_SQRT_2,
        0.0,
        std::f64::consts::FRAC_1_SQRT_2,
        0.0,
    ];
    let fixture = spec
        .fixture_body
        .as_deref()
        .and_then(|b| model.body_mocap_id(model.id(ObjKind::Body, b).unwrap()));
    let joint = spec
        .object_joint
        .as_deref()
        .map(|j| model.joint_qpos_adr(model.id(ObjKind::Joint, j).unwrap()));
    let mut data = Data::new(model.clone());
    let hand = model
        .body_mocap_id(model.id(ObjKind::Body, "mocap").unwrap())
        .unwrap();
    let right = model.id(ObjKind::Actuator, "r_close").unwrap();
    let left = model.id(ObjKind::Actuator, "l_close").unwrap();
    let start = Instant::now();
    for episode in 0..EPISODES {
        data.reset();
        if let Some(f) = fixture {
            data.mocap_pos_mut()[3 * f..3 * f + 3]
                .copy_from_slice(&env.object_position(episode as u64));
        }
        if let Some(adr) = joint {
            data.qpos_mut()[adr] = spec.object_joint_init;
        }
        let mut target = spec.hand_init;
        for _ in 0..RESET_SETTLE_STEPS {
            data.mocap_pos_mut()[3 * hand..3 * hand + 3].copy_from_slice(&target);
            data.mocap_quat_mut()[4 * hand..4 * hand + 4].copy_from_slice(&quat);
            data.ctrl_mut()[right] = -1.0;
            data.ctrl_mut()[left] = 1.0;
            for _ in 0..FRAME_SKIP {
                data.step();
            }
        }
        for t in 0..spec.horizon {
            let a = action(t);
            for i in 0..3 {
                target[i] = (target[i] + 0.01 * a[i]).clamp(spec.hand_low[i], spec.hand_high[i]);
            }
            data.mocap_pos_mut()[3 * hand..3 * hand + 3].copy_from_slice(&target);
            data.mocap_quat_mut()[4 * hand..4 * hand + 4].copy_from_slice(&quat);
            data.ctrl_mut()[right] = a[3];
            data.ctrl_mut()[left] = -a[3];
            for _ in 0..FRAME_SKIP {
                data.step();
            }
        }
    }
    (start.elapsed(), data.qpos().to_vec())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    println!(
        "{:<14} {:>14} {:>16} {:>10}",
        "scene", "env steps/s", "mj_step/s", "overhead"
    );
    // The raw loop replays the Meta-World reset (10 settle steps, the
    // Sawyer's r_close/l_close); panda-shelf's sets the arm's posture and
    // settles 60 steps with other actuators, so it is not compared.
    for kind in TaskKind::ALL
        .into_iter()
        .filter(|k| *k != TaskKind::PandaShelf)
    {
        let model =
            Arc::new(Model::from_xml(scenes.join(kind.scene_file())).expect("scene compiles"));
        let mut env = Env::new(model.clone(), kind.spec()).expect("scene has the task's parts");
        let horizon = env.spec().horizon;
        // Interleave the two loops so machine noise hits both alike.
        let (mut env_times, mut raw_times) = (Vec::new(), Vec::new());
        for _ in 0..5 {
            let (env_t, env_q) = env_loop(&mut env);
            let (raw_t, raw_q) = raw_loop(&env);
            assert_eq!(env_q, raw_q, "the two loops must simulate the same physics");
            env_times.push(env_t.as_secs_f64());
            raw_times.push(raw_t.as_secs_f64());
        }
        let (env_s, raw_s) = (median(env_times), median(raw_times));
        let env_steps = (EPISODES * horizon) as f64;
        let raw_steps = (EPISODES * (horizon + RESET_SETTLE_STEPS) * FRAME_SKIP) as f64;
        println!(
            "{:<14} {:>14.0} {:>16.0} {:>9.1}%",
            kind.name(),
            env_steps / env_s,
            raw_steps / raw_s,
            100.0 * (env_s / raw_s - 1.0)
        );
    }
    sampler_scaling(&scenes);
}

/// A fixed open-loop route plus a little of the rollout's noise.
struct Route;

impl Policy for Route {
    fn act(&self, t: usize, _x: &State, noise: &[f64; 4]) -> Action {
        let a = action(t);
        std::array::from_fn(|i| a[i] + 0.1 * noise[i])
    }
}

fn sampler_scaling(scenes: &Path) {
    const ROLLOUTS: usize = 10;
    let kind = TaskKind::ButtonPress;
    let model = Arc::new(Model::from_xml(scenes.join(kind.scene_file())).expect("scene compiles"));
    let samplers: Vec<Sampler> = [1, 2]
        .map(|threads| Sampler::new(model.clone(), kind.spec(), 1, threads).expect("binds"))
        .into();
    let seeds: Vec<u64> = (0..ROLLOUTS as u64).collect();
    let control = Control::new();
    let mut times = vec![Vec::new(); samplers.len()];
    let mut first: Vec<Vec<f64>> = Vec::new();
    for _ in 0..5 {
        for (sampler, times) in samplers.iter().zip(&mut times) {
            let start = Instant::now();
            let batch = sampler.sample(&Route, &seeds, &control).expect("stable");
            times.push(start.elapsed().as_secs_f64());
            let last: Vec<f64> = batch
                .iter()
                .map(|r| {
                    r.as_ref()
                        .expect("not stopped")
                        .feedback
                        .last()
                        .unwrap()
                        .goal_dist
                })
                .collect();
            if first.len() < samplers.len() {
                first.push(last);
            }
        }
    }
    assert_eq!(
        first[0], first[1],
        "the thread count must not change a rollout"
    );
    let medians: Vec<f64> = times.into_iter().map(median).collect();
    println!(
        "\nsampler, {ROLLOUTS} rollouts of {} steps on {}: 1 thread {:.1} ms, 2 threads {:.1} ms, speed-up {:.2}x",
        kind.spec().horizon,
        kind.name(),
        medians[0] * 1e3,
        medians[1] * 1e3,
        medians[0] / medians[1]
    );
}
