//! Safe ownership of MuJoCo's `mjModel` and `mjData`.
//!
//! A [`Model`] is compiled once and then only read, so it is shared (`Arc`)
//! by every rollout and thread; each rollout owns one [`Data`], freed on drop.
//! The few changes a task makes to a model (a weld's relative pose, a
//! static fixture's position) go through `&mut Model`, so only an unshared
//! model, such as an env's own [`Model::duplicate`], can be changed.
//! This file, `data.rs`, `render.rs` and `ffi.rs` hold all of crto's `unsafe`.

use std::ffi::{CStr, CString, c_char, c_int};
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::sync::Once;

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

/// A compiled MuJoCo model (`mjModel`), changed only through `&mut self`.
pub struct Model {
    pub(super) raw: NonNull<ffi::mjModel>,
    path: PathBuf,
    /// Bodies whose position [`set_body_pos`](Model::set_body_pos) changed:
    /// a [`SceneState`] carries them, so a renderer's model shows them too.
    pub(super) placed: Vec<usize>,
}

// SAFETY: crto changes an mjModel only through `&mut Model` (so never while
// it is shared), and MuJoCo's simulation functions take the model as
// `const mjModel*`, so one model may be read from many threads, each with
// its own mjData.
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
                placed: Vec::new(),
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

    /// A copy of this model (`mj_copyModel`) that this one's changes do not reach.
    pub fn duplicate(&self) -> Model {
        // SAFETY: the source is live; a null destination makes MuJoCo allocate.
        let raw = unsafe { ffi::mj_copyModel(std::ptr::null_mut(), self.raw.as_ptr()) };
        Model {
            raw: NonNull::new(raw).expect("mj_copyModel returned null: out of memory"),
            path: self.path.clone(),
            placed: self.placed.clone(),
        }
    }

    /// Moves a body relative to its parent (`body_pos`): how a fixture
    /// that is not a mocap body is placed. Takes effect at the next step
    /// or forward of any Data of this model.
    pub fn set_body_pos(&mut self, body: usize, pos: [f64; 3]) {
        assert!(body < self.m().nbody as usize, "body {body} out of range");
        // SAFETY: body_pos has 3 numbers per body; the model is borrowed mutably.
        let p =
            unsafe { std::slice::from_raw_parts_mut(self.raw.as_mut().body_pos.add(3 * body), 3) };
        p.copy_from_slice(&pos);
        if !self.placed.contains(&body) {
            self.placed.push(body);
        }
    }

    /// A body's position relative to its parent (`body_pos`).
    pub fn body_pos(&self, body: usize) -> [f64; 3] {
        assert!(body < self.m().nbody as usize, "body {body} out of range");
        // SAFETY: body_pos has 3 numbers per body.
        let p = unsafe { std::slice::from_raw_parts(self.m().body_pos.add(3 * body), 3) };
        [p[0], p[1], p[2]]
    }

    /// The weld constraints between `body` and another body, as
    /// `(constraint, other body)`.
    pub fn welds_of(&self, body: usize) -> Vec<(usize, usize)> {
        let m = self.m();
        let n = m.neq as usize;
        (0..n)
            .filter(|&eq| self.int_at(m.eq_type, n, eq) == ffi::mjtEq_::mjEQ_WELD as i32)
            .filter_map(|eq| {
                let (a, b) = (
                    self.int_at(m.eq_obj1id, n, eq),
                    self.int_at(m.eq_obj2id, n, eq),
                );
                let (a, b) = (a as usize, b as usize);
                (a == body)
                    .then_some((eq, b))
                    .or((b == body).then_some((eq, a)))
            })
            .collect()
    }

    /// Sets a weld's relative pose to the identity: the two bodies' frames
    /// are held together, whatever their offset in the scene's `qpos0`
    /// (MuJoCo computes a weld's pose from `qpos0` when the file gives no
    /// `relpose`). The anchor and torque scale are kept.
    pub fn reset_weld_relpose(&mut self, eq: usize) {
        let n = ffi::mjNEQDATA as usize;
        assert!(eq < self.neq(), "equality {eq} out of range");
        // SAFETY: eq_data holds mjNEQDATA numbers per constraint; eq is in
        // range; the model is borrowed mutably.
        let data =
            unsafe { std::slice::from_raw_parts_mut(self.raw.as_mut().eq_data.add(n * eq), n) };
        // MuJoCo 2.2's weld data: anchor (3), relpose position (3) and
        // quaternion (4), torque scale (1).
        data[3..10].copy_from_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    }

    /// The actuators that drive `joint` directly (transmission `joint`).
    pub fn actuators_of_joint(&self, joint: usize) -> Vec<usize> {
        let m = self.m();
        let nu = m.nu as usize;
        (0..nu)
            .filter(|&a| self.int_at(m.actuator_trntype, nu, a) == ffi::mjtTrn_::mjTRN_JOINT as i32)
            // SAFETY: actuator_trnid has 2 ids per actuator; a < nu.
            .filter(|&a| unsafe { *m.actuator_trnid.add(2 * a) } as usize == joint)
            .collect()
    }

    /// The free camera's vertical field of view (degrees).
    pub fn free_camera_fovy(&self) -> f64 {
        f64::from(self.m().vis.global.fovy)
    }

    pub(super) fn raw(&self) -> *const ffi::mjModel {
        self.raw.as_ptr()
    }

    pub(super) fn m(&self) -> &ffi::mjModel {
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

    pub(super) fn nsite(&self) -> usize {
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

#[cfg(test)]
mod tests {
    use super::*;

    const fn assert_send_sync<T: Send + Sync>() {}
    const fn assert_send<T: Send>() {}
    const _: () = assert_send_sync::<Model>();
    const _: () = assert_send::<super::super::data::Data>();

    #[test]
    fn version_is_debians_2_2_2() {
        assert_eq!(mujoco_version(), "2.2.2");
    }

    #[test]
    fn the_library_matches_the_headers_the_bindings_came_from() {
        assert_eq!(mujoco_versions(), (222, 222));
    }
}
