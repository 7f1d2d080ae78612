//! The Meta-World v1-style environment: reset, step, feedback.
//!
//! Semantics (docs/tasks.md, "Control and timing"):
//! - action `u in [-1, 1]^4` (clipped): the hand's mocap target moves by
//!   `0.01 * u[0..3]` (integrated, clipped to the hand bounds) with a fixed
//!   downward-facing orientation; the fingers' position actuators get
//!   `[u3, -u3]` (+1 closes); then `FRAME_SKIP` MuJoCo steps.
//! - Positions are read as the last `mj_step` left them (no extra forward),
//!   as Meta-World does.
//! - reset(seed): `mj_resetData`, the fixture placed at a position drawn
//!   from the task's range by the seed, the object joint set, then the hand
//!   driven to its start for `RESET_SETTLE_STEPS` control steps.

use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use super::SimError;
use super::model::{Data, Model, ObjKind, Warning};
use super::task::TaskSpec;
pub use crate::types::{Action, Feedback};

/// MuJoCo steps per control step (Meta-World's frame_skip).
pub const FRAME_SKIP: usize = 5;
/// Control steps that drive the hand to its start on reset (v1: 10).
pub const RESET_SETTLE_STEPS: usize = 10;
/// The mocap moves this far per unit of action (metres).
pub const ACTION_SCALE: f64 = 0.01;
/// The hand's fixed orientation, Meta-World's `[1, 0, 1, 0]` normalised.
const HAND_QUAT: [f64; 4] = [
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
];
/// The Sawyer arm's joints, in state order.
pub const ARM_JOINTS: [&str; 7] = [
    "right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6",
];

/// Indices resolved once from the names in the task spec.
#[derive(Debug, Clone)]
struct Ids {
    arm_qpos: [usize; 7],
    arm_dof: [usize; 7],
    hand_mocap: usize,
    fixture_mocap: Option<usize>,
    tcp_sites: Vec<usize>,
    object_site: usize,
    goal_site: usize,
    finger_right: usize,
    finger_left: usize,
    object_qpos: Option<usize>,
}

/// One episode's simulation of a task. Owns its `Data`; the `Model` is shared.
pub struct Env {
    data: Data,
    spec: TaskSpec,
    ids: Ids,
    step: usize,
    /// goalDist at reset: the v1 reward's `maxDist`.
    max_dist: f64,
    last: Option<Feedback>,
}

impl Env {
    /// Binds a task to a compiled scene, checking that every named part exists.
    pub fn new(model: Arc<Model>, spec: TaskSpec) -> Result<Env, SimError> {
        let ids = resolve(&model, &spec)?;
        Ok(Env {
            data: Data::new(model),
            spec,
            ids,
            step: 0,
            max_dist: 0.0,
            last: None,
        })
    }

    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    pub fn model(&self) -> &Arc<Model> {
        self.data.model()
    }

    /// Control steps taken in this episode.
    pub fn steps_taken(&self) -> usize {
        self.step
    }

    /// The feedback of the last reset or step.
    pub fn last_feedback(&self) -> Option<&Feedback> {
        self.last.as_ref()
    }

    /// Control step length in seconds (frame_skip x timestep).
    pub fn dt(&self) -> f64 {
        FRAME_SKIP as f64 * self.data.model().timestep()
    }

    /// The object position this seed draws from the task's range.
    pub fn object_position(&self, seed: u64) -> [f64; 3] {
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut p = [0.0; 3];
        for (i, p) in p.iter_mut().enumerate() {
            let u: f64 = rng.random();
            *p = self.spec.object_low[i] + u * (self.spec.object_high[i] - self.spec.object_low[i]);
        }
        p
    }

    /// Starts an episode: the same seed always gives the same episode.
    pub fn reset(&mut self, seed: u64) -> Feedback {
        let object = self.object_position(seed);
        self.data.reset();
        if let Some(fixture) = self.ids.fixture_mocap {
            self.data.mocap_pos_mut()[3 * fixture..3 * fixture + 3].copy_from_slice(&object);
        }
        if let Some(adr) = self.ids.object_qpos {
            self.data.qpos_mut()[adr] = self.spec.object_joint_init;
        }
        let hand_init = self.spec.hand_init;
        for _ in 0..RESET_SETTLE_STEPS {
            self.set_hand_target(hand_init);
            self.set_fingers(-1.0);
            for _ in 0..FRAME_SKIP {
                self.data.step();
            }
        }
        self.step = 0;
        self.max_dist = 0.0;
        let feedback = self.observe();
        self.max_dist = feedback.goal_dist;
        // The reward needs maxDist, known only now: compute it again.
        let feedback = Feedback {
            reward: self.reward(feedback.reach_dist, feedback.goal_dist),
            ..feedback
        };
        self.last = Some(feedback);
        feedback
    }

