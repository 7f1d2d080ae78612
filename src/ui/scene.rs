//! The scene panel's feed: the UI's one window onto the simulator. A worker
//! thread at the lowest priority draws the scene with MuJoCo's renderer
//! ([`crate::sim::render`]) a few times a second and keeps the latest
//! image; the UI takes it each frame. Frames are dropped, never queued, so
//! a slow renderer costs the run nothing but the copy of a state now and
//! then ([`SceneTap`]).
//!
//! Two sources: a live run's tap (the latest film of rollout 0 of each
//! batch, played while the next batch runs; each step of the LLM phase), or a finished run's recorded episodes, re-simulated exactly
//! ([`crate::runner::replay`]) and played in a loop (`crto view`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::runner::RunFiles;
use crate::runner::plan::task_spec;
use crate::runner::replay::{Episode, Frame, Recorded, replay};
use crate::sim::render::{self, Camera, Image, Renderer};
use crate::sim::{Env, Film, Model, SceneState, SceneTap};
use crate::workflow::Workflow;

/// The live panel's frame interval: 10 frames a second at most (a film
/// of [`crate::sim::FILM_FRAMES`] frames plays in 2.5 s).
const LIVE_INTERVAL: Duration = Duration::from_millis(100);
/// How fast a recorded episode plays: 20 steps a second.
const PLAY_INTERVAL: Duration = Duration::from_millis(50);
/// The renderer draws this many pixels per panel pixel on each side, and
/// the feed averages them (a smoother picture at terminal resolution).
const SUPERSAMPLE: u32 = 3;

/// One image for the panel.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneFrame {
    pub image: Arc<Image>,
    /// What it shows, e.g. "step 57" or "iteration 3, rollout 0 · step 57/200".
    pub caption: String,
}

#[derive(Default)]
struct Shared {
    stop: AtomicBool,
    /// The panel's size in pixels; none while it is hidden (the worker idles).
    wanted: Mutex<Option<(u32, u32)>>,
    frame: Mutex<Option<SceneFrame>>,
    /// Why there is no picture (no OpenGL, a replay that failed).
    note: Mutex<Option<String>>,
    /// The episode a viewer asked for (replay feeds).
    request: Mutex<Option<Episode>>,
}

/// A running feed; dropping it stops its thread.
pub struct SceneFeed {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    /// The recorded episodes (replay feeds).
    pub recorded: Option<Recorded>,
}

impl SceneFeed {
    /// Watches a live run of `wf` through `tap`.
    pub fn live(wf: &Workflow, tap: Arc<SceneTap>) -> SceneFeed {
        let shared = Arc::new(Shared::default());
        let (scene, spec, seed) = (wf.task.scene.clone(), task_spec(wf), wf.seed);
        let thread = spawn(&shared, move |shared| {
            // The default camera frames the run's start (one object position).
            let camera = Model::from_xml(&scene)
                .map(Arc::new)
                .and_then(|model| {
                    let mut env = Env::new(model.clone(), spec)?;
                    let start = env.reset(seed);
                    Ok(Camera::default_for(&model, start.tcp, start.goal))
                })
                .map_err(|e| e.to_string());
            let camera = match camera {
                Ok(camera) => camera,
                Err(e) => return set(&shared.note, Some(e)),
            };
            let mut painter = Painter::new(scene, camera);
            let mut film = Film::default();
            let mut at = 0;
            let mut shown: Option<(u64, usize, (u32, u32))> = None;
            while !shared.stop.load(Ordering::Relaxed) {
                std::thread::sleep(LIVE_INTERVAL);
                if let Some(newer) = tap.newer_than(film.serial) {
                    film = newer;
                    at = 0;
                }
                let (Some(size), Some((step, state))) = (get(&shared.wanted), film.frames.get(at))
                else {
                    continue;
                };
                // The last frame is held until a new film comes.
                if shown != Some((film.serial, at, size)) {
                    if !painter.paint(shared, size, state, format!("step {step}")) {
                        return;
                    }
                    shown = Some((film.serial, at, size));
                }
                at = (at + 1).min(film.frames.len() - 1);
            }
        });
        SceneFeed {
            shared,
            thread,
            recorded: None,
        }
    }

