//! From a validated [`Workflow`] to what the runner's phases take: the task
//! spec, the initial controller on crto's state and the method's plan; the
//! MuJoCo-backed [`SceneInspector`] that validation reads scenes with; and
//! [`preflight`], the run's own set-up without the run, for `crto check`.
//! (The optimiser's settings are `LqrConfig::lgc_config`, the cost is
//! `task_cost`.)

use std::path::Path;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};

use super::RunError;
use super::agent::llm_agent;
use super::rollout::{ACTION_DIM, STATE_DIM, TCP};
use crate::lgc::{self, HoldGuess, InitKind, LinearGaussianController};
use crate::llm::Cancel;
use crate::sim::{self, ACTION_SCALE, Model, ObjKind, TaskSpec};
use crate::workflow::{self, Method, SceneInspector, Workflow};

/// What `crto run` sets up before its first step, done the same way but
/// without running: the scene compiled and bound as the env binds it (the
/// arm's joints and actuators, the mocap weld, the fixture, the sites) and
/// reset once; for a method with an LLM phase, the provider's backend
/// built (no request is sent), the prompt templates rendered with the
/// task's facts and the demos read. `crto check` calls it, so a workflow
/// that checks is one that starts.
pub fn preflight(wf: &Workflow) -> Result<(), RunError> {
    let spec = task_spec(wf);
    let model = Arc::new(Model::from_xml(&wf.task.scene)?);
    let mut env = sim::Env::new(model, spec.clone())?;
    let start = env.reset(wf.seed);
    env.check_start(&start)?;
    if MethodPlan::of(wf, &spec).llm_steps.is_some() {
        llm_agent(&wf.llm, &wf.prompts, &spec, Cancel::default())?;
    }
    Ok(())
}

/// The task a workflow runs, as the env takes it.
pub fn task_spec(wf: &Workflow) -> TaskSpec {
    let task = &wf.task;
    let shipped = match task.kind {
        workflow::TaskKind::Shipped(kind) => Some(kind),
        workflow::TaskKind::Custom => None,
    };
    let mut spec = match (shipped, task.custom()) {
        (Some(kind), _) => kind.spec_at(task.configuration),
        (None, Some(custom)) => {
            let (object_joint, object_joint_init) = match custom.object_joint {
                Some((joint, init)) => (Some(joint), init),
                None => (None, 0.0),
            };
            TaskSpec {
                name: wf.name.clone(),
                kind: None,
                tcp_sites: custom.tcp_sites,
                object: custom.object,
                goal_site: custom.goal_site,
                goal_axis: custom.goal_axis,
                success_threshold: custom.success_threshold,
                hand_init: custom.hand_init,
                hand_low: sim::HAND_LOW,
                hand_high: sim::HAND_HIGH,
                fixture_body: Some(custom.fixture_body),
                object_low: custom.object_low,
                object_high: custom.object_high,
                object_joint,
                object_joint_init,
                reward_clip: true,
                horizon: task.horizon,
                arm_joints: custom.arm_joints,
                fingers: custom.fingers,
                hand_quat: sim::META_WORLD_HAND_QUAT,
                arm_init: None,
                settle_steps: custom.settle_steps,
                reset_weld: custom.reset_weld,
                obstacle_bodies: Vec::new(),
                no_object: false,
            }
        }
        (None, None) => unreachable!("validate() requires every part of a custom task"),
    };
    spec.horizon = task.horizon;
    spec
}

/// The initial controller (`lqr.init`, see [`crate::lgc::init`]) on crto's
/// state: the action moves the TCP's mocap target by `ACTION_SCALE` per
/// unit and nothing else moves; the `lqr` initialiser holds the TCP at its
/// start.
pub fn initial_controller(
    kind: InitKind,
    horizon: usize,
    init_var: f64,
    x0: &[f64; STATE_DIM],
) -> Result<LinearGaussianController, RunError> {
    let mut actuation = DMatrix::zeros(STATE_DIM, ACTION_DIM);
    for i in 0..3 {
        actuation[(TCP + i, i)] = ACTION_SCALE;
    }
    let guess = HoldGuess {
        actuation,
        held: (TCP..TCP + 3).collect(),
    };
    let x0 = DVector::from_column_slice(x0);
    Ok(lgc::initial_controller(
        kind, horizon, init_var, &x0, &guess,
    )?)
}

/// What a method runs, decided once from the workflow: the LLM phase (and
/// for how many steps), then the LQR loop (and for how many iterations).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MethodPlan {
    /// Steps of the LLM phase; `None` when the method has none.
    pub llm_steps: Option<usize>,
    /// Whether the LQR loop runs after it (or alone).
    pub lqr: bool,
    /// LQR iterations (0 without the loop).
    pub iterations: usize,
}

impl MethodPlan {
    /// - `lgc`: the loop alone, `lqr.iterations` iterations.
    /// - `crto`: `llm.steps` LLM steps, then the loop seeded with them.
    /// - `lcct`: the LLM for the whole horizon, no loop.
    pub fn of(wf: &Workflow, spec: &TaskSpec) -> MethodPlan {
        match wf.method {
            Method::Lgc => MethodPlan {
                llm_steps: None,
                lqr: true,
                iterations: wf.lqr.iterations,
            },
            Method::Crto => MethodPlan {
                llm_steps: Some(wf.llm.steps),
                lqr: true,
                iterations: wf.lqr.iterations,
            },
            Method::Lcct => MethodPlan {
                llm_steps: Some(spec.horizon),
                lqr: false,
                iterations: 0,
            },
        }
    }
}

/// `workflow::SceneInspector` backed by MuJoCo: compiles the scene and lists
/// its names.
pub struct MujocoInspector;

impl MujocoInspector {
    fn names(&self, scene: &Path, kind: ObjKind) -> Result<Vec<String>, String> {
        Model::from_xml(scene)
            .map(|m| m.names(kind))
            .map_err(|e| e.to_string())
    }
}

impl SceneInspector for MujocoInspector {
    fn sites(&self, scene: &Path) -> Result<Vec<String>, String> {
        self.names(scene, ObjKind::Site)
    }
    fn bodies(&self, scene: &Path) -> Result<Vec<String>, String> {
        self.names(scene, ObjKind::Body)
    }
    fn joints(&self, scene: &Path) -> Result<Vec<String>, String> {
        self.names(scene, ObjKind::Joint)
    }
    fn actuators(&self, scene: &Path) -> Result<Vec<String>, String> {
        self.names(scene, ObjKind::Actuator)
    }
}
