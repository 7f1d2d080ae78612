//! Commands from outside the runner (Ctrl-C, SIGTERM, SIGHUP, the UI's `q`
//! and `p`): flags the runner reads between rollouts, so it never blocks on
//! its consumers. The stop flag also cancels an LLM request in flight.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::time::Duration;

#[derive(Debug, Default)]
pub struct Control {
    stop: Arc<AtomicBool>,
    /// The signal that asked for the stop (0: none, or the UI's `q`).
    signal: AtomicI32,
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

    /// [`Control::request_stop`] on behalf of a signal, which decides the
    /// exit code (128 + its number).
    pub fn request_stop_by_signal(&self, signal: i32) -> bool {
        let _ = self
            .signal
            .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
        self.request_stop()
    }

    /// The signal that stopped the run, if one did.
    pub fn stop_signal(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s),
        }
    }

    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// The stop flag itself, for work that must end when it is set (an
    /// LLM request in flight).
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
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
