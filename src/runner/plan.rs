//! From a validated [`Workflow`] to what the runner's phases take: the task
//! spec, the optimiser's configuration, the cost and the initial controller.
//! This is the one place that reads the whole workflow.

use std::path::Path;

use nalgebra::{DMatrix, DVector};

use super::RunError;
use super::rollout::{ACTION_DIM, STATE_DIM, TCP};
use super::task_cost::CostWeights;
use crate::lgc::{
    Curvature, GmmPriorConfig, LgcConfig, LinearDynamics, LinearGaussianController, PriorKind,
    QuadraticCostModel, Ramp, RampKind, lqr,
};
use crate::sim::{self, ACTION_SCALE, GoalAxis, Model, ObjKind, TaskSpec};
use crate::workflow::{self, InitKind, SceneInspector, Workflow};

/// The task a workflow runs, as the env takes it.
pub fn task_spec(wf: &Workflow) -> TaskSpec {
    let task = &wf.task;
    let shipped = match task.kind {
        workflow::TaskKind::ButtonPress => Some(sim::TaskKind::ButtonPress),
        workflow::TaskKind::DrawerClose => Some(sim::TaskKind::DrawerClose),
        workflow::TaskKind::WindowClose => Some(sim::TaskKind::WindowClose),
        workflow::TaskKind::Custom => None,
    };
    let mut spec = match (shipped, task.custom()) {
        (Some(kind), _) => kind.spec(),
        (None, Some(custom)) => {
            let (object_joint, object_joint_init) = match custom.object_joint {
                Some((joint, init)) => (Some(joint), init),
                None => (None, 0.0),
            };
            TaskSpec {
                name: wf.name.clone(),
                kind: None,
                tcp_sites: custom.tcp_sites,
                object_site: custom.object_site,
                goal_site: custom.goal_site,
                goal_axis: match custom.goal_axis {
                    workflow::GoalAxis::X => GoalAxis::X,
                    workflow::GoalAxis::Y => GoalAxis::Y,
                    workflow::GoalAxis::Z => GoalAxis::Z,
                    workflow::GoalAxis::All => GoalAxis::All,
                },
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
            }
        }
        (None, None) => unreachable!("validate() requires every part of a custom task"),
    };
    spec.horizon = task.horizon;
    spec
}

pub fn cost_weights(wf: &Workflow) -> CostWeights {
    let c = &wf.cost;
    CostWeights {
        w_u: c.w_u,
        w_reach: c.w_reach,
        w_goal: c.w_goal,
        l1: c.l1,
        l2: c.l2,
        alpha: c.alpha,
        ramp: Ramp {
            kind: match c.ramp {
                workflow::Ramp::Constant => RampKind::Constant,
                workflow::Ramp::Linear => RampKind::Linear,
                workflow::Ramp::Quadratic => RampKind::Quadratic,
                workflow::Ramp::FinalOnly => RampKind::FinalOnly,
            },
            final_multiplier: c.final_weight,
        },
        curvature: match c.curvature {
            workflow::Curvature::Exact => Curvature::Exact,
            workflow::Curvature::NonNegative => Curvature::NonNegative,
        },
    }
}

pub fn lgc_config(wf: &Workflow) -> LgcConfig {
    let l = &wf.lqr;
    LgcConfig {
        kl_step: l.kl_step,
        min_step_mult: l.min_step_mult,
        max_step_mult: l.max_step_mult,
        prior: match l.prior {
            workflow::PriorKind::None => PriorKind::None,
            workflow::PriorKind::Gmm => PriorKind::Gmm,
        },
        gmm: GmmPriorConfig {
            max_clusters: l.max_clusters,
            min_samples_per_cluster: l.min_samples_per_cluster,
            max_samples: l.max_samples,
            strength: l.strength,
            seed: wf.seed,
            ..GmmPriorConfig::default()
        },
        ..LgcConfig::default()
    }
}

/// The initial controller (`lqr.init`):
/// - `pd`: GPS's `init_pd` with zero gains: `u ~ N(0, init_var I)` at every
///   step, pure exploration around the start.
/// - `lqr`: GPS's `init_lqr` carried over to crto's state: LQR on guessed
///   dynamics in which the action moves the TCP's mocap target by
///   `ACTION_SCALE` per unit and nothing else moves, with a "hold the start"
///   cost (stiffness 1 on the TCP, 1 on the action, both divided by
///   init_var). The gains pull the TCP back to its start; the covariance is
///   `init_var I` at the last step and smaller before, as in GPS.
pub fn initial_controller(
    kind: InitKind,
    horizon: usize,
    init_var: f64,
    x0: &[f64; STATE_DIM],
) -> Result<LinearGaussianController, RunError> {
    match kind {
        InitKind::Pd => {
            let gain = DMatrix::zeros(ACTION_DIM, STATE_DIM);
            let bias = DVector::zeros(ACTION_DIM);
            let covar = DMatrix::identity(ACTION_DIM, ACTION_DIM) * init_var;
            Ok(LinearGaussianController::new(
                vec![gain; horizon],
                vec![bias; horizon],
                vec![covar; horizon],
            )?)
        }
        InitKind::Lqr => {
            let ny = STATE_DIM + ACTION_DIM;
            let mut fm = DMatrix::zeros(STATE_DIM, ny);
            for i in 0..STATE_DIM {
                fm[(i, i)] = 1.0;
            }
            for i in 0..3 {
                fm[(TCP + i, STATE_DIM + i)] = ACTION_SCALE;
            }
            let mut diag = DVector::zeros(ny);
            for i in 0..3 {
                diag[TCP + i] = 1.0;
            }
            for j in 0..ACTION_DIM {
                diag[STATE_DIM + j] = 1.0;
            }
            let hm = DMatrix::from_diagonal(&(diag / init_var));
            let mut y0 = DVector::zeros(ny);
            y0.rows_mut(0, STATE_DIM).copy_from_slice(x0);
            let hv = -(&hm * &y0);
            let cost = QuadraticCostModel {
                cc: vec![0.0; horizon],
                c: vec![hv; horizon],
                cm: vec![hm; horizon],
            };
            let mut dynamics = LinearDynamics {
                fm: vec![fm; horizon],
                fv: vec![DVector::zeros(STATE_DIM); horizon],
                covar: vec![DMatrix::zeros(STATE_DIM, STATE_DIM); horizon],
            };
            dynamics.fm[horizon - 1].fill(0.0);
            Ok(lqr::lqr_backward(&dynamics, &cost)?)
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
}
