//! MuJoCo simulation: FFI, model/data ownership, tasks and the
//! Meta-World-style env.
//!
//! Owns every `unsafe` of crto (in `ffi` and `model`). Knows nothing of
//! LLMs, the optimiser, the runner or the UI.

#[allow(unsafe_code)]
mod data;
mod env;
mod expert;
#[allow(unsafe_code)]
mod ffi;
#[allow(unsafe_code)]
mod model;
#[allow(unsafe_code)]
pub mod render;
mod tap;
mod task;
mod tasks;

use std::path::PathBuf;

pub use data::{Contact, Data, SceneState, Warning};
pub use env::{
    ACTION_SCALE, ARM_JOINTS, Action, Clearance, Env, FRAME_SKIP, Feedback, HAND_START_TOLERANCE,
    RESET_SETTLE_STEPS,
};
pub use expert::expert_action;
pub use model::{Model, ObjKind, mujoco_version, mujoco_versions};
pub use tap::{FILM_FRAMES, Film, SceneTap};
pub use task::{
    Fingers, GoalAxis, HAND_HIGH, HAND_LOW, META_WORLD_HAND_QUAT, ObjectPoint, SAWYER_ARM_JOINTS,
    TaskKind, TaskSpec,
};
pub use tasks::panda_shelf;

/// What can go wrong in the simulator layer.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("scene file {} not found", path.display())]
    SceneNotFound { path: PathBuf },
    #[error("scene {} does not compile: {message}", path.display())]
    SceneCompile { path: PathBuf, message: String },
    #[error(
        "scene {} has no {kind} named `{name}`; it defines: {}",
        path.display(),
        if available.is_empty() { "none".to_owned() } else { available.join(", ") }
    )]
    MissingName {
        path: PathBuf,
        kind: &'static str,
        name: String,
        available: Vec<String>,
    },
    #[error("body `{body}` in scene {} is not a mocap body (add mocap=\"true\")", path.display())]
    NotMocap { path: PathBuf, body: String },
    #[error("no actuator in scene {} drives joint `{joint}` directly", path.display())]
    NoActuatorOnJoint { path: PathBuf, joint: String },
    #[error("the task resets the hand's weld, but scene {} has no weld on body `{body}`", path.display())]
    NoWeld { path: PathBuf, body: String },
    #[error(
        "in scene {}, after the reset's {settle_steps} settle steps the TCP is {distance:.2} m from \
         the task's hand_init {hand_init:?}: the hand does not follow its mocap target. If the \
         scene's weld on `mocap` has no relpose (as in Meta-World's files), set \
         task.reset_weld = true; if the arm needs longer to get there, raise task.settle_steps",
        path.display()
    )]
    HandNotAtStart {
        path: PathBuf,
        settle_steps: usize,
        distance: f64,
        hand_init: [f64; 3],
    },
    #[error("task {task} names {count} arm joints; the state has exactly 7")]
    ArmJoints { task: String, count: usize },
    #[error("task {task} names no TCP site")]
    NoTcpSites { task: String },
    #[error(
        "action {action:?} at step {step} has a non-finite value at index {index}; it was not applied"
    )]
    NonFiniteAction {
        step: usize,
        index: usize,
        action: [f64; 4],
    },
    #[error("the episode is over: all {horizon} steps were taken; reset first")]
    EpisodeOver { horizon: usize },
    #[error("step called before reset")]
    NotReset,
    #[error("the simulation became unstable at step {step} (MuJoCo reported bad accelerations)")]
    Unstable { step: usize },
}
