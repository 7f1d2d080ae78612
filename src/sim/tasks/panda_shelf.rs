//! Panda-shelf: a Franka Panda reaches from in front of a shelf to a goal on
//! one of its boards without touching the shelf or the table (the shelf
//! scene of Motion Planning Diffusion, `scenes/README.md`).
//!
//! There is no object: reachDist and goalDist are both the TCP-to-goal
//! distance. The hand points into the shelf (+y) with its fingers' opening
//! horizontal (along x), held there by the mocap like the Sawyer's. A task
//! episode is one of ten fixed start-to-goal [`CONFIGURATIONS`]; the seed
//! draws nothing (only the exploration noise of the LQR loop).
//!
//! Success: the TCP within 5 cm of the goal, and no contact between the arm
//! and the shelf or the table at any step (see `sim::env`).

use super::super::task::{Fingers, ObjectPoint, TaskSpec};
use crate::types::{Feedback, GoalAxis};

/// The name workflows and the CLI use.
pub const NAME: &str = "panda-shelf";
/// The shipped scene's file name inside `scenes/`.
pub const SCENE: &str = "panda_shelf.xml";

/// One start-to-goal problem: TCP positions in the robot base frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Configuration {
    pub start: [f64; 3],
    pub goal: [f64; 3],
}

/// Depth of every goal: 13 cm inside the shelf's open front (y = 0.43).
const GOAL_Y: f64 = 0.56;
/// Goal heights, halfway up each of the three reachable compartments
/// (board tops at 0.035, 0.265 and 0.520, boards 0.015 thick).
const LOW: f64 = 0.1425;
const MIDDLE: f64 = 0.385;
const HIGH: f64 = 0.625;

/// The ten configurations: starts above the table in front of the robot,
/// goals in the low, middle and high compartments at x = 0.25-0.55. In
/// configurations 0, 1, 4, 6 and 9 the straight line from start to goal
/// runs into the front edge of a board (tests/panda_shelf.rs).
pub const CONFIGURATIONS: [Configuration; 10] = [
    Configuration { start: [0.40, 0.00, 0.15], goal: [0.40, GOAL_Y, HIGH] },
    Configuration { start: [0.35, 0.05, 0.55], goal: [0.35, GOAL_Y, LOW] },
    Configuration { start: [0.50, 0.00, 0.30], goal: [0.50, GOAL_Y, MIDDLE] },
    Configuration { start: [0.30, -0.05, 0.25], goal: [0.25, GOAL_Y, MIDDLE] },
    Configuration { start: [0.45, 0.10, 0.22], goal: [0.55, GOAL_Y, HIGH] },
    Configuration { start: [0.55, 0.00, 0.20], goal: [0.50, GOAL_Y, LOW] },
    Configuration { start: [0.35, 0.10, 0.25], goal: [0.30, GOAL_Y, HIGH] },
    Configuration { start: [0.50, -0.05, 0.40], goal: [0.25, GOAL_Y, LOW] },
    Configuration { start: [0.40, 0.15, 0.20], goal: [0.40, GOAL_Y, MIDDLE] },
    Configuration { start: [0.30, 0.00, 0.90], goal: [0.55, GOAL_Y, MIDDLE] },
];

/// The Panda's joints, in state order.
pub const ARM_JOINTS: [&str; 7] = [
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
];

/// The posture every reset starts from before the hand is driven to the
/// start (the scene's spring reference: hand level, pointing +y).
pub const NOMINAL_POSTURE: [f64; 7] = [0.0, 0.0, -0.3, -2.3, 1.3, 1.4, -1.8];

/// The hand's orientation: its approach axis (z) along world +y, its
/// fingers' axis (y) along world x, so hand x is world z.
pub const HAND_QUAT: [f64; 4] = [0.5, -0.5, -0.5, -0.5];

/// Steps per episode: the longest expert route takes about 100.
pub const HORIZON: usize = 150;

/// The task's spec for configuration 0 (`spec_at` picks another).
pub fn spec(base: TaskSpec) -> TaskSpec {
    let c = CONFIGURATIONS[0];
    TaskSpec {
        tcp_sites: vec!["tcp".into()],
        object: ObjectPoint::site("goal"),
        goal_site: "goal".into(),
        goal_axis: GoalAxis::All,
        success_threshold: 0.05,
        hand_init: c.start,
        // The TCP's box: above the table, short of the shelf's back panel.
        hand_low: [-0.2, -0.4, 0.05],
        hand_high: [1.0, 0.70, 1.0],
        fixture_body: Some("goal_marker".into()),
        object_low: c.goal,
        object_high: c.goal,
        object_joint: None,
        object_joint_init: 0.0,
        reward_clip: true,
        horizon: HORIZON,
        arm_joints: ARM_JOINTS.map(String::from).to_vec(),
        fingers: Fingers::Actuators(["finger_right".into(), "finger_left".into()]),
        hand_quat: HAND_QUAT,
        arm_init: Some(NOMINAL_POSTURE),
        settle_steps: 60,
        obstacle_bodies: vec!["table".into(), "shelf".into()],
        no_object: true,
        ..base
    }
}

/// Configuration `index` of the task (its start and goal in `spec`).
pub fn spec_at(spec: TaskSpec, index: usize) -> TaskSpec {
    let c = CONFIGURATIONS[index];
    TaskSpec {
        hand_init: c.start,
        object_low: c.goal,
        object_high: c.goal,
        ..spec
    }
}

/// In front of the shelf, the TCP lines up with the goal before it enters.
const PORTAL_Y: f64 = 0.30;
/// Past this depth the TCP is in the opening and goes straight on.
const INSIDE_Y: f64 = 0.36;
/// How closely the TCP must line up (x and z) before it enters.
const ALIGNED: f64 = 0.015;

/// Route: first to the portal, a point in front of the opening at the
/// goal's x and z (holding its depth if it is already past it), then straight in
/// along +y. A TCP already inside the opening, or lined up, heads for the goal.
pub fn waypoint(f: &Feedback) -> [f64; 3] {
    let (t, g) = (f.tcp, f.goal);
    let lined_up = (t[0] - g[0]).abs() < ALIGNED && (t[2] - g[2]).abs() < ALIGNED;
    if t[1] > INSIDE_Y || lined_up {
        g
    } else {
        [g[0], t[1].max(PORTAL_Y), g[2]]
    }
}
