//! A tap on a running simulation for a viewer. The episode being watched
//! (rollout 0 of each batch, or the LLM phase) offers its state after each
//! step; the tap keeps every few steps' state as a short film and
//! publishes it when the episode ends, or at once for a slow episode that
//! wants each step seen. A viewer plays the latest film while the next
//! batch runs. Copying a few dozen states per episode costs the run
//! nothing measurable.

use std::sync::Mutex;

use super::data::{Data, SceneState};

/// About this many frames of each episode are kept.
pub const FILM_FRAMES: usize = 25;

/// An episode's kept states, in step order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Film {
    /// `(steps taken, state)`.
    pub frames: Vec<(usize, SceneState)>,
    /// Counts films published, so a viewer can tell a new one.
    pub serial: u64,
}

/// Where a viewer reads the simulation (shared between the rollout thread
/// and the viewer's thread).
#[derive(Debug, Default)]
pub struct SceneTap {
    recording: Mutex<Vec<(usize, SceneState)>>,
    latest: Mutex<Film>,
}

impl SceneTap {
    pub fn new() -> SceneTap {
        SceneTap::default()
    }

    /// Step `step` (0 after the reset) of an episode of `horizon` steps.
    pub fn offer(&self, data: &Data, step: usize, horizon: usize) {
        let stride = (horizon / FILM_FRAMES).max(1);
        if step % stride != 0 && step != horizon {
            return;
        }
        let Ok(mut recording) = self.recording.lock() else {
            return;
        };
        if step == 0 {
            recording.clear();
        }
        recording.push((step, data.scene_state()));
        if step == horizon {
            let frames = std::mem::take(&mut *recording);
            self.publish(frames);
        }
    }

    /// Publishes this one state at once (an episode too slow to wait for).
    pub fn show_now(&self, data: &Data, step: usize) {
        self.publish(vec![(step, data.scene_state())]);
    }

    fn publish(&self, frames: Vec<(usize, SceneState)>) {
        if let Ok(mut latest) = self.latest.lock() {
            let serial = latest.serial + 1;
            *latest = Film { frames, serial };
        }
    }

    /// The latest film, if newer than `seen` (a serial).
    pub fn newer_than(&self, seen: u64) -> Option<Film> {
        let latest = self.latest.lock().ok()?;
        (latest.serial > seen && !latest.frames.is_empty()).then(|| latest.clone())
    }
}
