//! No simulator here: every test hands the provider message lists, either
//! written out or made by a toy world in closed form (a hand that follows
//! its target with the [`FOLLOW`] lag, a fixed object, the exact
//! distance, rounded as the state turn rounds it).

use super::*;
use crate::llm::Memory;
use crate::llm::demos::DemoStep;
use crate::llm::numbers::state_message;
use crate::llm::prompt::{Conversation, demo_header};

fn system(axis: &str) -> Message {
    Message::system(format!(
        "You can control the robot through a 4-dimensional action vector (dx, dy, dz; one unit \
         moves the hand's target by 0.01 m) and the gripper.\n\nreachDist is the distance (m) \
         from the robot's tool center point to the object; goalDist is the distance (m) from the \
         object to its goal along the {axis} axis; successRate is 1.000 once goalDist is at most \
         0.02 m, else 0.000."
    ))
}

fn state(goal: f64, reach: f64) -> String {
    state_message(
        &[0.1; 14],
        -reach,
        goal,
        reach,
        goal <= 0.02,
        None,
        Numbers::Paper,
    )
}

fn demos(n: usize, reach: f64) -> Vec<DemoStep> {
    (0..n)
        .map(|step| DemoStep {
            step,
            state: [0.2; 14],
            reward: -reach,
            goal_dist: 0.05,
            reach_dist: reach - 0.001 * step as f64,
            success: false,
            clearance: None,
            action: [0.5, -0.3, 0.1 * step as f64 / n as f64, -1.0],
        })
        .collect()
}

/// System, the demos as the conversation renders them, then `live`
/// alternating user / assistant.
fn request(axis: &str, demo_steps: &[DemoStep], live: &[&str]) -> Vec<Message> {
    let mut out = Conversation::new(
        system(axis).content,
        demo_steps,
        Memory::All,
        Numbers::Paper,
    )
    .request();
    for (i, text) in live.iter().enumerate() {
        out.push(if i % 2 == 0 {
            Message::user(*text)
        } else {
            Message::assistant(*text)
        });
    }
    out
}

fn reply(messages: &[Message]) -> String {
    action_message(&feedback_action(messages), Numbers::Paper)
}

#[test]
fn the_demonstrations_open_with_their_length() {
    let d = demos(3, 0.2);
    let m = request("y", &d, &[]);
    assert_eq!(m.len(), 1 + 6);
    assert_eq!(
        m[1].content,
        format!("{}\n{}", demo_header(3), d[0].user_message(Numbers::Paper))
    );
    assert!(demo_header(3).starts_with(DEMO_HEADER_START));
    assert!(m[3].content.starts_with("state = ["));
}

#[test]
fn reads_scale_axis_and_the_live_steps_only() {
    let s1 = state(0.05, 0.14);
    let s2 = state(0.05, 0.141);
    let live = read(&request(
        "x",
        &demos(4, 0.3),
        &[&s1, "action = [1.000, 0.000, 0.000, -1.000]", &s2],
    ));
    assert_eq!(live.scale, 0.01);
    assert_eq!(live.axis, Some(0));
    assert_eq!(live.observations, vec![(0.05, 0.14), (0.05, 0.141)]);
    assert_eq!(live.actions, vec![[1.0, 0.0, 0.0, -1.0]]);
    let custom = Message::system("one unit moves the hand's target by 0.02 m; goalDist is 3-D");
    let live = read(&[custom, Message::user(s1)]);
    assert_eq!((live.scale, live.axis), (0.02, None));
    assert_eq!(live.observations.len(), 1);
}

#[test]
fn a_reply_that_never_parsed_applied_the_zero_action_and_corrective_turns_are_skipped() {
    let (s1, s2, s3) = (state(0.05, 0.14), state(0.05, 0.141), state(0.05, 0.14));
    let live = read(&request(
        "y",
        &[],
        &[
            &s1,
            "I would move right.",
            "Your reply was not in the required format: the reply contains no `action`.",
            "action = [2.0, 0.5, 0.0, -1.0]",
            &s2,
            "no idea",
            &s3,
        ],
    ));
    assert_eq!(live.observations.len(), 3);
    // The repaired reply (clipped), then the fallback.
    assert_eq!(live.actions, vec![[1.0, 0.5, 0.0, -1.0], [0.0; 4]]);
}

