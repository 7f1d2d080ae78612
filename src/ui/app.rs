//! The UI loop, generic over the ratatui `Backend` so tests run it on a
//! `TestBackend`: each frame it applies every pending run event, draws once,
//! then waits for keys until the next frame is due. Thousands of
//! `StepTaken` events a second cost one draw a frame.
//!
//! std threads and channels instead of `tokio::select!` (STYLE.md section
//! 5 allows an equivalent): the runner is synchronous, and crossterm's
//! `poll(timeout)` is the frame interval, so the build stays light.

use std::io;
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::{Duration, Instant};

use crossterm::event::Event;
use ratatui::Terminal;
use ratatui::backend::Backend;

use super::scene::SceneFeed;
use super::state::{Action, UiState};
use crate::runner::{Control, EventSink, RunEvent};

/// 25 frames a second.
pub const FRAME: Duration = Duration::from_millis(40);

/// One answer of a [`RunSource`]. Moved straight into `apply`, so the
/// event is not boxed (that would cost an allocation per step).
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Next {
    Event(RunEvent),
    /// Nothing now; ask again next frame.
    Empty,
    /// No event will come any more.
    Closed,
}

/// Where the run's events come from: the live run's channel, or a run
/// directory's `events.jsonl`.
pub trait RunSource {
    fn next(&mut self) -> Next;
}

impl RunSource for Receiver<RunEvent> {
    fn next(&mut self) -> Next {
        match self.try_recv() {
            Ok(event) => Next::Event(event),
            Err(TryRecvError::Empty) => Next::Empty,
            Err(TryRecvError::Disconnected) => Next::Closed,
        }
    }
}

/// Scripted events (tests, a finished run read at once).
impl RunSource for std::vec::IntoIter<RunEvent> {
    fn next(&mut self) -> Next {
        match Iterator::next(self) {
            Some(event) => Next::Event(event),
            None => Next::Closed,
        }
    }
}

/// The sink the runner thread writes to: it never blocks (the channel is
/// unbounded), and a UI that has gone away is ignored.
pub struct ChannelSink(pub Sender<RunEvent>);

impl EventSink for ChannelSink {
    fn emit(&mut self, event: &RunEvent) {
        let _ = self.0.send(event.clone());
    }
}

/// Where keys and resizes come from.
pub trait InputSource {
    /// Waits up to `timeout` for one terminal event.
    fn poll(&mut self, timeout: Duration) -> io::Result<Option<Event>>;
}

/// The real terminal, read on a thread of its own: on a terminal that hung
/// up, crossterm's `poll` can spin without returning, and the UI must
/// still draw, see the run end and leave.
pub struct CrosstermInput {
    events: std::sync::mpsc::Receiver<io::Result<Event>>,
}

impl CrosstermInput {
    pub fn new() -> CrosstermInput {
        let (tx, events) = std::sync::mpsc::channel();
        let _ = std::thread::Builder::new()
            .name("crto-input".into())
            .spawn(move || {
                loop {
                    let read = match crossterm::event::poll(Duration::from_millis(100)) {
                        Ok(true) => crossterm::event::read().map(Some),
                        Ok(false) => Ok(None),
                        Err(e) => Err(e),
                    };
                    let failed = read.is_err();
                    let sent = match read {
                        Ok(None) => Ok(()),
                        Ok(Some(event)) => tx.send(Ok(event)),
                        Err(e) => tx.send(Err(e)),
                    };
                    // The UI is gone, or the terminal is.
                    if sent.is_err() || failed {
                        return;
                    }
                }
            });
        CrosstermInput { events }
    }
}

impl Default for CrosstermInput {
    fn default() -> Self {
        CrosstermInput::new()
    }
}

impl InputSource for CrosstermInput {
    fn poll(&mut self, timeout: Duration) -> io::Result<Option<Event>> {
        match self.events.recv_timeout(timeout) {
            Ok(event) => event.map(Some),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Ok(None),
            // The reader ended after an error it sent: no more input.
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                std::thread::sleep(timeout);
                Ok(None)
            }
        }
    }
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoopEnd {
    /// Frames drawn.
    pub frames: u64,
    /// The user asked to leave without waiting for the run (second Ctrl-C).
    pub aborted: bool,
}

/// Runs the UI until the state says to leave. `control` receives the stop
/// and pause requests (none when only viewing); `scene` feeds the scene
/// panel (none: no panel).
pub fn run_loop<B: Backend>(
    terminal: &mut Terminal<B>,
    state: &mut UiState,
    source: &mut dyn RunSource,
    input: &mut dyn InputSource,
    control: Option<&Control>,
    frame: Duration,
    scene: Option<&SceneFeed>,
) -> io::Result<LoopEnd> {
    let mut frames = 0;
    if let Some(feed) = scene {
        state.scene.available = true;
        state.scene.recorded.clone_from(&feed.recorded);
    }
    loop {
        let due = Instant::now() + frame;
        state.tick(Instant::now());
        drain(state, source);
        let size = terminal.size()?;
        state.screen_width = size.width;
        if let Some(feed) = scene {
            state.scene.frame = feed.latest();
            state.scene.note = feed.note();
            let area = ratatui::layout::Rect::new(0, 0, size.width, size.height);
            feed.want(state.scene_area(area).map(UiState::scene_pixels));
            if let Some(episode) = state.scene.requested.take() {
                feed.play(episode);
            }
        }
        terminal.draw(|f| f.render_widget(&*state, f.area()))?;
        frames += 1;
        // A run a signal stopped (SIGTERM from a scheduler, SIGHUP from a
        // closed terminal) leaves once it has ended: nobody may be there to
        // press q.
        let signalled = control.is_some_and(|c| c.stop_signal().is_some());
        if state.should_exit() || (signalled && state.finished()) {
            return Ok(LoopEnd {
                frames,
                aborted: false,
            });
        }
        // Keys until the next frame is due.
        loop {
            let now = Instant::now();
            let wait = due.saturating_duration_since(now);
            let Some(event) = input.poll(wait)? else {
                break;
            };
            if let Event::Key(key) = event {
                match state.on_key(key) {
                    Action::None => {}
                    Action::Stop => {
                        if let Some(c) = control {
                            c.request_stop();
                        }
                    }
                    Action::Pause(paused) => {
                        if let Some(c) = control {
                            c.set_paused(paused);
                        }
                    }
                    Action::Abort => {
                        return Ok(LoopEnd {
                            frames,
                            aborted: true,
                        });
                    }
                }
                if state.should_exit() {
                    break;
                }
            }
            // A resize is drawn at the next frame (ratatui resizes in draw).
            if Instant::now() >= due {
                break;
            }
        }
    }
}

/// Applies every event that is waiting (for at most half a frame, so a
/// flood of events still lets the UI draw; the rest wait in the channel).
pub fn drain(state: &mut UiState, source: &mut dyn RunSource) {
    let until = Instant::now() + FRAME / 2;
    for n in 0u64.. {
        if n % 1024 == 1023 && Instant::now() >= until {
            return;
        }
        match source.next() {
            Next::Event(event) => state.apply(&event),
            Next::Empty => return,
            Next::Closed => {
                state.source_closed = true;
                return;
            }
        }
    }
}
