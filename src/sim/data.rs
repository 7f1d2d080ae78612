//! One rollout's simulation state (`mjData`) over a shared [`Model`], and
//! what is copied out of it: contacts and the [`SceneState`] a renderer draws.

use std::ptr::NonNull;
use std::sync::Arc;

use super::ffi;
use super::model::Model;

/// One contact MuJoCo found in the last step: two geoms and their signed
/// distance (negative when they penetrate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub geom1: usize,
    pub geom2: usize,
    pub dist: f64,
}

/// One rollout's simulation state (`mjData`), freed on drop.
pub struct Data {
    raw: NonNull<ffi::mjData>,
    model: Arc<Model>,
}

// SAFETY: an mjData is owned by exactly one Data and only touched through
// `&mut self` (or read through `&self`), so moving it to another thread is
// sound. It is not Sync-shared: Data has no interior mutability.
unsafe impl Send for Data {}

/// The mjData arrays crto reads or writes.
#[derive(Clone, Copy)]
enum Field {
    Qpos,
    Qvel,
    Qacc,
    Ctrl,
    MocapPos,
    MocapQuat,
}

impl Data {
    pub fn new(model: Arc<Model>) -> Data {
        // SAFETY: the model is live (we hold an Arc to it).
        let raw = unsafe { ffi::mj_makeData(model.raw.as_ptr()) };
        let raw = NonNull::new(raw).expect("mj_makeData returned null: out of memory");
        Data { raw, model }
    }

    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The model, to change it: `None` while another holder shares it.
    pub fn model_mut(&mut self) -> Option<&mut Model> {
        Arc::get_mut(&mut self.model)
    }

    pub(super) fn raw_mut(&mut self) -> *mut ffi::mjData {
        self.raw.as_ptr()
    }

    /// What the renderer needs to draw this state (`sim::render`).
    pub fn scene_state(&self) -> SceneState {
        SceneState {
            qpos: self.qpos().to_vec(),
            mocap_pos: self.mocap_pos().to_vec(),
            mocap_quat: self.slice(Field::MocapQuat).to_vec(),
            bodies: (self.model.placed.iter())
                .map(|&b| (b, self.model.body_pos(b)))
                .collect(),
        }
    }

    /// Sets the positions of a [`SceneState`] and recomputes the
    /// kinematics (`mj_forward`); velocities are zeroed, time is kept.
    /// Placed bodies are moved too, when this Data's model is its own;
    /// a shared model keeps its bodies where they are.
    pub fn set_scene_state(&mut self, state: &SceneState) {
        if let Some(model) = self.model_mut() {
            for &(body, pos) in &state.bodies {
                if model.body_pos(body) != pos {
                    model.set_body_pos(body, pos);
                }
            }
        }
        self.qpos_mut().copy_from_slice(&state.qpos);
        self.slice_mut(Field::Qvel).fill(0.0);
        self.mocap_pos_mut().copy_from_slice(&state.mocap_pos);
        self.mocap_quat_mut().copy_from_slice(&state.mocap_quat);
        self.forward();
    }

    fn array(&self, field: Field) -> (*mut f64, usize) {
        let m = self.model.m();
        // SAFETY: raw is a live mjData made for `model`.
        let d = unsafe { self.raw.as_ref() };
        match field {
            Field::Qpos => (d.qpos, m.nq as usize),
            Field::Qvel => (d.qvel, m.nv as usize),
            Field::Qacc => (d.qacc, m.nv as usize),
            Field::Ctrl => (d.ctrl, m.nu as usize),
            Field::MocapPos => (d.mocap_pos, 3 * m.nmocap as usize),
            Field::MocapQuat => (d.mocap_quat, 4 * m.nmocap as usize),
        }
    }

    fn slice(&self, field: Field) -> &[f64] {
        let (ptr, len) = self.array(field);
        // SAFETY: MuJoCo allocates `len` numbers for this field; the borrow
        // of self keeps the data alive and unaliased by writers.
        unsafe { std::slice::from_raw_parts(ptr, len) }
    }

    fn slice_mut(&mut self, field: Field) -> &mut [f64] {
        let (ptr, len) = self.array(field);
        // SAFETY: as above, with exclusive access through &mut self.
        unsafe { std::slice::from_raw_parts_mut(ptr, len) }
    }

    pub fn qpos(&self) -> &[f64] {
        self.slice(Field::Qpos)
    }
    pub fn qpos_mut(&mut self) -> &mut [f64] {
        self.slice_mut(Field::Qpos)
    }
    pub fn qvel(&self) -> &[f64] {
        self.slice(Field::Qvel)
    }
    pub fn qacc(&self) -> &[f64] {
        self.slice(Field::Qacc)
    }
    pub fn ctrl_mut(&mut self) -> &mut [f64] {
        self.slice_mut(Field::Ctrl)
    }
    pub fn ctrl(&self) -> &[f64] {
        self.slice(Field::Ctrl)
    }
    pub fn mocap_pos(&self) -> &[f64] {
        self.slice(Field::MocapPos)
    }
    pub fn mocap_pos_mut(&mut self) -> &mut [f64] {
        self.slice_mut(Field::MocapPos)
    }
    pub fn mocap_quat_mut(&mut self) -> &mut [f64] {
        self.slice_mut(Field::MocapQuat)
    }

