//! Task definitions: which scene parts a task reads, how it measures
//! distance and success, and how its episodes are randomised.
//!
//! The three shipped tasks follow Meta-World v1 (`docs/tasks.md`); a custom
//! task names its own sites for any scene whose hand is welded to a mocap
//! body. A shipped task is one module in `sim/tasks/` (its name, scene,
//! spec and expert route) and one line in the registry in
//! `sim/tasks/mod.rs`; CONTRIBUTING.md lists the other files (scene,
//! prompts, workflows).

use serde::{Deserialize, Deserializer, Serialize, Serializer};

pub use super::tasks::TaskKind;
pub use crate::types::GoalAxis;

impl TaskKind {
    pub fn from_name(name: &str) -> Option<TaskKind> {
        TaskKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl std::fmt::Display for TaskKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for TaskKind {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for TaskKind {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        TaskKind::from_name(&name).ok_or_else(|| {
            let names: Vec<&str> = TaskKind::ALL.iter().map(|k| k.name()).collect();
            serde::de::Error::custom(format!(
                "unknown task `{name}`, expected one of: {}",
                names.join(", ")
            ))
        })
    }
}

/// Meta-World's hand (mocap) bounds for all three tasks.
pub const HAND_LOW: [f64; 3] = [-0.5, 0.40, 0.05];
pub const HAND_HIGH: [f64; 3] = [0.5, 1.0, 0.5];

/// Everything the env needs to run one task on one scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskSpec {
    pub name: String,
    /// The shipped task this spec came from (its expert applies), if any.
    pub kind: Option<TaskKind>,
    /// The TCP is the mean of these sites' positions.
    pub tcp_sites: Vec<String>,
    /// The manipulated object's point (reachDist is measured to it).
    pub object: ObjectPoint,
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
    /// A body placed at the drawn object position on reset: a mocap body
    /// (its mocap position is set) or a static one (its position in the
    /// env's own copy of the model is set, as Meta-World moves `body_pos`).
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
    /// The arm's seven joints, in state order.
    #[serde(default = "sawyer_arm_joints")]
    pub arm_joints: Vec<String>,
    /// The finger actuators `[right, left]`: right gets the grip `u3`, left `-u3`.
    #[serde(default = "sawyer_fingers")]
    pub fingers: Fingers,
    /// The hand's fixed orientation (w, x, y, z), held by the mocap.
    #[serde(default = "meta_world_hand_quat")]
    pub hand_quat: [f64; 4],
    /// Arm joint angles set on reset before the settle (`None`: the scene's qpos0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_init: Option<[f64; 7]>,
    /// Control steps that drive the hand to `hand_init` on reset.
    #[serde(default = "meta_world_settle_steps")]
    pub settle_steps: usize,
    /// At load, set the relative pose of each weld on the hand's mocap body
    /// to the identity, as Meta-World does: the hand's frame is held at the
    /// mocap target. Without it, MuJoCo holds the hand at the offset it had
    /// from the mocap body in the scene's `qpos0`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub reset_weld: bool,
    /// Bodies whose geoms are obstacles: an arm contact with one is a
    /// collision, and a collision at any step fails the episode.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacle_bodies: Vec<String>,
    /// A reaching task: nothing is moved, the object site is the goal, and
    /// goalDist is reachDist (TCP to goal, the full 3-D distance).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub no_object: bool,
}

/// Where the object is measured: a site, or a body's frame origin plus an
/// offset in world axes (Meta-World measures some objects so:
/// `get_body_com(name) + offset`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectPoint {
    Site(String),
    Body { name: String, offset: [f64; 3] },
}

impl ObjectPoint {
    pub fn site(name: &str) -> ObjectPoint {
        ObjectPoint::Site(name.to_owned())
    }
}

/// The two finger actuators `[right, left]`, by their names or by the
/// joints they drive (Meta-World's actuators have no names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fingers {
    Actuators([String; 2]),
    /// The actuators whose transmission is each of these joints.
    OfJoints([String; 2]),
}

/// The Sawyer arm's joints, in state order.
pub const SAWYER_ARM_JOINTS: [&str; 7] = [
    "right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6",
];

/// The hand's orientation in the Meta-World tasks: Meta-World's `[1, 0, 1, 0]`, normalised.
pub const META_WORLD_HAND_QUAT: [f64; 4] = [
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
];

/// Control steps of Meta-World v1's reset settle.
pub const META_WORLD_SETTLE_STEPS: usize = 10;

fn sawyer_arm_joints() -> Vec<String> {
    SAWYER_ARM_JOINTS.map(String::from).to_vec()
}

fn sawyer_fingers() -> Fingers {
    Fingers::Actuators(["r_close".into(), "l_close".into()])
}

fn meta_world_hand_quat() -> [f64; 4] {
    META_WORLD_HAND_QUAT
}

fn meta_world_settle_steps() -> usize {
    META_WORLD_SETTLE_STEPS
}

impl TaskSpec {
    /// What the three Meta-World tasks share: the finger-mean TCP, the
    /// `goal` site, the y axis, the hand's start and bounds, a clipped
    /// reward and 200 steps. Each task module overrides its own parts.
    pub(super) fn meta_world(kind: TaskKind) -> TaskSpec {
        TaskSpec {
            name: kind.name().to_owned(),
            kind: Some(kind),
            tcp_sites: vec!["rightEndEffector".into(), "leftEndEffector".into()],
            object: ObjectPoint::site(""),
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
            arm_joints: sawyer_arm_joints(),
            fingers: sawyer_fingers(),
            hand_quat: META_WORLD_HAND_QUAT,
            arm_init: None,
            settle_steps: META_WORLD_SETTLE_STEPS,
            reset_weld: false,
            obstacle_bodies: Vec::new(),
            no_object: false,
        }
    }

    /// Every site this task reads.
    pub fn required_sites(&self) -> Vec<&str> {
        let mut sites: Vec<&str> = self.tcp_sites.iter().map(String::as_str).collect();
        if let ObjectPoint::Site(site) = &self.object {
            sites.push(site);
        }
        sites.push(&self.goal_site);
        sites
    }
}
