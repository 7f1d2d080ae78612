//! The terminal UI (ratatui + crossterm): watches a run live (`crto run` on
//! a terminal) or from its run directory (`crto view RUN_DIR`).
//!
//! It only consumes the run's events: the runner runs on its own thread and
//! writes `events.jsonl` before the UI sees anything, so a slow terminal
//! neither slows the run nor loses an event. It knows nothing of the
//! optimiser, and of the simulator only through `scene`: the scene panel's
//! feed, a thread that draws MuJoCo's picture of the run (from the run's
//! tap, or re-simulated from a run directory) and hands the UI images.
//! `state` is the model (`apply`, `on_key`), `render` draws it (with
//! `header`, `table`, `scene_panel` and `help`), `app` is the frame loop,
//! `terminal` owns the real terminal, `tail` follows a run directory.

pub mod app;
mod header;
mod help;
pub mod live;
pub mod render;
pub mod scene;
mod scene_panel;
pub mod state;
mod table;
pub mod tail;
pub mod terminal;
pub mod theme;

pub use app::{
    ChannelSink, CrosstermInput, FRAME, InputSource, LoopEnd, Next, RunSource, run_loop,
};
pub use live::{LiveEnd, run_live, view};
pub use state::{Action, Focus, LlmExchange, Mode, RunPhase, UiState};
pub use theme::Theme;

#[cfg(test)]
mod header_tests;
#[cfg(test)]
mod scene_tests;
#[cfg(test)]
mod tests;
