//! Safe ownership of MuJoCo's `mjModel` and `mjData`.
//!
//! A [`Model`] is compiled once and then only read, so it is shared (`Arc`)
//! by every rollout and thread; each rollout owns one [`Data`], freed on drop.
//! This file and `ffi.rs` hold all of crto's `unsafe`.

use std::ffi::{CStr, CString, c_char, c_int};
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::sync::{Arc, Once};

use super::SimError;
use super::ffi;

/// Kinds of named MuJoCo objects that crto looks up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjKind {
    Body,
    Joint,
    Site,
    Actuator,
    Camera,
}

impl ObjKind {
    fn raw(self) -> c_int {
        let obj = match self {
            ObjKind::Body => ffi::mjtObj_::mjOBJ_BODY,
            ObjKind::Joint => ffi::mjtObj_::mjOBJ_JOINT,
            ObjKind::Site => ffi::mjtObj_::mjOBJ_SITE,
            ObjKind::Actuator => ffi::mjtObj_::mjOBJ_ACTUATOR,
            ObjKind::Camera => ffi::mjtObj_::mjOBJ_CAMERA,
        };
        obj as c_int
    }

    /// The word used in messages ("site", "body", ...).
    pub fn noun(self) -> &'static str {
        match self {
            ObjKind::Body => "body",
            ObjKind::Joint => "joint",
            ObjKind::Site => "site",
            ObjKind::Actuator => "actuator",
            ObjKind::Camera => "camera",
        }
    }
}

/// The headers' and the loaded library's versions (e.g. 222 and 222): the
/// bindings' struct layouts hold only when they agree.
pub fn mujoco_versions() -> (i32, i32) {
    // SAFETY: mj_version has no preconditions.
    (ffi::mjVERSION_HEADER as i32, unsafe { ffi::mj_version() })
}

