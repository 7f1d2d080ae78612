//! The two ways the UI is opened from the command line: `crto run` on a
//! terminal (the run on a background thread, its events through a channel)
//! and `crto view RUN_DIR` (the run directory's `events.jsonl`).

use std::io;
use std::path::Path;
use std::sync::Arc;
use std::sync::mpsc;

use super::app::{ChannelSink, CrosstermInput, FRAME, run_loop};
use super::scene::SceneFeed;
use super::state::{Mode, UiState};
use super::tail::Tail;
use super::terminal::TerminalGuard;
use super::theme::Theme;
use crate::runner::{Control, RunFailure, RunFiles, RunOptions, RunSummary, run_workflow};
use crate::workflow::Workflow;

/// How a live UI session ended (made once per run, so not boxed).
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum LiveEnd {
    /// The run ended (completed, interrupted or failed) and the UI closed.
    Run(Result<RunSummary, RunFailure>),
    /// A second Ctrl-C: the UI left without waiting for the run.
    Aborted,
}

/// Runs the workflow on a background thread and shows it until the user
/// leaves (`q` after the end, or `q` mid-run once the stop has landed).
///
/// With `scene`, a panel shows the rollout in progress, drawn by MuJoCo's
/// renderer on a thread of its own.
pub fn run_live(
    wf: &Workflow,
    options: &RunOptions,
    control: Arc<Control>,
    scene: bool,
) -> io::Result<LiveEnd> {
    let (tx, rx) = mpsc::channel();
    let mut options = options.clone();
    let feed = scene.then(|| {
        let tap = Arc::new(crate::sim::SceneTap::new());
        options.scene_tap = Some(tap.clone());
        SceneFeed::live(wf, tap)
    });
    let runner = {
        let (wf, options, control) = (wf.clone(), options.clone(), control.clone());
        std::thread::Builder::new()
            .name("crto-runner".into())
            .spawn(move || run_workflow(&wf, &options, &mut ChannelSink(tx), &control))?
    };
    let mut state = UiState::new(Mode::Live, Theme::from_env());
    let end = {
        let mut guard = match TerminalGuard::enter() {
            Ok(guard) => guard,
            Err(e) => {
                control.request_stop();
                let _ = runner.join();
                return Err(e);
            }
        };
        let mut rx = rx;
        run_loop(
            guard.terminal(),
            &mut state,
            &mut rx,
            &mut CrosstermInput::new(),
            Some(&control),
            FRAME,
            feed.as_ref(),
        )
        // The guard drops here: the terminal is restored.
    };
    match end {
        Ok(end) if end.aborted => Ok(LiveEnd::Aborted),
        Ok(_) => Ok(LiveEnd::Run(
            runner
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
        )),
        Err(e) => {
            control.request_stop();
            let _ = runner.join();
            Err(e)
        }
    }
}

/// Shows a run directory: a finished run as it ended, a running one as it
/// goes (its `events.jsonl` polled). With `scene`, a panel plays its
/// recorded episodes, re-simulated (`[` `]` choose the iteration).
pub fn view(run_dir: &Path, scene: bool) -> io::Result<()> {
    let events = RunFiles::new(run_dir).events_path();
    let mut tail = Tail::open(&events).map_err(|e| {
        io::Error::new(
            e.kind(),
            format!(
                "{} is not a crto run directory (cannot open {}: {e})",
                run_dir.display(),
                events.display()
            ),
        )
    })?;
    let mut state = UiState::new(Mode::View, Theme::from_env());
    let feed = scene.then(|| SceneFeed::replay(run_dir.to_path_buf()));
    let mut guard = TerminalGuard::enter()?;
    run_loop(
        guard.terminal(),
        &mut state,
        &mut tail,
        &mut CrosstermInput::new(),
        None,
        FRAME,
        feed.as_ref(),
    )?;
    Ok(())
}
