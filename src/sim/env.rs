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
//!   from the task's range by the seed, the object joint and (if the task
//!   gives them) the arm's joints set, then the hand driven to its start for
//!   the task's `settle_steps` control steps.
//! - A task that changes its model (a static fixture, whose `body_pos` each
//!   reset sets, or a weld reset at load) runs on the env's own copy of the
//!   model, so envs on other threads are not touched.
//! - With obstacles (panda-shelf), each step also reports the arm's
//!   [`Clearance`], and a contact at any step fails the episode: success is
//!   `goalDist <= threshold` and no collision since reset.

use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use super::SimError;
use super::data::{Data, Warning};
use super::model::{Model, ObjKind};
use super::task::{Fingers, ObjectPoint, TaskSpec};
pub use crate::types::{Aabb, Action, Clearance, Feedback};

/// MuJoCo steps per control step (Meta-World's frame_skip).
pub const FRAME_SKIP: usize = 5;
/// Control steps that drive the hand to its start on reset (Meta-World v1: 10).
pub const RESET_SETTLE_STEPS: usize = super::task::META_WORLD_SETTLE_STEPS;
/// The mocap moves this far per unit of action (metres).
pub const ACTION_SCALE: f64 = 0.01;
/// After a reset, the TCP must be this close to the task's `hand_init` (m):
/// the shipped scenes leave it 5-10 cm away (the fingertips hang below the
/// hand), a hand held at the weld's scene offset is 0.7 m or more away.
pub const HAND_START_TOLERANCE: f64 = 0.25;
/// The mocap body the hand is welded to, in every scene.
pub const HAND_MOCAP: &str = "mocap";
/// The Sawyer arm's joints, in state order.
pub const ARM_JOINTS: [&str; 7] = super::task::SAWYER_ARM_JOINTS;

/// Indices resolved once from the names in the task spec.
#[derive(Debug, Clone)]
struct Ids {
    arm_qpos: [usize; 7],
    arm_dof: [usize; 7],
    hand_mocap: usize,
    fixture: Option<Fixture>,
    tcp_sites: Vec<usize>,
    object: Point,
    goal_site: usize,
    finger_right: usize,
    finger_left: usize,
    object_qpos: Option<usize>,
    /// Per geom: whether it belongs to an obstacle body (empty without obstacles).
    obstacle_geom: Vec<bool>,
    /// The largest margin of an obstacle geom: the nearest distance reported.
    obstacle_margin: f64,
}

/// How the fixture is placed on reset.
#[derive(Debug, Clone, Copy)]
enum Fixture {
    /// A mocap body: its mocap position.
    Mocap(usize),
    /// A static body: its `body_pos` in the env's own model.
    Static(usize),
}

/// Where the object is read.
#[derive(Debug, Clone, Copy)]
enum Point {
    Site(usize),
    Body { body: usize, offset: [f64; 3] },
}

/// One episode's simulation of a task. Owns its `Data`; the `Model` is shared.
pub struct Env {
    data: Data,
    spec: TaskSpec,
    ids: Ids,
    step: usize,
    /// goalDist at reset: the v1 reward's `maxDist`.
    max_dist: f64,
    /// Whether the arm touched an obstacle at a step since reset.
    collided: bool,
    last: Option<Feedback>,
}

