//! Scripted experts: one stateless policy per shipped task, in the spirit of
//! Meta-World's scripted policies. Each maps the step's feedback (TCP,
//! object and goal positions) to an action; it is both a test oracle (it
//! reaches success well inside the 200-step horizon on every seed) and the
//! `oracle` LLM provider (it reads privileged positions: an oracle, not an LLM).
//!
//! Every policy is proportional control on a waypoint chosen by the phase
//! the positions imply (no memory): `u[0..3] = clip(GAIN * (waypoint - tcp))`
//! with the gripper held open (`u[3] = -1`). With the gripper open the
//! fingertips sit 0.05 m either side of the finger mean along y, and the
//! left fingertip (+y side) is the one that pushes.
//!
//! Each task's route (its waypoint) is in its module in `sim/tasks/`; the
//! geometry the constants come from is in `scenes/*.xml`.

use super::{Action, Feedback, TaskKind};

/// Proportional gain (action units per metre of waypoint error).
const GAIN: f64 = 10.0;
/// The gripper stays open: the fingers are then at ±0.05 m along y.
const GRIP_OPEN: f64 = -1.0;
/// With the gripper open, the left fingertip is this far (+y) from the
/// finger mean, the TCP of drawer-close and window-close.
pub(super) const LEFT_FINGER_OFFSET_Y: f64 = 0.05;

/// The expert's action for `task` given the latest feedback.
pub fn expert_action(task: TaskKind, feedback: &Feedback) -> Action {
    let waypoint = task.waypoint(feedback);
    let tcp = feedback.tcp;
    [
        (GAIN * (waypoint[0] - tcp[0])).clamp(-1.0, 1.0),
        (GAIN * (waypoint[1] - tcp[1])).clamp(-1.0, 1.0),
        (GAIN * (waypoint[2] - tcp[2])).clamp(-1.0, 1.0),
        GRIP_OPEN,
    ]
}
