//! Offscreen rendering with MuJoCo's own renderer (`mjv_updateScene`,
//! `mjr_render`, `mjr_readPixels`), in an OpenGL context made with EGL.
//!
//! MuJoCo 2.2.2 loads OpenGL at run time and draws into whatever context is
//! current, so a [`Renderer`] first makes one: EGL on Mesa's surfaceless
//! platform (software rendering, no display needed) or, failing that, EGL's
//! default display (a GPU driver). libEGL and libGL are opened at run time
//! too, so nothing else in crto needs them; when they are missing the error
//! names the Debian packages.
//!
//! A renderer owns its own model (compiled from the scene file, with the
//! offscreen buffer sized for the images) and its own data: it draws a
//! [`SceneState`] copied out of any rollout, on the thread that made it (an
//! OpenGL context is current on one thread, so a `Renderer` is not `Send`).

use std::ffi::{CString, c_int};
use std::marker::PhantomData;
use std::mem::MaybeUninit;
use std::path::Path;
use std::sync::Arc;

use khronos_egl as egl;

use super::SimError;
use super::data::{Data, SceneState};
use super::ffi;
use super::model::{Model, ObjKind};

/// The Debian packages that give EGL and OpenGL with Mesa's software driver.
pub const GL_PACKAGES: &str = "libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri";

/// The scene camera used by default, when the scene has it.
pub const DEFAULT_CAMERA: &str = "front";

/// What can stop a render.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(
        "offscreen rendering needs {what}, which is not installed ({detail}). Install it with \
         `sudo apt-get install -y {GL_PACKAGES}` (or run `bash scripts/deps.sh`); nothing else in \
         crto needs it"
    )]
    MissingLibrary { what: &'static str, detail: String },
    #[error(
        "no OpenGL context could be made with EGL ({detail}). On a machine without a GPU, \
         Mesa's software driver renders: `sudo apt-get install -y {GL_PACKAGES}`"
    )]
    NoContext { detail: String },
    #[error("the image size {width}x{height} is out of range (each side from 16 to 4096 pixels)")]
    Size { width: u32, height: u32 },
    #[error("{}", .0)]
    Sim(#[from] SimError),
}

/// Where the camera looks from.
#[derive(Debug, Clone, PartialEq)]
pub enum Camera {
    /// A camera the scene defines, by name.
    Named(String),
    /// MuJoCo's free camera, orbiting `lookat`.
    Free {
        lookat: [f64; 3],
        distance: f64,
        azimuth: f64,
        elevation: f64,
    },
}

impl Camera {
    /// The scene's camera named `front` when it has one, else
    /// [`Camera::framing`].
    pub fn default_for(model: &Model, hand: [f64; 3], goal: [f64; 3]) -> Camera {
        match model.id(ObjKind::Camera, DEFAULT_CAMERA) {
            Some(_) => Camera::Named(DEFAULT_CAMERA.to_owned()),
            None => Camera::framing(hand, goal),
        }
    }

