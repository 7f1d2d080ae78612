//! Commands from outside the runner (Ctrl-C, the UI's `q` and `p`): flags the
//! runner reads between rollouts, so it never blocks on its consumers.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Debug, Default)]
pub struct Control {
    stop: AtomicBool,
    pause: AtomicBool,
}

impl Control {
    pub fn new() -> Control {
        Control::default()
    }

    /// Asks the run to stop after the rollouts in flight. Returns whether a
    /// stop had already been asked for.
    pub fn request_stop(&self) -> bool {
        self.stop.swap(true, Ordering::SeqCst)
    }

    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// Pauses or resumes before the next rollout.
    pub fn set_paused(&self, paused: bool) {
        self.pause.store(paused, Ordering::SeqCst);
    }

    pub fn paused(&self) -> bool {
        self.pause.load(Ordering::SeqCst)
    }

    /// Blocks while paused (a stop ends the wait); returns whether to stop.
    pub fn checkpoint(&self) -> bool {
        while self.paused() && !self.stop_requested() {
            std::thread::sleep(Duration::from_millis(20));
        }
        self.stop_requested()
    }
}