impl Env {
    /// Binds a task to a compiled scene, checking that every named part exists.
    pub fn new(model: Arc<Model>, spec: TaskSpec) -> Result<Env, SimError> {
        let ids = resolve(&model, &spec)?;
        let changes_model = spec.reset_weld || matches!(ids.fixture, Some(Fixture::Static(_)));
        let model = if changes_model {
            let mut own = model.duplicate();
            if spec.reset_weld {
                let hand = own.require(ObjKind::Body, HAND_MOCAP)?;
                for (eq, _) in own.welds_of(hand) {
                    own.reset_weld_relpose(eq);
                }
            }
            Arc::new(own)
        } else {
            model
        };
        Ok(Env {
            data: Data::new(model),
            spec,
            ids,
            step: 0,
            max_dist: 0.0,
            collided: false,
            last: None,
        })
    }

    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    /// The model this env simulates (its own copy when the task changes it).
    pub fn model(&self) -> &Model {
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
        match self.ids.fixture {
            Some(Fixture::Mocap(fixture)) => {
                self.data.reset();
                self.data.mocap_pos_mut()[3 * fixture..3 * fixture + 3].copy_from_slice(&object);
            }
            Some(Fixture::Static(body)) => {
                let model = (self.data.model_mut())
                    .expect("an env with a static fixture owns its model (Env::new)");
                model.set_body_pos(body, object);
                self.data.reset();
            }
            None => self.data.reset(),
        }
        if let Some(adr) = self.ids.object_qpos {
            self.data.qpos_mut()[adr] = self.spec.object_joint_init;
        }
        if let Some(q) = self.spec.arm_init {
            for (j, &adr) in self.ids.arm_qpos.iter().enumerate() {
                self.data.qpos_mut()[adr] = q[j];
            }
        }
        let hand_init = self.spec.hand_init;
        for _ in 0..self.spec.settle_steps {
            self.set_hand_target(hand_init);
            self.set_fingers(-1.0);
            for _ in 0..FRAME_SKIP {
                self.data.step();
            }
        }
        if self.spec.settle_steps == 0 {
            // No step computed the positions this reset set.
            self.set_hand_target(hand_init);
            self.data.forward();
        }
        self.step = 0;
        self.max_dist = 0.0;
        self.collided = false;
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

    /// Whether the reset that gave `start` brought the TCP near the task's
    /// `hand_init` (within [`HAND_START_TOLERANCE`]); a run checks it once,
    /// so a scene whose hand cannot follow its mocap target is refused.
    pub fn check_start(&self, start: &Feedback) -> Result<(), SimError> {
        let distance = distance(&start.tcp, &self.spec.hand_init);
        if distance <= HAND_START_TOLERANCE {
            return Ok(());
        }
        Err(SimError::HandNotAtStart {
            path: self.model().path().to_path_buf(),
            settle_steps: self.spec.settle_steps,
            distance,
            hand_init: self.spec.hand_init,
        })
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
        self.collided = feedback.clearance.is_some_and(|c| c.collided);
        self.last = Some(feedback);
        Ok(feedback)
    }

    /// The obstacle geoms as world axis-aligned boxes, as the last reset or
    /// step placed them (a box geom's own box when it is axis-aligned, the
    /// box around it when it is turned; other geom types are left out).
    pub fn obstacle_boxes(&self) -> Vec<Aabb> {
        let model = self.data.model();
        (0..self.ids.obstacle_geom.len())
            .filter(|&g| self.ids.obstacle_geom[g])
            .filter_map(|g| {
                let half = model.geom_box_half_size(g)?;
                let (center, r) = self.data.geom_pose(g);
                let half =
                    std::array::from_fn(|i| (0..3).map(|j| r[3 * i + j].abs() * half[j]).sum());
                Some(Aabb { center, half })
            })
            .collect()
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
        self.data.mocap_quat_mut()[4 * h..4 * h + 4].copy_from_slice(&self.spec.hand_quat);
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
        let object = match self.ids.object {
            Point::Site(site) => d.site_xpos(site),
            Point::Body { body, offset } => {
                let p = d.body_xpos(body);
                std::array::from_fn(|i| p[i] + offset[i])
            }
        };
        let goal = d.site_xpos(self.ids.goal_site);
        let reach_dist = distance(&tcp, &object);
        let goal_dist = match self.spec.goal_axis.index() {
            _ if self.spec.no_object => reach_dist,
            Some(i) => (object[i] - goal[i]).abs(),
            None => distance(&object, &goal),
        };
        let clearance = self.clearance();
        let collided = clearance.is_some_and(|c| c.collided);
        Feedback {
            step: self.step,
            qpos,
            qvel,
            reward: self.reward(reach_dist, goal_dist),
            reach_dist,
            goal_dist,
            success: goal_dist <= self.spec.success_threshold && !collided,
            tcp,
            object,
            goal,
            hand_target: self.hand_target(),
            clearance,
        }
    }

    /// The arm's contact with the obstacles now (`None` without obstacles):
    /// every reported pair of an obstacle geom and a geom that is not one.
    /// Before the first step `collided` reports only the present contact.
    fn clearance(&self) -> Option<Clearance> {
        if self.ids.obstacle_geom.is_empty() {
            return None;
        }
        let mut c = Clearance {
            contacts: 0,
            depth: 0.0,
            distance: self.ids.obstacle_margin,
            collided: false,
        };
        let is_obstacle = |g: usize| self.ids.obstacle_geom[g];
        for contact in self.data.contacts() {
            if is_obstacle(contact.geom1) == is_obstacle(contact.geom2) {
                continue;
            }
            c.distance = c.distance.min(contact.dist);
            if contact.dist < 0.0 {
                c.contacts += 1;
                c.depth = c.depth.max(-contact.dist);
            }
        }
        c.collided = self.collided || c.contacts > 0;
        Some(c)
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
    if spec.arm_joints.len() != 7 {
        return Err(SimError::ArmJoints {
            task: spec.name.clone(),
            count: spec.arm_joints.len(),
        });
    }
    for (j, name) in spec.arm_joints.iter().enumerate() {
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
    let hand_mocap = mocap_of(HAND_MOCAP)?;
    if spec.reset_weld {
        let hand = model.require(ObjKind::Body, HAND_MOCAP)?;
        if model.welds_of(hand).is_empty() {
            return Err(SimError::NoWeld {
                path: model.path().to_path_buf(),
                body: HAND_MOCAP.to_owned(),
            });
        }
    }
    let fixture = match spec.fixture_body.as_deref() {
        None => None,
        Some(body) => {
            let id = model.require(ObjKind::Body, body)?;
            Some(match model.body_mocap_id(id) {
                Some(mocap) => Fixture::Mocap(mocap),
                None => Fixture::Static(id),
            })
        }
    };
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
    let object = match &spec.object {
        ObjectPoint::Site(site) => Point::Site(model.require(ObjKind::Site, site)?),
        ObjectPoint::Body { name, offset } => Point::Body {
            body: model.require(ObjKind::Body, name)?,
            offset: *offset,
        },
    };
    let goal_site = model.require(ObjKind::Site, &spec.goal_site)?;
    let actuator_of = |joint: &str| -> Result<usize, SimError> {
        let id = model.require(ObjKind::Joint, joint)?;
        (model.actuators_of_joint(id).first().copied()).ok_or_else(|| SimError::NoActuatorOnJoint {
            path: model.path().to_path_buf(),
            joint: joint.to_owned(),
        })
    };
    let (finger_right, finger_left) = match &spec.fingers {
        Fingers::Actuators([right, left]) => (
            model.require(ObjKind::Actuator, right)?,
            model.require(ObjKind::Actuator, left)?,
        ),
        Fingers::OfJoints([right, left]) => (actuator_of(right)?, actuator_of(left)?),
    };
    let obstacle_bodies = spec
        .obstacle_bodies
        .iter()
        .map(|b| model.require(ObjKind::Body, b))
        .collect::<Result<Vec<_>, _>>()?;
    let in_obstacle = |mut body: usize| loop {
        if obstacle_bodies.contains(&body) {
            return true;
        }
        if body == 0 {
            return false;
        }
        body = model.body_parent(body);
    };
    let obstacle_geom: Vec<bool> = if obstacle_bodies.is_empty() {
        Vec::new()
    } else {
        (0..model.ngeom())
            .map(|g| in_obstacle(model.geom_body(g)))
            .collect()
    };
    let obstacle_margin = (0..obstacle_geom.len())
        .filter(|&g| obstacle_geom[g])
        .map(|g| model.geom_margin(g))
        .fold(0.0, f64::max);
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
        fixture,
        tcp_sites,
        object,
        goal_site,
        finger_right,
        finger_left,
        object_qpos,
        obstacle_geom,
        obstacle_margin,
    })
}