    /// World position of a site, as left by the last `step`/`forward`.
    pub fn site_xpos(&self, site: usize) -> [f64; 3] {
        assert!(site < self.model.nsite(), "site {site} out of range");
        // SAFETY: site_xpos has 3 numbers per site; site is in range.
        let d = unsafe { self.raw.as_ref() };
        let p = unsafe { std::slice::from_raw_parts(d.site_xpos.add(3 * site), 3) };
        [p[0], p[1], p[2]]
    }

    /// World position of a body's frame, as left by the last `step`/`forward`.
    pub fn body_xpos(&self, body: usize) -> [f64; 3] {
        let m = self.model.m();
        assert!(body < m.nbody as usize, "body {body} out of range");
        // SAFETY: xpos has 3 numbers per body; body is in range.
        let d = unsafe { self.raw.as_ref() };
        let p = unsafe { std::slice::from_raw_parts(d.xpos.add(3 * body), 3) };
        [p[0], p[1], p[2]]
    }

    /// The contacts of the last `step`/`forward`, including those within a
    /// geom's margin that are not active (`gap`).
    pub fn contacts(&self) -> impl Iterator<Item = Contact> + '_ {
        // SAFETY: live mjData; `contact` holds `ncon` initialised entries.
        let d = unsafe { self.raw.as_ref() };
        let all = unsafe { std::slice::from_raw_parts(d.contact, d.ncon.max(0) as usize) };
        all.iter().map(|c| Contact {
            geom1: c.geom1 as usize,
            geom2: c.geom2 as usize,
            dist: c.dist,
        })
    }

    /// World position and rotation (row-major 3 x 3) of a geom.
    pub fn geom_pose(&self, geom: usize) -> ([f64; 3], [f64; 9]) {
        let m = self.model.m();
        assert!(geom < m.ngeom as usize, "geom {geom} out of range");
        // SAFETY: geom_xpos / geom_xmat hold 3 / 9 numbers per geom; in range.
        let d = unsafe { self.raw.as_ref() };
        let p = unsafe { std::slice::from_raw_parts(d.geom_xpos.add(3 * geom), 3) };
        let r = unsafe { std::slice::from_raw_parts(d.geom_xmat.add(9 * geom), 9) };
        let mut rot = [0.0; 9];
        rot.copy_from_slice(r);
        ([p[0], p[1], p[2]], rot)
    }

    /// Simulated time in seconds.
    pub fn time(&self) -> f64 {
        // SAFETY: live mjData.
        unsafe { self.raw.as_ref() }.time
    }

    /// How many times MuJoCo raised each warning since the last reset
    /// (bad qacc means it reset an unstable simulation).
    pub fn warning_count(&self, warning: Warning) -> i32 {
        // SAFETY: live mjData; the index is one of mjNWARNING.
        unsafe { self.raw.as_ref() }.warning[warning as usize].number
    }

    /// `mj_resetData`: qpos0, zero velocities, mocap at the model's pose.
    pub fn reset(&mut self) {
        // SAFETY: live model and data made for it.
        unsafe { ffi::mj_resetData(self.model.raw.as_ptr(), self.raw.as_ptr()) }
    }

    /// One `mj_step`.
    pub fn step(&mut self) {
        // SAFETY: live model and data made for it.
        unsafe { ffi::mj_step(self.model.raw.as_ptr(), self.raw.as_ptr()) }
    }

    /// `mj_forward`: recompute positions without advancing time.
    pub fn forward(&mut self) {
        // SAFETY: live model and data made for it.
        unsafe { ffi::mj_forward(self.model.raw.as_ptr(), self.raw.as_ptr()) }
    }
}

/// The positions that fix what a scene looks like: joint positions, the
/// mocap bodies' poses and the bodies a task placed in its model (a static
/// fixture). Copied out of a rollout's [`Data`] to be drawn elsewhere
/// (another thread, another model of the same scene).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneState {
    pub qpos: Vec<f64>,
    pub mocap_pos: Vec<f64>,
    pub mocap_quat: Vec<f64>,
    /// `(body, body_pos)` of each placed body.
    pub bodies: Vec<(usize, [f64; 3])>,
}

/// MuJoCo's warning kinds that crto checks.
#[derive(Debug, Clone, Copy)]
pub enum Warning {
    BadQpos = ffi::mjtWarning_::mjWARN_BADQPOS as isize,
    BadQvel = ffi::mjtWarning_::mjWARN_BADQVEL as isize,
    BadQacc = ffi::mjtWarning_::mjWARN_BADQACC as isize,
}

impl Drop for Data {
    fn drop(&mut self) {
        // SAFETY: made by mj_makeData, freed once, here.
        unsafe { ffi::mj_deleteData(self.raw.as_ptr()) }
    }
}
