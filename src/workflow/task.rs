//! `[task]`: which task the scene implements, and for `kind = "custom"`
//! the parts the workflow names (`custom_keys.rs` lists their keys).

use std::fmt;
use std::path::PathBuf;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::sim;
use crate::types::GoalAxis;

/// Which task the scene implements: one of `sim`'s shipped tasks (their
/// names are theirs), or a custom one whose parts the workflow names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    Shipped(sim::TaskKind),
    /// Any MJCF whose hand is welded to a mocap body; the workflow names its parts.
    Custom,
}

impl TaskKind {
    /// The spelling of the custom kind.
    pub const CUSTOM: &'static str = "custom";

    /// The spelling used in workflow files.
    pub fn as_str(self) -> &'static str {
        match self {
            TaskKind::Shipped(kind) => kind.name(),
            TaskKind::Custom => TaskKind::CUSTOM,
        }
    }

    pub fn from_name(name: &str) -> Option<TaskKind> {
        match name {
            TaskKind::CUSTOM => Some(TaskKind::Custom),
            _ => sim::TaskKind::from_name(name).map(TaskKind::Shipped),
        }
    }

    /// Every spelling: the shipped tasks, then `custom`.
    pub fn spellings() -> Vec<String> {
        let shipped = sim::TaskKind::ALL.iter().map(|k| k.name().to_owned());
        shipped.chain([TaskKind::CUSTOM.to_owned()]).collect()
    }

    /// The sites a scene must define for this kind (from `sim`'s task
    /// spec); empty for `Custom`, whose sites the workflow names.
    pub fn required_sites(self) -> Vec<String> {
        match self {
            TaskKind::Shipped(kind) => kind
                .spec()
                .required_sites()
                .into_iter()
                .map(str::to_owned)
                .collect(),
            TaskKind::Custom => Vec::new(),
        }
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for TaskKind {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for TaskKind {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        TaskKind::from_name(&s).ok_or_else(|| {
            static NAMES: std::sync::OnceLock<Vec<&'static str>> = std::sync::OnceLock::new();
            let names = NAMES.get_or_init(|| {
                let shipped = sim::TaskKind::ALL.iter().map(|k| k.name());
                shipped.chain([TaskKind::CUSTOM]).collect()
            });
            serde::de::Error::unknown_variant(&s, names)
        })
    }
}

/// `[task]`: the scene and, for `kind = "custom"`, its parts.
///
/// The `Option` keys are for `kind = "custom"` only, and rejected for the
/// shipped kinds, whose parts are fixed in `sim`. `custom_keys.rs` says
/// which are required (one of `object_site` and `object_body` is).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    pub kind: TaskKind,
    /// The MJCF scene; absolute after loading.
    pub scene: PathBuf,
    /// T: steps per episode, >= 1.
    #[serde(default = "default_horizon")]
    pub horizon: usize,
    /// Which of the task's fixed start-to-goal configurations to run
    /// (panda-shelf: 0..=9); the other tasks have one, 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub configuration: usize,
    /// The tool centre point is the mean of these sites.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcp_sites: Option<Vec<String>>,
    /// The object is this site's position...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_site: Option<String>,
    /// ...or this body's frame origin plus `object_offset` (world axes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_body: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_offset: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_site: Option<String>,
    /// The axis goalDist is measured along, or `all` for the 3-D distance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_axis: Option<GoalAxis>,
    /// Success when goalDist < this (m), > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_threshold: Option<f64>,
    /// Hand start position (m, world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_init: Option<[f64; 3]>,
    /// The body placed at the drawn object position: a mocap body, or a
    /// static one whose position is set in the run's copy of the model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture_body: Option<String>,
    /// The object position is drawn uniformly in [object_low, object_high].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_low: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_high: Option<[f64; 3]>,
    /// A joint set to `object_joint_init` at reset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_joint: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_joint_init: Option<f64>,
    /// The arm's seven joints, in state order (default: the Sawyer's
    /// `right_j0`..`right_j6`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_joints: Option<Vec<String>>,
    /// The finger actuators `[right, left]` by name (default
    /// `["r_close", "l_close"]`)...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finger_actuators: Option<[String; 2]>,
    /// ...or by the joints they drive, for unnamed actuators.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finger_joints: Option<[String; 2]>,
    /// Reset the hand weld's relative pose to the identity at load, as
    /// Meta-World does (default false: the scene's own pose).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reset_weld: Option<bool>,
    /// Control steps that drive the hand to `hand_init` on reset (default 10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settle_steps: Option<usize>,
}

fn default_horizon() -> usize {
    200
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The parts of a custom task, all present (see [`TaskConfig::custom`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CustomTask {
    pub tcp_sites: Vec<String>,
    pub object: sim::ObjectPoint,
    pub goal_site: String,
    pub goal_axis: GoalAxis,
    pub success_threshold: f64,
    pub hand_init: [f64; 3],
    pub fixture_body: String,
    pub object_low: [f64; 3],
    pub object_high: [f64; 3],
    /// The joint and its value at reset.
    pub object_joint: Option<(String, f64)>,
    pub arm_joints: Vec<String>,
    pub fingers: sim::Fingers,
    pub reset_weld: bool,
    pub settle_steps: usize,
}

impl TaskConfig {
    /// The custom task's parts, when `kind = "custom"` and every required key
    /// is set (always so after [`validate`](super::validate) succeeded).
    pub fn custom(&self) -> Option<CustomTask> {
        if self.kind != TaskKind::Custom {
            return None;
        }
        Some(CustomTask {
            tcp_sites: self.tcp_sites.clone()?,
            object: match (&self.object_site, &self.object_body) {
                (Some(site), None) => sim::ObjectPoint::Site(site.clone()),
                (None, Some(body)) => sim::ObjectPoint::Body {
                    name: body.clone(),
                    offset: self.object_offset.unwrap_or([0.0; 3]),
                },
                _ => return None,
            },
            goal_site: self.goal_site.clone()?,
            goal_axis: self.goal_axis?,
            success_threshold: self.success_threshold?,
            hand_init: self.hand_init?,
            fixture_body: self.fixture_body.clone()?,
            object_low: self.object_low?,
            object_high: self.object_high?,
            object_joint: self
                .object_joint
                .clone()
                .map(|j| (j, self.object_joint_init.unwrap_or(0.0))),
            arm_joints: (self.arm_joints.clone())
                .unwrap_or_else(|| sim::SAWYER_ARM_JOINTS.map(String::from).to_vec()),
            fingers: match (&self.finger_actuators, &self.finger_joints) {
                (_, Some(joints)) => sim::Fingers::OfJoints(joints.clone()),
                (Some(names), None) => sim::Fingers::Actuators(names.clone()),
                (None, None) => sim::Fingers::Actuators(["r_close".into(), "l_close".into()]),
            },
            reset_weld: self.reset_weld.unwrap_or(false),
            settle_steps: self.settle_steps.unwrap_or(sim::RESET_SETTLE_STEPS),
        })
    }
}
