//! Drawer-close: push the open drawer shut along +y.
//! The task's whole definition: its spec (Meta-World v1, `docs/tasks.md`)
//! and its scripted expert's route.

use super::super::expert::LEFT_FINGER_OFFSET_Y;
use super::super::task::{ObjectPoint, TaskSpec};
use crate::types::Feedback;

/// The name workflows and the CLI use.
pub const NAME: &str = "drawer-close";
/// The shipped scene's file name inside `scenes/`.
pub const SCENE: &str = "drawer_close.xml";

/// The task's spec: the shared Meta-World parts in `base`, its own here.
pub fn spec(base: TaskSpec) -> TaskSpec {
    // v1: the drawer starts fully open (q = -0.2); closing is +y.
    TaskSpec {
        object: ObjectPoint::site("handle"),
        success_threshold: 0.06,
        fixture_body: Some("drawer".into()),
        object_low: [-0.1, 0.9, 0.04],
        object_high: [0.1, 0.9, 0.04],
        object_joint: Some("goal_slidey".into()),
        object_joint_init: -0.2,
        ..base
    }
}

/// Drawer-close: the TCP is the finger mean; the object is the handle centre
/// (it starts 0.2 m out, at y = goal - 0.2), the goal is the closed handle
/// position.
///
/// Route: while the TCP is less than 4 cm in front of the handle (at reset
/// the hand is above the open drawer), rise to 15 cm above the handle, then
/// move to 10 cm in front of it at that height. In front, descend so the
/// left fingertip is 1.5 cm below the handle centre, aligned in x; once
/// aligned within 1.5 cm (3 cm once at the handle), push along +y toward
/// 2 cm in front of the goal (the left fingertip 3 cm past it), which
/// slides the drawer shut against its stop.
pub fn waypoint(f: &Feedback) -> [f64; 3] {
    let (t, o, g) = (f.tcp, f.object, f.goal);
    let z = o[2] - 0.015;
    let standoff = o[1] - 2.0 * LEFT_FINGER_OFFSET_Y;
    let above = o[2] + 0.15;
    if t[1] > o[1] - 0.04 {
        if t[2] < o[2] + 0.1 {
            [t[0], t[1], above]
        } else {
            [o[0], standoff, above]
        }
    } else {
        let tolerance = if t[1] < o[1] - 0.075 { 0.015 } else { 0.03 };
        if (t[0] - o[0]).abs() > tolerance || (t[2] - z).abs() > tolerance {
            [o[0], standoff, z]
        } else {
            [o[0], g[1] - 0.02, z]
        }
    }
}
