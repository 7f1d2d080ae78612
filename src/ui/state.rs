//! What the terminal UI knows about a run: built only from the run's events
//! (`apply`) and the user's keys (`on_key`). It holds no runner state and no
//! terminal; drawing (`render.rs`) reads it through a shared reference.
//!
//! Memory stays bounded: only rollout 0 of the current iteration (or the LLM
//! step stream) keeps its steps, and the LLM log keeps the latest
//! [`MAX_EXCHANGES`] exchanges.

use std::time::Instant;

use crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

use super::header::Timing;
use super::scene_panel::{SCENE_MIN_WIDTH, ScenePanel};
use super::theme::Theme;
use crate::llm::Provider;
use crate::runner::{IterationMetrics, ParseResult, Phase, RunEvent, RunEventKind, RunSummary};
use crate::types::Choice;
use crate::workflow::Method;

/// The most LLM exchanges kept for the LLM panel.
pub const MAX_EXCHANGES: usize = 500;

/// Rows a PgUp/PgDn moves.
const PAGE: usize = 5;

/// Whether the UI drives a run (keys reach its `Control`) or only views one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// `crto run`: `q` stops the run, `p` pauses it.
    Live,
    /// `crto view`: `q` closes the viewer; the run is not touched.
    View,
}

/// Where the run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunPhase {
    Starting,
    Llm { step: usize },
    Iteration { iteration: usize },
    Evaluation,
    Done,
}

/// The panels that scroll; Tab moves between them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Focus {
    Iterations,
    Llm,
}

/// One exchange with the LLM, as the LLM panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct LlmExchange {
    pub step: usize,
    pub attempt: usize,
    pub sent: String,
    pub reply: String,
    pub parse: ParseResult,
    pub latency_s: f64,
    pub prompt_tokens: u64,
    pub cached_tokens: u64,
    pub completion_tokens: u64,
}

/// The steps of the rollout the per-step chart shows.
#[derive(Debug, Clone, PartialEq)]
pub struct StepTrace {
    pub phase: Phase,
    pub iteration: Option<usize>,
    /// (step, reachDist, goalDist), in step order.
    pub points: Vec<(f64, f64, f64)>,
}

/// What a key asks of the loop besides the state change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    None,
    /// Ask the run to stop after the rollouts in flight.
    Stop,
    /// Pause (true) or resume (false) the run.
    Pause(bool),
    /// Leave at once (a second Ctrl-C while stopping).
    Abort,
}

#[derive(Debug, Clone)]
pub struct UiState {
    pub mode: Mode,
    pub theme: Theme,
    pub name: String,
    /// The run's method (none before `run_started`).
    pub method: Option<Method>,
    /// The LLM model, when the method has an LLM phase.
    pub model: Option<String>,
    pub task: String,
    pub seed: Option<u64>,
    pub horizon: usize,
    pub iterations_planned: usize,
    pub samples: usize,
    pub run_dir: String,
    pub phase: RunPhase,
    pub elapsed_s: f64,
    /// Rollouts finished in the current iteration.
    pub rollouts_done: usize,
    pub trace: Option<StepTrace>,
    /// The task has obstacles (its steps report a clearance): the table
    /// shows the collision rate.
    pub obstacles: bool,
    pub iterations: Vec<IterationMetrics>,
    pub exchanges: Vec<LlmExchange>,
    /// Exchanges dropped from the front to keep memory bounded.
    pub exchanges_dropped: usize,
    pub prompt_tokens: u64,
    pub cached_tokens: u64,
    pub completion_tokens: u64,
    pub summary: Option<RunSummary>,
    pub events_seen: usize,
    pub paused: bool,
    /// `q` was pressed: leave once the run has finished.
    pub quit_requested: bool,
    pub focus: Focus,
    /// Selected iteration row; `None` follows the latest.
    pub table_selected: Option<usize>,
    /// Selected LLM exchange; `None` follows the latest.
    pub llm_selected: Option<usize>,
    pub show_help: bool,
    /// The event source ended without a `run_finished` (setup error, a
    /// crashed run, the end of a cut-off file).
    pub source_closed: bool,
    /// The loop's clock at the last frame ([`UiState::tick`]), and at the
    /// last event: between events (a long LLM call) the shown elapsed time
    /// goes on from the last event's.
    pub(super) now: Option<Instant>,
    pub(super) last_event_at: Option<Instant>,
    pub timing: Timing,
    pub scene: ScenePanel,
    /// The screen's width at the last frame (for `v`).
    pub screen_width: u16,
}

impl UiState {
    pub fn new(mode: Mode, theme: Theme) -> UiState {
        UiState {
            mode,
            theme,
            name: String::new(),
            method: None,
            model: None,
            task: String::new(),
            seed: None,
            horizon: 0,
            iterations_planned: 0,
            samples: 0,
            run_dir: String::new(),
            phase: RunPhase::Starting,
            elapsed_s: 0.0,
            now: None,
            last_event_at: None,
            rollouts_done: 0,
            trace: None,
            obstacles: false,
            iterations: Vec::new(),
            exchanges: Vec::new(),
            exchanges_dropped: 0,
            prompt_tokens: 0,
            cached_tokens: 0,
            completion_tokens: 0,
            summary: None,
            events_seen: 0,
            paused: false,
            quit_requested: false,
            focus: Focus::Iterations,
            table_selected: None,
            llm_selected: None,
            show_help: false,
            source_closed: false,
            timing: Timing::default(),
            scene: ScenePanel::default(),
            screen_width: 0,
        }
    }