/// MuJoCo's version string, e.g. "2.2.2".
pub fn mujoco_version() -> String {
    // SAFETY: mj_versionString returns a pointer to a static NUL-terminated string.
    unsafe { CStr::from_ptr(ffi::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}

/// MuJoCo prints warnings on stdout by default, which would corrupt
/// `--json` output: route them to stderr once per process.
fn install_warning_handler() {
    static ONCE: Once = Once::new();
    unsafe extern "C" fn on_warning(msg: *const c_char) {
        // SAFETY: MuJoCo passes a NUL-terminated message.
        let text = unsafe { CStr::from_ptr(msg) }.to_string_lossy();
        tracing::warn!("MuJoCo: {}", text.trim());
    }
    ONCE.call_once(|| {
        // SAFETY: written once, before any model exists, from one thread
        // (Once); MuJoCo reads the pointer only when it warns.
        unsafe { ffi::mju_user_warning = Some(on_warning) };
    });
}

/// A compiled MuJoCo model (`mjModel`), immutable after loading.
pub struct Model {
    raw: NonNull<ffi::mjModel>,
    path: PathBuf,
}

// SAFETY: crto never mutates an mjModel after compilation, and MuJoCo's
// simulation functions take the model as `const mjModel*`, so one model may
// be read from many threads, each with its own mjData.
unsafe impl Send for Model {}
unsafe impl Sync for Model {}

impl Model {
    /// Compiles an MJCF file. Errors carry MuJoCo's own message (with the
    /// file and line of the offending element).
    pub fn from_xml(path: impl AsRef<Path>) -> Result<Model, SimError> {
        install_warning_handler();
        let path = path.as_ref();
        if !path.is_file() {
            return Err(SimError::SceneNotFound {
                path: path.to_path_buf(),
            });
        }
        let c_path = CString::new(path.as_os_str().as_encoded_bytes()).map_err(|_| {
            SimError::SceneCompile {
                path: path.to_path_buf(),
                message: "the path contains a NUL byte".into(),
            }
        })?;
        let mut error = vec![0 as c_char; 1024];
        // SAFETY: c_path is NUL-terminated; `error` is writable for its length.
        let raw = unsafe {
            ffi::mj_loadXML(
                c_path.as_ptr(),
                std::ptr::null(),
                error.as_mut_ptr(),
                error.len() as c_int,
            )
        };
        match NonNull::new(raw) {
            Some(raw) => Ok(Model {
                raw,
                path: path.to_path_buf(),
            }),
            None => {
                // SAFETY: MuJoCo NUL-terminates the message within the buffer.
                let message = unsafe { CStr::from_ptr(error.as_ptr()) }
                    .to_string_lossy()
                    .trim()
                    .to_owned();
                Err(SimError::SceneCompile {
                    path: path.to_path_buf(),
                    message,
                })
            }
        }
    }

    /// Sets the offscreen framebuffer's size, which MuJoCo reads when a
    /// rendering context is made for the model (`sim::render`); it has no
    /// effect on simulation. Only an unshared model can be changed.
    pub fn set_offscreen_size(&mut self, width: u32, height: u32) {
        // SAFETY: `raw` is a live model owned by self, borrowed mutably.
        let m = unsafe { self.raw.as_mut() };
        m.vis.global.offwidth = width as c_int;
        m.vis.global.offheight = height as c_int;
    }

    /// The free camera's vertical field of view (degrees).
    pub fn free_camera_fovy(&self) -> f64 {
        f64::from(self.m().vis.global.fovy)
    }

    pub(super) fn raw(&self) -> *const ffi::mjModel {
        self.raw.as_ptr()
    }

    fn m(&self) -> &ffi::mjModel {
        // SAFETY: `raw` is a live model owned by self.
        unsafe { self.raw.as_ref() }
    }

    /// The file the model was compiled from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The id of a named object, if the model has it.
    pub fn id(&self, kind: ObjKind, name: &str) -> Option<usize> {
        let name = CString::new(name).ok()?;
        // SAFETY: the model is live and `name` NUL-terminated.
        let id = unsafe { ffi::mj_name2id(self.raw.as_ptr(), kind.raw(), name.as_ptr()) };
        usize::try_from(id).ok()
    }

    /// The id of a named object, or an error listing the names the model has.
    pub fn require(&self, kind: ObjKind, name: &str) -> Result<usize, SimError> {
        self.id(kind, name).ok_or_else(|| SimError::MissingName {
            path: self.path.clone(),
            kind: kind.noun(),
            name: name.to_owned(),
            available: self.names(kind),
        })
    }

    /// Every name of one kind of object, in id order (unnamed ones skipped).
    pub fn names(&self, kind: ObjKind) -> Vec<String> {
        let m = self.m();
        let count = match kind {
            ObjKind::Body => m.nbody,
            ObjKind::Joint => m.njnt,
            ObjKind::Site => m.nsite,
            ObjKind::Actuator => m.nu,
            ObjKind::Camera => m.ncam,
        };
        (0..count)
            .filter_map(|id| {
                // SAFETY: id is in range for this kind; the result is null or
                // a NUL-terminated string inside the model.
                let ptr = unsafe { ffi::mj_id2name(self.raw.as_ptr(), kind.raw(), id) };
                (!ptr.is_null()).then(|| {
                    // SAFETY: non-null, NUL-terminated (above).
                    unsafe { CStr::from_ptr(ptr) }
                        .to_string_lossy()
                        .into_owned()
                })
            })
            .filter(|name| !name.is_empty())
            .collect()
    }

    /// Simulation timestep in seconds.
    pub fn timestep(&self) -> f64 {
        self.m().opt.timestep
    }

    pub fn nq(&self) -> usize {
        self.m().nq as usize
    }

    pub fn nv(&self) -> usize {
        self.m().nv as usize
    }

    pub fn nu(&self) -> usize {
        self.m().nu as usize
    }

    pub fn nmocap(&self) -> usize {
        self.m().nmocap as usize
    }

    fn nsite(&self) -> usize {
        self.m().nsite as usize
    }

    fn int_at(&self, array: *const c_int, len: usize, index: usize) -> i32 {
        assert!(index < len, "index {index} out of range {len}");
        // SAFETY: `array` is a model array of `len` entries and index < len.
        unsafe { *array.add(index) }
    }

    /// Address in `qpos` of a joint's first coordinate.
    pub fn joint_qpos_adr(&self, joint: usize) -> usize {
        let m = self.m();
        self.int_at(m.jnt_qposadr, m.njnt as usize, joint) as usize
    }

    /// Address in `qvel` of a joint's first degree of freedom.
    pub fn joint_dof_adr(&self, joint: usize) -> usize {
        let m = self.m();
        self.int_at(m.jnt_dofadr, m.njnt as usize, joint) as usize
    }

    /// A joint's limits `[low, high]` (meaningful when the joint is limited).
    pub fn joint_range(&self, joint: usize) -> [f64; 2] {
        let m = self.m();
        assert!(joint < m.njnt as usize, "joint {joint} out of range");
        // SAFETY: jnt_range has 2 entries per joint.
        unsafe { [*m.jnt_range.add(2 * joint), *m.jnt_range.add(2 * joint + 1)] }
    }

    /// Whether a joint is limited.
    pub fn joint_limited(&self, joint: usize) -> bool {
        let m = self.m();
        assert!(joint < m.njnt as usize, "joint {joint} out of range");
        // SAFETY: jnt_limited has one entry per joint.
        unsafe { *m.jnt_limited.add(joint) != 0 }
    }

    /// The mocap index of a body, if it is a mocap body.
    pub fn body_mocap_id(&self, body: usize) -> Option<usize> {
        let m = self.m();
        usize::try_from(self.int_at(m.body_mocapid, m.nbody as usize, body)).ok()
    }

    /// The equality constraint data of constraint `eq` (mjNEQDATA numbers).
    pub fn eq_data(&self, eq: usize) -> Vec<f64> {
        let m = self.m();
        assert!(eq < m.neq as usize, "equality {eq} out of range");
        let n = ffi::mjNEQDATA as usize;
        // SAFETY: eq_data holds mjNEQDATA numbers per equality constraint.
        unsafe { std::slice::from_raw_parts(m.eq_data.add(n * eq), n) }.to_vec()
    }

    /// Number of equality constraints.
    pub fn neq(&self) -> usize {
        self.m().neq as usize
    }

    pub fn ngeom(&self) -> usize {
        self.m().ngeom as usize
    }

    /// The body a geom belongs to.
    pub fn geom_body(&self, geom: usize) -> usize {
        let m = self.m();
        self.int_at(m.geom_bodyid, m.ngeom as usize, geom) as usize
    }

    /// A body's parent (the world body 0 is its own parent).
    pub fn body_parent(&self, body: usize) -> usize {
        let m = self.m();
        self.int_at(m.body_parentid, m.nbody as usize, body) as usize
    }

    /// A geom's collision margin (m).
    pub fn geom_margin(&self, geom: usize) -> f64 {
        let m = self.m();
        assert!(geom < m.ngeom as usize, "geom {geom} out of range");
        // SAFETY: geom_margin has one number per geom; geom is in range.
        unsafe { *m.geom_margin.add(geom) }
    }

    /// A box geom's half-sizes; `None` for any other geom type.
    pub fn geom_box_half_size(&self, geom: usize) -> Option<[f64; 3]> {
        let m = self.m();
        let kind = self.int_at(m.geom_type, m.ngeom as usize, geom);
        (kind == ffi::mjtGeom_::mjGEOM_BOX as i32).then(|| {
            // SAFETY: geom_size has 3 numbers per geom; geom is in range.
            let p = unsafe { std::slice::from_raw_parts(m.geom_size.add(3 * geom), 3) };
            [p[0], p[1], p[2]]
        })
    }
}

/// One contact MuJoCo found in the last step: two geoms and their signed
/// distance (negative when they penetrate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub geom1: usize,
    pub geom2: usize,
    pub dist: f64,
}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: the model was made by mj_loadXML and is freed once, here;
        // every Data holds an Arc<Model>, so none outlives it.
        unsafe { ffi::mj_deleteModel(self.raw.as_ptr()) }
    }
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("path", &self.path)
            .field("nq", &self.nq())
            .field("nv", &self.nv())
            .field("nu", &self.nu())
            .finish()
    }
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

    pub(super) fn raw_mut(&mut self) -> *mut ffi::mjData {
        self.raw.as_ptr()
    }

    /// What the renderer needs to draw this state (`sim::render`).
    pub fn scene_state(&self) -> SceneState {
        SceneState {
            qpos: self.qpos().to_vec(),
            mocap_pos: self.mocap_pos().to_vec(),
            mocap_quat: self.slice(Field::MocapQuat).to_vec(),
        }
    }

    /// Sets the positions of a [`SceneState`] and recomputes the
    /// kinematics (`mj_forward`); velocities are zeroed, time is kept.
    pub fn set_scene_state(&mut self, state: &SceneState) {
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

/// The positions that fix what a scene looks like: joint positions and the
/// mocap bodies' poses. Copied out of a rollout's [`Data`] to be drawn
/// elsewhere (another thread, another model of the same scene).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneState {
    pub qpos: Vec<f64>,
    pub mocap_pos: Vec<f64>,
    pub mocap_quat: Vec<f64>,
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

#[cfg(test)]
mod tests {
    use super::*;

    const fn assert_send_sync<T: Send + Sync>() {}
    const fn assert_send<T: Send>() {}
    const _: () = assert_send_sync::<Model>();
    const _: () = assert_send::<Data>();

    #[test]
    fn version_is_debians_2_2_2() {
        assert_eq!(mujoco_version(), "2.2.2");
    }

    #[test]
    fn the_library_matches_the_headers_the_bindings_came_from() {
        assert_eq!(mujoco_versions(), (222, 222));
    }
}