    /// A free camera that frames a table-top task whose hand starts at
    /// `hand` and whose goal is at `goal`: looking at their midpoint from
    /// the arm's right (+x, behind the hand), a little above, so the hand
    /// is seen at the object's face.
    pub fn framing(hand: [f64; 3], goal: [f64; 3]) -> Camera {
        let lookat = std::array::from_fn(|i| 0.5 * (hand[i] + goal[i]));
        let span = (0..3)
            .map(|i| (hand[i] - goal[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        Camera::Free {
            lookat,
            distance: (1.3 + 1.5 * span).clamp(1.3, 2.5),
            azimuth: 150.0,
            elevation: -25.0,
        }
    }
}

/// An RGB image, rows from the top.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    /// `3 * width * height` bytes.
    pub rgb: Vec<u8>,
}

impl Image {
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

/// An EGL display with a current OpenGL context.
struct GlContext {
    egl: egl::DynamicInstance<egl::EGL1_5>,
    display: egl::Display,
    context: egl::Context,
}

impl GlContext {
    fn new() -> Result<GlContext, RenderError> {
        // SAFETY: loads the system's libEGL, whose initialisers are sound.
        let egl = unsafe { egl::DynamicInstance::<egl::EGL1_5>::load_required() }.map_err(|e| {
            RenderError::MissingLibrary {
                what: "libEGL (EGL 1.5)",
                detail: e.to_string(),
            }
        })?;
        // MuJoCo resolves OpenGL's functions through libGL: check it is there
        // before MuJoCo tries (it exits the process when it cannot).
        // SAFETY: as above, for libGL.
        if let Err(e) = unsafe { libloading::Library::new("libGL.so.1") } {
            return Err(RenderError::MissingLibrary {
                what: "libGL",
                detail: e.to_string(),
            });
        }
        const PLATFORM_SURFACELESS_MESA: egl::Enum = 0x31DD;
        let no_context = |detail: String| RenderError::NoContext { detail };
        // SAFETY: EGL_DEFAULT_DISPLAY is a valid native display for both
        // the surfaceless platform and eglGetDisplay.
        let display = unsafe {
            egl.get_platform_display(
                PLATFORM_SURFACELESS_MESA,
                egl::DEFAULT_DISPLAY,
                &[egl::ATTRIB_NONE],
            )
        }
        .ok()
        .filter(|&d| egl.initialize(d).is_ok())
        .or_else(|| {
            // SAFETY: as above.
            unsafe { egl.get_display(egl::DEFAULT_DISPLAY) }.filter(|&d| egl.initialize(d).is_ok())
        })
        .ok_or_else(|| no_context(format!("no EGL display: {}", last_error(&egl))))?;
        // MuJoCo renders into its own offscreen framebuffer, so the
        // config's own buffers matter little: ask for the most, take less.
        // (The surface type must be named: it defaults to windows.)
        let wanted: [&[egl::Int]; 3] = [
            &[
                egl::RED_SIZE,
                8,
                egl::GREEN_SIZE,
                8,
                egl::BLUE_SIZE,
                8,
                egl::DEPTH_SIZE,
                24,
                egl::STENCIL_SIZE,
                8,
                egl::SURFACE_TYPE,
                egl::PBUFFER_BIT,
                egl::RENDERABLE_TYPE,
                egl::OPENGL_BIT,
                egl::NONE,
            ],
            &[
                egl::RED_SIZE,
                8,
                egl::GREEN_SIZE,
                8,
                egl::BLUE_SIZE,
                8,
                egl::SURFACE_TYPE,
                egl::PBUFFER_BIT,
                egl::RENDERABLE_TYPE,
                egl::OPENGL_BIT,
                egl::NONE,
            ],
            &[
                egl::SURFACE_TYPE,
                egl::PBUFFER_BIT,
                egl::RENDERABLE_TYPE,
                egl::OPENGL_BIT,
                egl::NONE,
            ],
        ];
        let config = wanted
            .iter()
            .find_map(|attributes| egl.choose_first_config(display, attributes).ok().flatten())
            .ok_or_else(|| no_context(format!("no EGL config for OpenGL: {}", last_error(&egl))))?;
        egl.bind_api(egl::OPENGL_API)
            .map_err(|e| no_context(format!("eglBindAPI(OpenGL): {e}")))?;
        let context = egl
            .create_context(display, config, None, &[egl::NONE])
            .map_err(|e| no_context(format!("eglCreateContext: {e}")))?;
        egl.make_current(display, None, None, Some(context))
            .map_err(|e| no_context(format!("eglMakeCurrent without a surface: {e}")))?;
        Ok(GlContext {
            egl,
            display,
            context,
        })
    }
}

fn last_error(egl: &egl::DynamicInstance<egl::EGL1_5>) -> String {
    egl.get_error()
        .map_or_else(|| "no error reported".to_owned(), |e| e.to_string())
}

impl Drop for GlContext {
    fn drop(&mut self) {
        let _ = self.egl.make_current(self.display, None, None, None);
        let _ = self.egl.destroy_context(self.display, self.context);
        // The display stays initialised: EGL shares one per process, and
        // terminating it would break another renderer's context.
    }
}

/// Draws scene states of one scene into images of one size.
pub struct Renderer {
    // Field order is drop order: MuJoCo's GPU resources go before the
    // context they live in.
    scene: Box<ffi::mjvScene>,
    context: Box<ffi::mjrContext>,
    // Kept for its Drop: destroyed after MuJoCo's resources (above).
    _gl: GlContext,
    data: Data,
    option: ffi::mjvOption,
    perturb: ffi::mjvPerturb,
    camera: ffi::mjvCamera,
    width: u32,
    height: u32,
    // An OpenGL context is current on the thread that made it.
    _not_send: PhantomData<*const ()>,
}

impl Renderer {
    /// A renderer of the scene file `scene` at `width` x `height` pixels.
    pub fn new(
        scene: &Path,
        width: u32,
        height: u32,
        camera: &Camera,
    ) -> Result<Renderer, RenderError> {
        if !(16..=4096).contains(&width) || !(16..=4096).contains(&height) {
            return Err(RenderError::Size { width, height });
        }
        let mut model = Model::from_xml(scene)?;
        model.set_offscreen_size(width, height);
        let model = Arc::new(model);
        let camera = mj_camera(&model, camera)?;
        let gl = GlContext::new()?;
        let m = model.raw();
        // SAFETY: the default* functions fill the structs they are given;
        // mjv_makeScene and mjr_makeContext allocate for the live model, in
        // the context made current above. The boxes keep the structs at one
        // address (MuJoCo keeps pointers into them).
        let (scene, context, option, perturb) = unsafe {
            let mut option = MaybeUninit::<ffi::mjvOption>::uninit();
            ffi::mjv_defaultOption(option.as_mut_ptr());
            let mut perturb = MaybeUninit::<ffi::mjvPerturb>::uninit();
            ffi::mjv_defaultPerturb(perturb.as_mut_ptr());
            let mut scene = Box::<ffi::mjvScene>::new_uninit();
            ffi::mjv_defaultScene(scene.as_mut_ptr());
            let mut scene = scene.assume_init();
            ffi::mjv_makeScene(m, &mut *scene, 2000);
            let mut context = Box::<ffi::mjrContext>::new_uninit();
            ffi::mjr_defaultContext(context.as_mut_ptr());
            let mut context = context.assume_init();
            ffi::mjr_makeContext(m, &mut *context, font_scale(height));
            ffi::mjr_setBuffer(ffi::mjtFramebuffer__mjFB_OFFSCREEN as c_int, &mut *context);
            (scene, context, option.assume_init(), perturb.assume_init())
        };
        if context.offWidth < width as c_int || context.offHeight < height as c_int {
            return Err(RenderError::NoContext {
                detail: format!(
                    "the offscreen buffer is {}x{}, smaller than the {width}x{height} asked for",
                    context.offWidth, context.offHeight
                ),
            });
        }
        Ok(Renderer {
            scene,
            context,
            _gl: gl,
            data: Data::new(model),
            option,
            perturb,
            camera,
            width,
            height,
            _not_send: PhantomData,
        })
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Draws `state`, with `overlay` (left and right columns of lines) in
    /// the top-left corner and `caption` in the bottom-left, in MuJoCo's font.
    pub fn render(
        &mut self,
        state: &SceneState,
        overlay: Option<(&str, &str)>,
        caption: Option<&str>,
    ) -> Image {
        self.data.set_scene_state(state);
        let viewport = ffi::mjrRect {
            left: 0,
            bottom: 0,
            width: self.width as c_int,
            height: self.height as c_int,
        };
        let mut rgb = vec![0u8; 3 * self.width as usize * self.height as usize];
        let m = self.data.model().raw();
        let d = self.data.raw_mut();
        // SAFETY: model, data, scene and context are live and made for each
        // other; the context is current on this thread (Renderer is !Send);
        // `rgb` holds 3 bytes per pixel of the viewport.
        unsafe {
            ffi::mjv_updateScene(
                m,
                d,
                &self.option,
                &self.perturb,
                &mut self.camera,
                ffi::mjtCatBit__mjCAT_ALL as c_int,
                &mut *self.scene,
            );
            ffi::mjr_render(viewport, &mut *self.scene, &*self.context);
            if let Some((left, right)) = overlay {
                let left = CString::new(left).unwrap_or_default();
                let right = CString::new(right).unwrap_or_default();
                ffi::mjr_overlay(
                    ffi::mjtFont__mjFONT_SHADOW as c_int,
                    ffi::mjtGridPos__mjGRID_TOPLEFT as c_int,
                    viewport,
                    left.as_ptr(),
                    right.as_ptr(),
                    &*self.context,
                );
            }
            if let Some(caption) = caption {
                let caption = CString::new(caption).unwrap_or_default();
                ffi::mjr_overlay(
                    ffi::mjtFont__mjFONT_SHADOW as c_int,
                    ffi::mjtGridPos__mjGRID_BOTTOMLEFT as c_int,
                    viewport,
                    caption.as_ptr(),
                    std::ptr::null(),
                    &*self.context,
                );
            }
            ffi::mjr_readPixels(
                rgb.as_mut_ptr(),
                std::ptr::null_mut(),
                viewport,
                &*self.context,
            );
        }
        flip_rows(&mut rgb, 3 * self.width as usize);
        Image {
            width: self.width,
            height: self.height,
            rgb,
        }
    }

    /// Where a world point appears in the last image drawn, in pixels from
    /// the top-left corner (`None` behind the camera).
    pub fn project(&self, point: [f64; 3]) -> Option<(f64, f64)> {
        let cam = &self.scene.camera[0];
        let f = cam.forward.map(f64::from);
        let up = cam.up.map(f64::from);
        let right = [
            f[1] * up[2] - f[2] * up[1],
            f[2] * up[0] - f[0] * up[2],
            f[0] * up[1] - f[1] * up[0],
        ];
        let v: [f64; 3] = std::array::from_fn(|i| point[i] - f64::from(cam.pos[i]));
        let dot = |a: [f64; 3]| a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
        let depth = dot(f);
        if depth <= 0.0 {
            return None;
        }
        let near = f64::from(cam.frustum_near);
        let (bottom, top) = (f64::from(cam.frustum_bottom), f64::from(cam.frustum_top));
        let half_width = 0.5 * (top - bottom) * f64::from(self.width) / f64::from(self.height);
        let left = f64::from(cam.frustum_center) - half_width;
        let x = dot(right) * near / depth;
        let y = dot(up) * near / depth;
        let px = (x - left) / (2.0 * half_width) * f64::from(self.width);
        let py = (1.0 - (y - bottom) / (top - bottom)) * f64::from(self.height);
        Some((px, py))
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // SAFETY: made by mjr_makeContext and mjv_makeScene, freed once,
        // with the context still current (gl drops after this).
        unsafe {
            ffi::mjr_freeContext(&mut *self.context);
            ffi::mjv_freeScene(&mut *self.scene);
        }
    }
}

/// MuJoCo's font scale for images `height` pixels high: text stays about
/// a twentieth of the height.
fn font_scale(height: u32) -> c_int {
    let scale = match height {
        0..360 => ffi::mjtFontScale__mjFONTSCALE_50,
        360..720 => ffi::mjtFontScale__mjFONTSCALE_100,
        720..1080 => ffi::mjtFontScale__mjFONTSCALE_150,
        _ => ffi::mjtFontScale__mjFONTSCALE_200,
    };
    scale as c_int
}

fn mj_camera(model: &Model, camera: &Camera) -> Result<ffi::mjvCamera, RenderError> {
    // SAFETY: fills the struct.
    let mut cam = unsafe {
        let mut cam = MaybeUninit::<ffi::mjvCamera>::uninit();
        ffi::mjv_defaultCamera(cam.as_mut_ptr());
        cam.assume_init()
    };
    match camera {
        Camera::Named(name) => {
            let id = model.require(ObjKind::Camera, name)?;
            cam.type_ = ffi::mjtCamera__mjCAMERA_FIXED as c_int;
            cam.fixedcamid = id as c_int;
        }
        Camera::Free {
            lookat,
            distance,
            azimuth,
            elevation,
        } => {
            cam.type_ = ffi::mjtCamera__mjCAMERA_FREE as c_int;
            cam.lookat = *lookat;
            cam.distance = *distance;
            cam.azimuth = *azimuth;
            cam.elevation = *elevation;
        }
    }
    Ok(cam)
}

fn flip_rows(pixels: &mut [u8], stride: usize) {
    let rows = pixels.len() / stride;
    for r in 0..rows / 2 {
        let (top, bottom) = pixels.split_at_mut((rows - 1 - r) * stride);
        top[r * stride..(r + 1) * stride].swap_with_slice(&mut bottom[..stride]);
    }
}

/// Lowers the calling thread's scheduling priority to the lowest (nice
/// 19), so a viewer's rendering yields the cores to the run. Best effort:
/// an error leaves the priority as it was.
pub fn lower_this_threads_priority() {
    // SAFETY: gettid has no preconditions; setpriority on this thread's id
    // changes only its nice value (Linux applies PRIO_PROCESS to one thread).
    unsafe {
        let tid = libc::gettid();
        let _ = libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, 19);
    }
}
