//! Button-press: push the button into the box along +y.
//! The task's whole definition: its spec (Meta-World v1, `docs/tasks.md`)
//! and its scripted expert's route.

use super::super::task::{ObjectPoint, TaskSpec};
use crate::types::Feedback;

/// The name workflows and the CLI use.
pub const NAME: &str = "button-press";
/// The shipped scene's file name inside `scenes/`.
pub const SCENE: &str = "button_press.xml";

/// The task's spec: the shared Meta-World parts in `base`, its own here.
pub fn spec(base: TaskSpec) -> TaskSpec {
    // v1: reachDist uses the left fingertip only; pressDist is along y.
    TaskSpec {
        tcp_sites: vec!["leftEndEffector".into()],
        object: ObjectPoint::site("buttonStart"),
        goal_site: "hole".into(),
        success_threshold: 0.02,
        fixture_body: Some("box".into()),
        object_low: [-0.1, 0.8, 0.05],
        object_high: [0.1, 0.9, 0.05],
        object_joint: Some("goal_slidey".into()),
        object_joint_init: 0.0,
        ..base
    }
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
pub fn waypoint(f: &Feedback) -> [f64; 3] {
    let (t, o, g) = (f.tcp, f.object, f.goal);
    let z = o[2] - 0.01;
    let tolerance = if t[1] < o[1] - 0.03 { 0.01 } else { 0.03 };
    if (t[0] - o[0]).abs() > tolerance || (t[2] - z).abs() > tolerance {
        [o[0], o[1] - 0.05, z]
    } else {
        [o[0], g[1] - 0.01, z]
    }
}
