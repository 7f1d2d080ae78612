//! Task definitions: which scene parts a task reads, how it measures
//! distance and success, and how its episodes are randomised.
//!
//! The three shipped tasks follow Meta-World v1 (`docs/tasks.md`); a custom
//! task names its own sites for any scene whose hand is welded to a mocap
//! body. Adding a task is one constructor here and one registry line in
//! [`TaskKind`].

use serde::{Deserialize, Serialize};

/// The shipped tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    ButtonPress,
    DrawerClose,
    WindowClose,
}

impl TaskKind {
    pub const ALL: [TaskKind; 3] = [
        TaskKind::ButtonPress,
        TaskKind::DrawerClose,
        TaskKind::WindowClose,
    ];

    /// The task's name as the CLI and workflow files spell it.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::ButtonPress => "button-press",
            TaskKind::DrawerClose => "drawer-close",
            TaskKind::WindowClose => "window-close",
        }
    }

    /// The shipped scene's file name inside `scenes/`.
    pub fn scene_file(self) -> &'static str {
        match self {
            TaskKind::ButtonPress => "button_press.xml",
            TaskKind::DrawerClose => "drawer_close.xml",
            TaskKind::WindowClose => "window_close.xml",
        }
    }

    pub fn from_name(name: &str) -> Option<TaskKind> {
        TaskKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The Meta-World v1 specification of this task.
    pub fn spec(self) -> TaskSpec {
        let base = TaskSpec {
            name: self.name().to_owned(),
            kind: Some(self),
            tcp_sites: vec!["rightEndEffector".into(), "leftEndEffector".into()],
            object_site: String::new(),
            goal_site: "goal".into(),
            goal_axis: GoalAxis::Y,
            success_threshold: 0.0,
            hand_init: [0.0, 0.6, 0.2],
            hand_low: HAND_LOW,
            hand_high: HAND_HIGH,
            fixture_body: None,
            object_low: [0.0; 3],
            object_high: [0.0; 3],
            object_joint: None,
            object_joint_init: 0.0,
            reward_clip: true,
            horizon: 200,
        };
        match self {
            // v1: reachDist uses the left fingertip only; pressDist is along y.
            TaskKind::ButtonPress => TaskSpec {
                tcp_sites: vec!["leftEndEffector".into()],
                object_site: "buttonStart".into(),
                goal_site: "hole".into(),
                success_threshold: 0.02,
                fixture_body: Some("box".into()),
                object_low: [-0.1, 0.8, 0.05],
                object_high: [0.1, 0.9, 0.05],
                object_joint: Some("goal_slidey".into()),
                object_joint_init: 0.0,
                ..base
            },
            // v1: the drawer starts fully open (q = -0.2); closing is +y.
            TaskKind::DrawerClose => TaskSpec {
                object_site: "handle".into(),
                success_threshold: 0.06,
                fixture_body: Some("drawer".into()),
                object_low: [-0.1, 0.9, 0.04],
                object_high: [0.1, 0.9, 0.04],
                object_joint: Some("goal_slidey".into()),
                object_joint_init: -0.2,
                ..base
            },
            // v1 threshold and target on a window that slides freely (the v1
            // geometry clamps it, see docs/tasks.md); closing is -x; v1's
            // reward is not clipped at zero for this task.
            TaskKind::WindowClose => TaskSpec {
                object_site: "handleCloseStart".into(),
                goal_axis: GoalAxis::X,
                success_threshold: 0.05,
                fixture_body: Some("window_frame".into()),
                object_low: [0.0, 0.75, 0.15],
                object_high: [0.0, 0.9, 0.15],
                object_joint: Some("window_slidex".into()),
                object_joint_init: 0.0,
                reward_clip: false,
                ..base
            },
        }
    }
}

impl std::fmt::Display for TaskKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Meta-World's hand (mocap) bounds for all three tasks.
pub const HAND_LOW: [f64; 3] = [-0.5, 0.40, 0.05];
pub const HAND_HIGH: [f64; 3] = [0.5, 1.0, 0.5];

/// Along which axis goalDist is measured, or the full 3-D distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalAxis {
    X,
    Y,
    Z,
    All,
}

impl GoalAxis {
    /// The coordinate index, or `None` for the full distance.
    pub fn index(self) -> Option<usize> {
        match self {
            GoalAxis::X => Some(0),
            GoalAxis::Y => Some(1),
            GoalAxis::Z => Some(2),
            GoalAxis::All => None,
        }
    }
}

/// Everything the env needs to run one task on one scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskSpec {
    pub name: String,
    /// The shipped task this spec came from (its expert applies), if any.
    pub kind: Option<TaskKind>,
    /// The TCP is the mean of these sites' positions.
    pub tcp_sites: Vec<String>,
    /// The manipulated object (reachDist is measured to it).
    pub object_site: String,
    /// The target the object must reach (goalDist is measured to it).
    pub goal_site: String,
    pub goal_axis: GoalAxis,
    /// Success when goalDist <= this (metres).
    pub success_threshold: f64,
    /// Where the hand is driven on reset.
    pub hand_init: [f64; 3],
    /// The mocap target of the hand is clipped to this box.
    pub hand_low: [f64; 3],
    pub hand_high: [f64; 3],
    /// A mocap body placed at the drawn object position on reset.
    pub fixture_body: Option<String>,
    /// The object position is drawn uniformly from this box by the seed.
    pub object_low: [f64; 3],
    pub object_high: [f64; 3],
    /// A joint of the object set to `object_joint_init` on reset.
    pub object_joint: Option<String>,
    pub object_joint_init: f64,
    /// Meta-World v1 clips the manipulation reward at zero (all but window).
    pub reward_clip: bool,
    /// Steps per episode (T).
    pub horizon: usize,
}

impl TaskSpec {
    /// Every site this task reads.
    pub fn required_sites(&self) -> Vec<&str> {
        let mut sites: Vec<&str> = self.tcp_sites.iter().map(String::as_str).collect();
        sites.push(&self.object_site);
        sites.push(&self.goal_site);
        sites
    }
}
