//! Scripted experts: one stateless policy per shipped task, in the spirit of
//! Meta-World's scripted policies. Each maps the step's feedback (TCP,
//! object and goal positions) to an action; it is both a test oracle (it
//! reaches success well inside the 200-step horizon on every seed) and the
//! `scripted` LLM provider.
//!
//! Every policy is proportional control on a waypoint chosen by the phase
//! the positions imply (no memory): `u[0..3] = clip(GAIN * (waypoint - tcp))`
//! with the gripper held open (`u[3] = -1`). With the gripper open the
//! fingertips sit 0.05 m either side of the finger mean along y, and the
//! left fingertip (+y side) is the one that pushes.
//!
//! The geometry the constants come from is in `scenes/*.xml`.

use super::{Action, Feedback, TaskKind};

/// Proportional gain (action units per metre of waypoint error).
const GAIN: f64 = 10.0;
/// The gripper stays open: the fingers are then at ±0.05 m along y.
const GRIP_OPEN: f64 = -1.0;
/// With the gripper open, the left fingertip is this far (+y) from the
/// finger mean, the TCP of drawer-close and window-close.
const LEFT_FINGER_OFFSET_Y: f64 = 0.05;

/// The expert's action for `task` given the latest feedback.
pub fn expert_action(task: TaskKind, feedback: &Feedback) -> Action {
    let waypoint = match task {
        TaskKind::ButtonPress => button_press(feedback),
        TaskKind::DrawerClose => drawer_close(feedback),
        TaskKind::WindowClose => window_close(feedback),
    };
    let tcp = feedback.tcp;
    [
        (GAIN * (waypoint[0] - tcp[0])).clamp(-1.0, 1.0),
        (GAIN * (waypoint[1] - tcp[1])).clamp(-1.0, 1.0),
        (GAIN * (waypoint[2] - tcp[2])).clamp(-1.0, 1.0),
        GRIP_OPEN,
    ]
}

/// Button-press: the TCP is the left fingertip; the object is `buttonStart`
/// (the button's front face centre), the goal is `hole`.
///
/// Route: the fingertip aims 1 cm below the button axis (the finger then
/// covers the button face) and 5 cm in front of the face; once it is within
/// 1 cm of that line in x and z (3 cm once it is at the face, so a press in
/// progress is not abandoned), it pushes along +y toward 1 cm in front of
/// the hole: the button slides 4.5-5 cm to its stop (success needs 3 cm)
/// and the hand's rail stays clear of the box front.
fn button_press(f: &Feedback) -> [f64; 3] {
    let (t, o, g) = (f.tcp, f.object, f.goal);
    let z = o[2] - 0.01;
    let tolerance = if t[1] < o[1] - 0.03 { 0.01 } else { 0.03 };
    if (t[0] - o[0]).abs() > tolerance || (t[2] - z).abs() > tolerance {
        [o[0], o[1] - 0.05, z]
    } else {
        [o[0], g[1] - 0.01, z]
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
fn drawer_close(f: &Feedback) -> [f64; 3] {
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
fn window_close(f: &Feedback) -> [f64; 3] {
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