/// Runs the provider against the toy world for `steps` steps; returns the
/// messages and the hand's positions (relative to its start).
fn toy_run(axis: &str, object: [f64; 3], steps: usize, demo_steps: &[DemoStep]) -> Vec<[f64; 3]> {
    let q = Vector3::from(object);
    let mut messages = request(axis, demo_steps, &[]);
    let (mut target, mut hand) = (Vector3::zeros(), Vector3::<f64>::zeros());
    let mut hands = vec![[0.0; 3]];
    for _ in 0..steps {
        messages.push(Message::user(state(0.05, (hand - q).norm())));
        let text = reply(&messages);
        let ParseOutcome::Ok(a) = parse_reply(&text) else {
            panic!("{text}")
        };
        messages.push(Message::assistant(text));
        target += Vector3::new(a[0], a[1], a[2]) * 0.01;
        hand += (target - hand) * FOLLOW;
        hands.push([hand[0], hand[1], hand[2]]);
    }
    hands
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (Vector3::from(a) - Vector3::from(b)).norm()
}

#[test]
fn it_probes_each_axis_then_finds_the_object_from_distances_alone() {
    for object in [[0.03, 0.12, -0.05], [-0.08, 0.05, 0.02], [0.0, -0.1, 0.0]] {
        // A 3-D goalDist: no push phase, it only reaches.
        let hands = toy_run("xyz", object, 40, &[]);
        // Three probes of one unit (the toy hand follows with the lag).
        assert!(hands[1][0] > 0.0 && hands[1][1] == 0.0 && hands[1][2] == 0.0);
        let start = dist([0.0; 3], object);
        let end = dist(hands[40], object);
        assert!(end < NEAR, "{object:?}: {start:.3} -> {end:.4}");
        // At most one unit a component a step: no faster than the object's
        // largest coordinate allows, plus the probes.
        let first_near = hands.iter().position(|h| dist(*h, object) < 0.01).unwrap();
        let needed = object.iter().map(|c| c.abs()).fold(0.0, f64::max) / 0.01;
        assert!(first_near as f64 >= needed, "{first_near} < {needed}");
        assert!(
            (first_near as f64) <= needed + 15.0,
            "{object:?}: {first_near}"
        );
    }
}

#[test]
fn changing_the_demonstrations_does_not_change_the_actions() {
    let object = [0.03, 0.12, -0.05];
    let plain = toy_run("y", object, 30, &[]);
    assert_eq!(toy_run("y", object, 30, &demos(20, 0.3)), plain);
    assert_eq!(toy_run("y", object, 30, &demos(5, 0.01)), plain);
    // The demos' own last turn alone would look like a live step.
    let mut m = request("y", &demos(5, 0.01), &[&state(0.05, 0.14)]);
    assert_eq!(reply(&m), "action = [1.000, 0.000, 0.000, -1.000]");
    m.remove(1);
    m.remove(1);
    assert_ne!(read(&m).observations.len(), 1);
}

#[test]
fn at_the_object_it_pushes_along_the_goal_axis_and_turns_when_goal_dist_does_not_fall() {
    // Four steps at the object (reachDist 0.010): probes, then the push.
    let s = |g: f64| state(g, 0.010);
    let probes = [
        "action = [1.000, 0.000, 0.000, -1.000]",
        "action = [0.000, 1.000, 0.000, -1.000]",
        "action = [0.000, 0.000, 1.000, -1.000]",
    ];
    let (a, b, c, d) = (s(0.05), s(0.05), s(0.05), s(0.05));
    let mut live: Vec<&str> = vec![&a, probes[0], &b, probes[1], &c, probes[2], &d];
    // The target moved +y on the way (the probe), so it pushes +y.
    let push = reply(&request("y", &[], &live));
    let u = parse_reply(&push);
    let ParseOutcome::Ok(u) = u else { panic!() };
    assert_eq!((u[1], u[3]), (1.0, -1.0), "{push}");
    // Two pushes +y and goalDist did not fall: it turns to -y.
    let (e, f) = (s(0.05), s(0.0495));
    live.extend([push.as_str(), &e, push.as_str(), &f]);
    let turned = reply(&request("y", &[], &live));
    let ParseOutcome::Ok(t) = parse_reply(&turned) else {
        panic!()
    };
    assert_eq!(t[1], -1.0, "{turned}");
    // With progress it keeps the direction.
    let g = s(0.047);
    live.pop();
    live.push(&g);
    let kept = reply(&request("y", &[], &live));
    let ParseOutcome::Ok(k) = parse_reply(&kept) else {
        panic!()
    };
    assert_eq!(k[1], 1.0, "{kept}");
    // On the x axis it pushes along x instead.
    let along_x = reply(&request("x", &[], &live[..7]));
    let ParseOutcome::Ok(x) = parse_reply(&along_x) else {
        panic!()
    };
    assert_eq!(x[0], 1.0, "{along_x}");
}