    /// Whether the scene panel is drawn on a screen `width` columns wide.
    pub fn scene_visible(&self, width: u16) -> bool {
        self.scene.available && self.scene.shown.unwrap_or(width >= SCENE_MIN_WIDTH)
    }

    pub fn finished(&self) -> bool {
        self.summary.is_some()
    }

    /// Whether the loop should close the UI now.
    pub fn should_exit(&self) -> bool {
        match self.mode {
            Mode::View => self.quit_requested,
            // A live run that ended without a summary cannot finish: leave.
            Mode::Live => {
                (self.quit_requested && self.finished()) || (self.source_closed && !self.finished())
            }
        }
    }

    pub fn tokens(&self) -> u64 {
        self.prompt_tokens + self.completion_tokens
    }

    pub fn outcome_label(&self) -> &'static str {
        match &self.summary {
            Some(s) => s.outcome.label(),
            None if self.source_closed && self.mode == Mode::View => "unfinished",
            None => "running",
        }
    }

    /// The loop's clock, once a frame (tests pass their own instants).
    pub fn tick(&mut self, now: Instant) {
        self.now = Some(now);
    }

    /// The run's elapsed time as the header shows it: the last event's,
    /// plus the time since it arrived while a live run goes on, so the
    /// header moves during a long LLM call too.
    pub fn shown_elapsed_s(&self) -> f64 {
        match (self.mode, self.finished(), self.now, self.last_event_at) {
            (Mode::Live, false, Some(now), Some(at)) => {
                self.elapsed_s + now.saturating_duration_since(at).as_secs_f64()
            }
            _ => self.elapsed_s,
        }
    }

    /// Takes one event of the run into the state.
    pub fn apply(&mut self, event: &RunEvent) {
        self.events_seen += 1;
        if event.elapsed_s >= self.elapsed_s {
            self.last_event_at = self.now;
        }
        self.elapsed_s = self.elapsed_s.max(event.elapsed_s);
        match &event.event {
            RunEventKind::RunStarted {
                name,
                method,
                provider,
                model,
                task,
                seed,
                horizon,
                iterations,
                samples,
                run_dir,
                resumed_after,
                llm_steps,
            } => {
                self.name.clone_from(name);
                self.method = Some(*method);
                // What answers the LLM phase: the server's model for
                // `openai`, else the provider itself (`oracle`, `feedback`).
                self.model = match provider {
                    Some(Provider::Openai) | None => model.clone(),
                    Some(Provider::Scripted) => Some(Provider::Oracle.spelling()),
                    Some(other) => Some(other.spelling()),
                };
                self.task.clone_from(task);
                self.seed = Some(*seed);
                self.horizon = *horizon;
                self.iterations_planned = *iterations;
                self.samples = *samples;
                self.run_dir.clone_from(run_dir);
                self.timing = Timing {
                    llm_steps: *llm_steps,
                    started_s: Some(event.elapsed_s),
                    ..Timing::default()
                };
                if let Some(k) = resumed_after {
                    // A resumed run continues at the row after k.
                    self.phase = RunPhase::Iteration { iteration: k + 1 };
                }
            }
            RunEventKind::StepTaken {
                phase,
                iteration,
                rollout,
                step,
                reach_dist,
                goal_dist,
                clearance,
                ..
            } => {
                self.obstacles |= clearance.is_some();
                if *phase == Phase::Llm {
                    self.timing.llm_last = Some((*step, event.elapsed_s));
                }
                self.phase = match (phase, iteration) {
                    (Phase::Llm, _) => RunPhase::Llm { step: *step },
                    // The last row is the final controller's evaluation.
                    (Phase::Lqr, Some(i)) if *i == self.iterations_planned => RunPhase::Evaluation,
                    (Phase::Lqr, Some(i)) => RunPhase::Iteration { iteration: *i },
                    (Phase::Lqr, None) => RunPhase::Evaluation,
                };
                if *rollout == 0 {
                    let same = self
                        .trace
                        .as_ref()
                        .is_some_and(|t| t.phase == *phase && t.iteration == *iteration);
                    if !same || *step == 1 {
                        self.trace = Some(StepTrace {
                            phase: *phase,
                            iteration: *iteration,
                            points: Vec::with_capacity(self.horizon.min(10_000)),
                        });
                        self.rollouts_done = 0;
                    }
                    if let Some(trace) = &mut self.trace {
                        trace.points.push((*step as f64, *reach_dist, *goal_dist));
                    }
                }
            }
            RunEventKind::RolloutFinished { .. } => {
                self.rollouts_done += 1;
            }
            RunEventKind::IterationFinished(m) => {
                self.timing.rows_s.push(event.elapsed_s);
                self.iterations.retain(|old| old.iteration != m.iteration);
                self.iterations.push(m.clone());
            }
            RunEventKind::LlmReplied {
                step,
                attempt,
                sent,
                reply,
                parse,
                latency_s,
                prompt_tokens,
                cached_tokens,
                completion_tokens,
            } => {
                if !matches!(
                    self.phase,
                    RunPhase::Iteration { .. } | RunPhase::Evaluation
                ) {
                    self.phase = RunPhase::Llm { step: *step };
                }
                self.prompt_tokens += prompt_tokens;
                self.cached_tokens += cached_tokens;
                self.completion_tokens += completion_tokens;
                if self.exchanges.len() == MAX_EXCHANGES {
                    self.exchanges.remove(0);
                    self.exchanges_dropped += 1;
                    self.llm_selected = self.llm_selected.map(|i| i.saturating_sub(1));
                }
                self.exchanges.push(LlmExchange {
                    step: *step,
                    attempt: *attempt,
                    sent: sent.clone(),
                    reply: reply.clone(),
                    parse: *parse,
                    latency_s: *latency_s,
                    prompt_tokens: *prompt_tokens,
                    cached_tokens: *cached_tokens,
                    completion_tokens: *completion_tokens,
                });
            }
            RunEventKind::RunFinished(summary) => {
                self.phase = RunPhase::Done;
                self.elapsed_s = self.elapsed_s.max(summary.wall_s);
                self.paused = false;
                self.summary = Some(summary.clone());
            }
        }
    }

    /// Takes one key; returns what the loop must do besides redrawing.
    pub fn on_key(&mut self, key: KeyEvent) -> Action {
        if key.kind == KeyEventKind::Release {
            return Action::None;
        }
        let ctrl_c =
            key.code == KeyCode::Char('c') && key.modifiers.contains(KeyModifiers::CONTROL);
        if self.show_help && !ctrl_c {
            // Any key closes the help; q still quits.
            self.show_help = false;
            if !matches!(key.code, KeyCode::Char('q')) {
                return Action::None;
            }
        }
        match key.code {
            _ if ctrl_c || key.code == KeyCode::Char('q') => self.quit(ctrl_c),
            KeyCode::Char('p') | KeyCode::Char(' ') => {
                if self.mode == Mode::Live && !self.finished() && !self.quit_requested {
                    self.paused = !self.paused;
                    Action::Pause(self.paused)
                } else {
                    Action::None
                }
            }
            KeyCode::Char('?') => {
                self.show_help = true;
                Action::None
            }
            KeyCode::Char('v') if self.scene.available => {
                self.scene.shown = Some(!self.scene_visible(self.screen_width));
                Action::None
            }
            KeyCode::Char(']') | KeyCode::Char('[') | KeyCode::Char('r') | KeyCode::Char('l')
                if self.scene.recorded.is_some() =>
            {
                self.choose_episode(key.code);
                Action::None
            }
            KeyCode::Tab | KeyCode::BackTab => {
                self.focus = match self.focus {
                    Focus::Iterations => Focus::Llm,
                    Focus::Llm => Focus::Iterations,
                };
                Action::None
            }
            KeyCode::Up | KeyCode::Char('k') => self.scroll(-1),
            KeyCode::Down | KeyCode::Char('j') => self.scroll(1),
            KeyCode::PageUp => self.scroll(-(PAGE as isize)),
            KeyCode::PageDown => self.scroll(PAGE as isize),
            KeyCode::Home | KeyCode::Char('g') => self.scroll(isize::MIN / 2),
            KeyCode::End | KeyCode::Char('G') => {
                *self.selected_mut() = None;
                Action::None
            }
            _ => Action::None,
        }
    }

    fn quit(&mut self, ctrl_c: bool) -> Action {
        if self.mode == Mode::View || self.finished() {
            self.quit_requested = true;
            return Action::None;
        }
        if self.quit_requested {
            // Already stopping: a second Ctrl-C leaves without waiting.
            return if ctrl_c { Action::Abort } else { Action::None };
        }
        self.quit_requested = true;
        self.paused = false;
        Action::Stop
    }

    fn selected_mut(&mut self) -> &mut Option<usize> {
        match self.focus {
            Focus::Iterations => &mut self.table_selected,
            Focus::Llm => &mut self.llm_selected,
        }
    }

    /// Moves the focused panel's selection by `delta` rows; moving past the
    /// last row follows the latest again.
    fn scroll(&mut self, delta: isize) -> Action {
        let len = match self.focus {
            Focus::Iterations => self.iterations.len(),
            Focus::Llm => self.exchanges.len(),
        };
        if len == 0 {
            return Action::None;
        }
        let selected = self.selected_mut();
        let current = selected.unwrap_or(len - 1) as isize;
        let next = current.saturating_add(delta);
        *selected = if next >= len as isize {
            None
        } else {
            Some(next.max(0) as usize)
        };
        Action::None
    }
}