    /// Plays the recorded episodes of the run in `run_dir`, starting with
    /// the final controller's first rollout (or the LLM phase of a run that
    /// has no LQR rollout).
    pub fn replay(run_dir: PathBuf) -> SceneFeed {
        let shared = Arc::new(Shared::default());
        let files = RunFiles::new(&run_dir);
        let recorded = Recorded::of(&files).ok();
        let first = match &recorded {
            Some(r) if r.rows.is_empty() && r.llm_steps > 0 => Episode::Llm,
            _ => Episode::Final { rollout: 0 },
        };
        set(&shared.request, Some(first));
        let thread = spawn(&shared, move |shared| {
            let mut painter: Option<Painter> = None;
            let mut playing: Option<(String, Vec<Frame>)> = None;
            let mut at = 0;
            while !shared.stop.load(Ordering::Relaxed) {
                std::thread::sleep(PLAY_INTERVAL);
                if let Some(episode) = take(&shared.request) {
                    match replay(&files, episode) {
                        Ok(r) => {
                            if painter.is_none() {
                                let start = &r.frames[0].feedback;
                                let camera = Model::from_xml(&r.scene)
                                    .map(|m| Camera::default_for(&m, start.tcp, start.goal));
                                match camera {
                                    Ok(c) => painter = Some(Painter::new(r.scene.clone(), c)),
                                    Err(e) => return set(&shared.note, Some(e.to_string())),
                                }
                            }
                            set(&shared.note, None);
                            let label = match r.iteration {
                                Some(k) => format!("iter {k} r{}", r.rollout),
                                None => "LLM".to_owned(),
                            };
                            playing = Some((label, r.frames));
                            at = 0;
                        }
                        Err(e) => set(&shared.note, Some(e.to_string())),
                    }
                }
                let (Some(size), Some((label, frames)), Some(painter)) =
                    (get(&shared.wanted), &playing, &mut painter)
                else {
                    continue;
                };
                let frame = &frames[at];
                let caption = format!(
                    "{label} · step {}/{}",
                    frame.feedback.step,
                    frames.len() - 1
                );
                if !painter.paint(shared, size, &frame.state, caption) {
                    return;
                }
                at = (at + 1) % frames.len();
            }
        });
        SceneFeed {
            shared,
            thread,
            recorded,
        }
    }

    /// Tells the feed the panel's size in pixels, or that it is hidden.
    pub fn want(&self, size: Option<(u32, u32)>) {
        set(&self.shared.wanted, size);
    }

    pub fn latest(&self) -> Option<SceneFrame> {
        get(&self.shared.frame)
    }

    /// Why the panel has no picture, if it has none.
    pub fn note(&self) -> Option<String> {
        get(&self.shared.note)
    }

    /// Plays `episode` next (replay feeds).
    pub fn play(&self, episode: Episode) {
        set(&self.shared.request, Some(episode));
    }
}

impl Drop for SceneFeed {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn spawn(
    shared: &Arc<Shared>,
    work: impl FnOnce(&Shared) + Send + 'static,
) -> Option<JoinHandle<()>> {
    let shared = shared.clone();
    std::thread::Builder::new()
        .name("crto-scene".into())
        .spawn(move || {
            render::lower_this_threads_priority();
            work(&shared);
        })
        .ok()
}

/// A renderer remade when the panel's size changes.
struct Painter {
    scene: PathBuf,
    camera: Camera,
    renderer: Option<(Renderer, (u32, u32))>,
}

impl Painter {
    fn new(scene: PathBuf, camera: Camera) -> Painter {
        Painter {
            scene,
            camera,
            renderer: None,
        }
    }

    /// Draws `state` at `size` into the shared frame; false (with a note)
    /// when no renderer can be made, so the worker ends.
    fn paint(
        &mut self,
        shared: &Shared,
        size: (u32, u32),
        state: &SceneState,
        caption: String,
    ) -> bool {
        if self.renderer.as_ref().is_none_or(|(_, s)| *s != size) {
            self.renderer = None;
            let (w, h) = (size.0.max(6) * SUPERSAMPLE, size.1.max(6) * SUPERSAMPLE);
            match Renderer::new(&self.scene, w, h, &self.camera) {
                Ok(r) => self.renderer = Some((r, size)),
                Err(e) => {
                    set(&shared.note, Some(format!("no scene: {e}")));
                    return false;
                }
            }
        }
        let (renderer, _) = self.renderer.as_mut().expect("made above");
        let big = renderer.render(state, None, None);
        let image = downsample(&big, SUPERSAMPLE);
        set(
            &shared.frame,
            Some(SceneFrame {
                image: Arc::new(image),
                caption,
            }),
        );
        true
    }
}

/// Averages `factor` x `factor` blocks of pixels.
pub fn downsample(image: &Image, factor: u32) -> Image {
    let (w, h) = (image.width / factor, image.height / factor);
    let mut rgb = Vec::with_capacity(3 * (w * h) as usize);
    let n = factor * factor;
    for y in 0..h {
        for x in 0..w {
            let mut sum = [0u32; 3];
            for dy in 0..factor {
                for dx in 0..factor {
                    let p = image.pixel(x * factor + dx, y * factor + dy);
                    for c in 0..3 {
                        sum[c] += u32::from(p[c]);
                    }
                }
            }
            rgb.extend(sum.map(|s| (s / n) as u8));
        }
    }
    Image {
        width: w,
        height: h,
        rgb,
    }
}

fn set<T>(slot: &Mutex<Option<T>>, value: Option<T>) {
    if let Ok(mut slot) = slot.lock() {
        *slot = value;
    }
}

fn get<T: Clone>(slot: &Mutex<Option<T>>) -> Option<T> {
    slot.lock().ok().and_then(|s| s.clone())
}

fn take<T>(slot: &Mutex<Option<T>>) -> Option<T> {
    slot.lock().ok().and_then(|mut s| s.take())
}