    /// One control step. A non-finite action is refused before it reaches
    /// MuJoCo; stepping past the horizon or an unstable simulation is an error.
    pub fn step(&mut self, action: Action) -> Result<Feedback, SimError> {
        if self.last.is_none() {
            return Err(SimError::NotReset);
        }
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(SimError::NonFiniteAction {
                step: self.step,
                index: i,
                action,
            });
        }
        if self.step >= self.spec.horizon {
            return Err(SimError::EpisodeOver {
                horizon: self.spec.horizon,
            });
        }
        let u = action.map(|a| a.clamp(-1.0, 1.0));
        let h = self.ids.hand_mocap;
        let mut target = [0.0; 3];
        for i in 0..3 {
            let p = self.data.mocap_pos()[3 * h + i] + ACTION_SCALE * u[i];
            target[i] = p.clamp(self.spec.hand_low[i], self.spec.hand_high[i]);
        }
        self.set_hand_target(target);
        self.set_fingers(u[3]);
        let bad_before = self.data.warning_count(Warning::BadQacc);
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        if self.data.warning_count(Warning::BadQacc) != bad_before {
            return Err(SimError::Unstable { step: self.step });
        }
        self.step += 1;
        let feedback = self.observe();
        self.last = Some(feedback);
        Ok(feedback)
    }

    /// The hand's mocap target (it can run ahead of a blocked hand).
    pub fn hand_target(&self) -> [f64; 3] {
        let h = 3 * self.ids.hand_mocap;
        let p = &self.data.mocap_pos()[h..h + 3];
        [p[0], p[1], p[2]]
    }

    /// The object joint's position, if the task has one.
    pub fn object_joint_position(&self) -> Option<f64> {
        self.ids.object_qpos.map(|adr| self.data.qpos()[adr])
    }

    /// Read-only access to the simulation state (for tests and tools).
    pub fn data(&self) -> &Data {
        &self.data
    }

    fn set_hand_target(&mut self, target: [f64; 3]) {
        let h = self.ids.hand_mocap;
        self.data.mocap_pos_mut()[3 * h..3 * h + 3].copy_from_slice(&target);
        self.data.mocap_quat_mut()[4 * h..4 * h + 4].copy_from_slice(&HAND_QUAT);
    }

    fn set_fingers(&mut self, grip: f64) {
        let (r, l) = (self.ids.finger_right, self.ids.finger_left);
        let ctrl = self.data.ctrl_mut();
        ctrl[r] = grip;
        ctrl[l] = -grip;
    }

    fn observe(&self) -> Feedback {
        let d = &self.data;
        let mut qpos = [0.0; 7];
        let mut qvel = [0.0; 7];
        for j in 0..7 {
            qpos[j] = d.qpos()[self.ids.arm_qpos[j]];
            qvel[j] = d.qvel()[self.ids.arm_dof[j]];
        }
        let mut tcp = [0.0; 3];
        for &site in &self.ids.tcp_sites {
            let p = d.site_xpos(site);
            for i in 0..3 {
                tcp[i] += p[i];
            }
        }
        let n = self.ids.tcp_sites.len() as f64;
        tcp = tcp.map(|c| c / n);
        let object = d.site_xpos(self.ids.object_site);
        let goal = d.site_xpos(self.ids.goal_site);
        let reach_dist = distance(&tcp, &object);
        let goal_dist = match self.spec.goal_axis.index() {
            Some(i) => (object[i] - goal[i]).abs(),
            None => distance(&object, &goal),
        };
        Feedback {
            step: self.step,
            qpos,
            qvel,
            reward: self.reward(reach_dist, goal_dist),
            reach_dist,
            goal_dist,
            success: goal_dist <= self.spec.success_threshold,
            tcp,
            object,
            goal,
            hand_target: self.hand_target(),
        }
    }

    /// Meta-World v1's reward template: `-reachDist + R`, where within 5 cm
    /// of the object `R = 1000 (maxDist - d) + c1 (exp(-d^2/c2) + exp(-d^2/c3))`
    /// (c1 = 1000, c2 = 0.01, c3 = 0.001), clipped at zero except for the
    /// window, and 0 farther away.
    fn reward(&self, reach_dist: f64, goal_dist: f64) -> f64 {
        const C1: f64 = 1000.0;
        const C2: f64 = 0.01;
        const C3: f64 = 0.001;
        let manipulation = if reach_dist < 0.05 {
            let d2 = goal_dist * goal_dist;
            1000.0 * (self.max_dist - goal_dist) + C1 * ((-d2 / C2).exp() + (-d2 / C3).exp())
        } else {
            0.0
        };
        let manipulation = if self.spec.reward_clip {
            manipulation.max(0.0)
        } else {
            manipulation
        };
        -reach_dist + manipulation
    }
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn resolve(model: &Model, spec: &TaskSpec) -> Result<Ids, SimError> {
    let mut arm_qpos = [0; 7];
    let mut arm_dof = [0; 7];
    for (j, name) in ARM_JOINTS.iter().enumerate() {
        let id = model.require(ObjKind::Joint, name)?;
        arm_qpos[j] = model.joint_qpos_adr(id);
        arm_dof[j] = model.joint_dof_adr(id);
    }
    let mocap_of = |body: &str| -> Result<usize, SimError> {
        let id = model.require(ObjKind::Body, body)?;
        model.body_mocap_id(id).ok_or_else(|| SimError::NotMocap {
            path: model.path().to_path_buf(),
            body: body.to_owned(),
        })
    };
    let hand_mocap = mocap_of("mocap")?;
    let fixture_mocap = spec.fixture_body.as_deref().map(mocap_of).transpose()?;
    let tcp_sites = spec
        .tcp_sites
        .iter()
        .map(|s| model.require(ObjKind::Site, s))
        .collect::<Result<Vec<_>, _>>()?;
    if tcp_sites.is_empty() {
        return Err(SimError::NoTcpSites {
            task: spec.name.clone(),
        });
    }
    let object_site = model.require(ObjKind::Site, &spec.object_site)?;
    let goal_site = model.require(ObjKind::Site, &spec.goal_site)?;
    let finger_right = model.require(ObjKind::Actuator, "r_close")?;
    let finger_left = model.require(ObjKind::Actuator, "l_close")?;
    let object_qpos = spec
        .object_joint
        .as_deref()
        .map(|j| {
            model
                .require(ObjKind::Joint, j)
                .map(|id| model.joint_qpos_adr(id))
        })
        .transpose()?;
    Ok(Ids {
        arm_qpos,
        arm_dof,
        hand_mocap,
        fixture_mocap,
        tcp_sites,
        object_site,
        goal_site,
        finger_right,
        finger_left,
        object_qpos,
    })
}
