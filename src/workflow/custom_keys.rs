//! The keys of `[task]` that only `kind = "custom"` takes: how to tell
//! each is set, whether it is required, what it holds and an example line
//! (validation's messages quote them).

use super::schema::TaskConfig;
use crate::types::{Choice, GoalAxis};

/// One key of a custom task: how to tell it is set, whether it is
/// required, what it holds and an example line.
pub(super) struct CustomKey {
    pub(super) name: &'static str,
    pub(super) given: fn(&TaskConfig) -> bool,
    pub(super) required: bool,
    pub(super) expected: fn() -> String,
    pub(super) example: &'static str,
}

const fn key(
    name: &'static str,
    given: fn(&TaskConfig) -> bool,
    required: bool,
    expected: fn() -> String,
    example: &'static str,
) -> CustomKey {
    CustomKey {
        name,
        given,
        required,
        expected,
        example,
    }
}

pub(super) fn position() -> String {
    "a position [x, y, z] in metres".into()
}

fn site() -> String {
    "a site name".into()
}

/// The keys of `[task]` that only `kind = "custom"` takes, in file order.
pub(super) const CUSTOM_KEYS: [CustomKey; 18] = [
    key(
        "tcp_sites",
        |t| t.tcp_sites.is_some(),
        true,
        || "an array of site names (the TCP is their mean)".into(),
        "tcp_sites = [\"rightEndEffector\", \"leftEndEffector\"]",
    ),
    // One of object_site and object_body is required (validate checks).
    key(
        "object_site",
        |t| t.object_site.is_some(),
        false,
        site,
        "object_site = \"handle\"",
    ),
    key(
        "object_body",
        |t| t.object_body.is_some(),
        false,
        || "a body name".into(),
        "object_body = \"drawer_link\"",
    ),
    key(
        "object_offset",
        |t| t.object_offset.is_some(),
        false,
        || "an offset [x, y, z] in metres, in world axes".into(),
        "object_offset = [0.0, -0.16, 0.05]",
    ),
    key(
        "goal_site",
        |t| t.goal_site.is_some(),
        true,
        site,
        "goal_site = \"goal\"",
    ),
    key(
        "goal_axis",
        |t| t.goal_axis.is_some(),
        true,
        || format!("one of: {}", GoalAxis::spellings().join(", ")),
        "goal_axis = \"y\"",
    ),
    key(
        "success_threshold",
        |t| t.success_threshold.is_some(),
        true,
        || "a distance in metres".into(),
        "success_threshold = 0.05",
    ),
    key(
        "hand_init",
        |t| t.hand_init.is_some(),
        true,
        position,
        "hand_init = [0.0, 0.6, 0.2]",
    ),
    key(
        "fixture_body",
        |t| t.fixture_body.is_some(),
        true,
        || "a body name (a mocap body or a static one)".into(),
        "fixture_body = \"drawer\"",
    ),
    key(
        "object_low",
        |t| t.object_low.is_some(),
        true,
        position,
        "object_low = [-0.1, 0.9, 0.04]",
    ),
    key(
        "object_high",
        |t| t.object_high.is_some(),
        true,
        position,
        "object_high = [0.1, 0.9, 0.04]",
    ),
    key(
        "object_joint",
        |t| t.object_joint.is_some(),
        false,
        || "a joint name".into(),
        "object_joint = \"goal_slidey\"",
    ),
    key(
        "object_joint_init",
        |t| t.object_joint_init.is_some(),
        false,
        || "a joint position".into(),
        "object_joint_init = 0.0",
    ),
    key(
        "arm_joints",
        |t| t.arm_joints.is_some(),
        false,
        || "an array of the arm's 7 joint names".into(),
        "arm_joints = [\"right_j0\", \"right_j1\", \"right_j2\", \"right_j3\", \"right_j4\", \"right_j5\", \"right_j6\"]",
    ),
    key(
        "finger_actuators",
        |t| t.finger_actuators.is_some(),
        false,
        || "two actuator names, [right, left]".into(),
        "finger_actuators = [\"r_close\", \"l_close\"]",
    ),
    key(
        "finger_joints",
        |t| t.finger_joints.is_some(),
        false,
        || "two joint names, [right, left], each driven by an actuator".into(),
        "finger_joints = [\"r_close\", \"l_close\"]",
    ),
    key(
        "reset_weld",
        |t| t.reset_weld.is_some(),
        false,
        || "true or false".into(),
        "reset_weld = true",
    ),
    key(
        "settle_steps",
        |t| t.settle_steps.is_some(),
        false,
        || "a number of control steps".into(),
        "settle_steps = 50",
    ),
];
