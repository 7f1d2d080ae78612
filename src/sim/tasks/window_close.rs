//! Window-close: slide the open window shut along -x.
//! The task's whole definition: its spec (Meta-World v1, `docs/tasks.md`)
//! and its scripted expert's route.

use super::super::expert::LEFT_FINGER_OFFSET_Y;
use super::super::task::{ObjectPoint, TaskSpec};
use crate::types::{Feedback, GoalAxis};

/// The name workflows and the CLI use.
pub const NAME: &str = "window-close";
/// The shipped scene's file name inside `scenes/`.
pub const SCENE: &str = "window_close.xml";

/// The task's spec: the shared Meta-World parts in `base`, its own here.
pub fn spec(base: TaskSpec) -> TaskSpec {
    // v1 threshold and target on a window that slides freely (the v1
    // geometry clamps it, see docs/tasks.md); closing is -x; v1's
    // reward is not clipped at zero for this task.
    TaskSpec {
        object: ObjectPoint::site("handleCloseStart"),
        goal_axis: GoalAxis::X,
        success_threshold: 0.05,
        fixture_body: Some("window_frame".into()),
        object_low: [0.0, 0.75, 0.15],
        object_high: [0.0, 0.9, 0.15],
        object_joint: Some("window_slidex".into()),
        object_joint_init: 0.0,
        reward_clip: false,
        ..base
    }
}

/// Window-close: the TCP is the finger mean; the object is
/// `handleCloseStart` (2 cm on the +x side of the pane's handle), the goal
/// is 0.18 m to the -x side of the open pane; closing is -x.
///
/// Route: the left fingertip works at the handle's y (TCP at object y -
/// 0.05) and 3 cm below the object, which keeps the hand's rail above the
/// handle and the other finger clear of the pane. First get on the +x side
/// of the handle at that height, 5 cm short of the handle in y (waypoint
/// 3 cm beyond the object in x); then move in y onto the handle line; then
/// push along -x toward 2 cm past the goal.
pub fn waypoint(f: &Feedback) -> [f64; 3] {
    let (t, o, g) = (f.tcp, f.object, f.goal);
    let z = o[2] - 0.03;
    let y = o[1] - LEFT_FINGER_OFFSET_Y;
    if t[0] <= o[0] - 0.008 || (t[2] - z).abs() > 0.03 {
        [o[0] + 0.03, y - 0.05, z]
    } else if (t[1] - y).abs() > 0.012 {
        [o[0] + 0.03, y, z]
    } else {
        [g[0] - 0.02, y, z]
    }
}
