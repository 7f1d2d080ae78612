//! Whole-UI tests: scripted events into a `UiState`, drawn into a
//! `TestBackend` and snapshotted (insta), plus the loop's frame budget, the
//! keys and `NO_COLOR`. None of them needs MuJoCo, an LLM or a terminal.

use std::time::Duration;

use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Color;
use ratatui::widgets::Widget;

use super::app::{InputSource, run_loop};
use super::state::{Action, Focus, MAX_EXCHANGES, Mode, UiState};
use super::theme::Theme;
use crate::llm::Provider;
use crate::runner::{
    Control, IterationMetrics, ParseResult, Phase, RunEvent, RunEventKind, RunOutcome, RunSummary,
};
use crate::workflow::Method;

const RUN_DIR: &str = "runs/button-press-lgc/20261212-143500-s1";

pub(super) fn ev(elapsed_s: f64, event: RunEventKind) -> RunEvent {
    RunEvent { elapsed_s, event }
}

pub(super) fn started(method: &str) -> RunEvent {
    let method: Method = serde_json::from_value(method.into()).unwrap();
    let llm = method.uses_llm();
    ev(
        0.01,
        RunEventKind::RunStarted {
            name: format!("button-press-{method}"),
            method,
            provider: llm.then_some(Provider::Openai),
            model: llm.then(|| "smollm2-135m-instruct".into()),
            task: "button-press".into(),
            seed: 1,
            horizon: 200,
            iterations: 10,
            samples: 5,
            run_dir: RUN_DIR.into(),
            resumed_after: None,
            llm_steps: llm.then_some(20),
        },
    )
}

/// Distances that shrink over a rollout, faster in later iterations.
fn dists(iteration: usize, step: usize) -> (f64, f64) {
    let rate = 40.0 / (iteration as f64 + 1.0);
    let reach = 0.02 + 0.18 * (-(step as f64) / rate).exp();
    let goal = 0.004 + 0.05 * (-(step as f64) / (2.0 * rate)).exp() / iteration as f64;
    (reach, goal)
}

pub(super) fn step(
    phase: Phase,
    iteration: Option<usize>,
    rollout: usize,
    step: usize,
    t: f64,
) -> RunEvent {
    let (reach_dist, goal_dist) = dists(iteration.unwrap_or(1), step);
    ev(
        t,
        RunEventKind::StepTaken {
            phase,
            iteration,
            rollout,
            step,
            action: [0.1, -0.2, 0.05, 0.0],
            reward: -reach_dist,
            reach_dist,
            goal_dist,
            success: goal_dist < 0.01,
            clearance: None,
        },
    )
}

fn rollout_done(iteration: Option<usize>, rollout: usize, t: f64) -> RunEvent {
    let (reach, goal) = dists(iteration.unwrap_or(10), 200);
    ev(
        t,
        RunEventKind::RolloutFinished {
            phase: Phase::Lqr,
            iteration,
            rollout,
            success_any: goal < 0.01,
            success_last: goal < 0.01,
            first_success_step: (goal < 0.01).then_some(150),
            goal_dist_last: goal,
            goal_dist_min: goal,
            reach_dist_last: reach,
            reach_dist_min: reach,
            cost: -1000.0 - 100.0 * iteration.unwrap_or(10) as f64,
        },
    )
}

pub(super) fn metrics(i: usize) -> IterationMetrics {
    IterationMetrics {
        iteration: i,
        success_any: (0.2 * i as f64).min(1.0),
        success_last: (0.1 * i as f64).min(1.0),
        goal_dist_last: 0.04 / i as f64,
        goal_dist_min: 0.02 / i as f64,
        reach_dist_last: 0.15 / i as f64,
        reach_dist_min: 0.1 / i as f64,
        collision_rate: 0.0,
        path_length: 0.5,
        sample_cost: -1790.7 - 150.0 * i as f64,
        expected_cost: -1800.0 - 150.0 * i as f64,
        eta: 3.7 / i as f64,
        kl: 39.9 / i as f64,
        kl_target: 40.0 / i as f64,
        step_mult: 1.0,
        simulate_s: 0.08,
        fit_s: 0.25,
        optimize_s: 0.07,
        skipped: None,
    }
}

/// Iterations 1..=k complete (every step and rollout), as the runner emits.
fn iterations(k: usize) -> Vec<RunEvent> {
    let mut events = Vec::new();
    for i in 1..=k {
        let t = 0.4 * i as f64;
        for r in 0..5 {
            for s in 1..=200 {
                events.push(step(Phase::Lqr, Some(i), r, s, t));
            }
            events.push(rollout_done(Some(i), r, t));
        }
        events.push(ev(t, RunEventKind::IterationFinished(metrics(i))));
    }
    events
}

pub(super) fn finished_summary() -> RunSummary {
    summary(RunOutcome::Completed, 10)
}

fn summary(outcome: RunOutcome, completed: usize) -> RunSummary {
    RunSummary {
        name: "button-press-lgc".into(),
        method: Method::Lgc,
        task: "button-press".into(),
        seed: 1,
        outcome,
        iterations_completed: completed,
        iterations_planned: 10,
        final_success_any: Some(1.0),
        final_success_last: Some(1.0),
        final_goal_dist_last: Some(0.0011),
        final_goal_dist_min: Some(0.0008),
        final_reach_dist_last: Some(0.0213),
        final_reach_dist_min: Some(0.0201),
        final_collision_rate: None,
        final_path_length: None,
        best_success_any: Some(1.0),
        updates_to_target: Some(5),
        wall_s: 4.2,
        run_dir: RUN_DIR.into(),
    }
}

fn replied(step: usize, attempt: usize, parse: ParseResult, reply: &str) -> RunEvent {
    ev(
        0.3 * step as f64,
        RunEventKind::LlmReplied {
            step,
            attempt,
            sent: format!(
                "step {step}: reachDist 0.{:03} goalDist 0.051 hand [0.01, 0.62, 0.18] goal [0.00, 0.78, 0.12]",
                (180 - 20 * (step % 9)) % 1000
            ),
            reply: reply.into(),
            parse,
            latency_s: 0.42,
            prompt_tokens: 312 + 40 * step as u64,
            cached_tokens: 256,
            completion_tokens: 12,
        },
    )
}

pub(super) fn state_of(mode: Mode, events: &[RunEvent]) -> UiState {
    let mut state = UiState::new(mode, Theme::COLOR);
    for e in events {
        state.apply(e);
    }
    state
}

fn lgc_state(events: &[RunEvent]) -> UiState {
    state_of(Mode::Live, events)
}

pub(super) fn draw(state: &UiState, width: u16, height: u16) -> Terminal<TestBackend> {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    terminal.draw(|f| f.render_widget(state, f.area())).unwrap();
    terminal
}

pub(super) fn key(code: KeyCode) -> KeyEvent {
    KeyEvent::new(code, KeyModifiers::NONE)
}

fn ctrl_c() -> KeyEvent {
    KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)
}

pub(super) fn mid_lqr() -> Vec<RunEvent> {
    let mut events = vec![started("lgc")];
    events.extend(iterations(4));
    for s in 1..=120 {
        events.push(step(Phase::Lqr, Some(5), 0, s, 1.9));
    }
    events
}

fn finished() -> Vec<RunEvent> {
    let mut events = vec![started("lgc")];
    events.extend(iterations(10));
    for r in 0..5 {
        for s in 1..=200 {
            events.push(step(Phase::Lqr, None, r, s, 4.1));
        }
        events.push(rollout_done(None, r, 4.1));
    }
    events.push(ev(
        4.2,
        RunEventKind::RunFinished(summary(RunOutcome::Completed, 10)),
    ));
    events
}

pub(super) fn mid_llm() -> UiState {
    let mut events = vec![started("crto")];
    events.push(replied(1, 1, ParseResult::Ok, "[0.20, 0.45, -0.10, 0.00]"));
    for s in 1..=1 {
        events.push(step(Phase::Llm, None, 0, s, 0.3));
    }
    events.push(replied(
        2,
        1,
        ParseResult::Clipped { count: 1 },
        "[1.40, 0.30, -0.10, 0.00]",
    ));
    events.push(step(Phase::Llm, None, 0, 2, 0.6));
    events.push(replied(
        3,
        1,
        ParseResult::Repaired,
        "Sure! The action is [0.10, 0.35, -0.05, 0.0",
    ));
    events.push(step(Phase::Llm, None, 0, 3, 0.9));
    state_of(Mode::Live, &events)
}

#[test]
fn snapshot_start_of_run() {
    let state = lgc_state(&[started("lgc")]);
    insta::assert_snapshot!(draw(&state, 100, 30).backend());
}

#[test]
fn snapshot_mid_llm_phase_with_a_repaired_reply() {
    let state = mid_llm();
    assert_eq!(state.exchanges.last().unwrap().parse, ParseResult::Repaired);
    insta::assert_snapshot!(draw(&state, 100, 30).backend());
}

#[test]
fn snapshot_mid_lqr() {
    let state = lgc_state(&mid_lqr());
    insta::assert_snapshot!(draw(&state, 100, 30).backend());
}

#[test]
fn snapshot_finished() {
    let state = lgc_state(&finished());
    insta::assert_snapshot!(draw(&state, 100, 30).backend());
}

#[test]
fn snapshot_80x24_mid_lqr() {
    let state = lgc_state(&mid_lqr());
    insta::assert_snapshot!(draw(&state, 80, 24).backend());
}

#[test]
fn snapshot_80x24_mid_llm() {
    let state = mid_llm();
    insta::assert_snapshot!(draw(&state, 80, 24).backend());
}

#[test]
fn snapshot_help() {
    let mut state = lgc_state(&mid_lqr());
    assert_eq!(state.on_key(key(KeyCode::Char('?'))), Action::None);
    insta::assert_snapshot!(draw(&state, 80, 24).backend());
}

#[test]
fn snapshot_paused_and_scrolled() {
    let mut state = lgc_state(&mid_lqr());
    assert_eq!(state.on_key(key(KeyCode::Char('p'))), Action::Pause(true));
    state.on_key(key(KeyCode::Up));
    state.on_key(key(KeyCode::Up));
    assert_eq!(state.table_selected, Some(1));
    insta::assert_snapshot!(draw(&state, 100, 30).backend());
}

/// The input of a test: `None` for the first polls, then the keys.
struct Script {
    idle_polls: usize,
    keys: Vec<KeyEvent>,
    polls: usize,
}

impl InputSource for Script {
    fn poll(&mut self, _timeout: Duration) -> std::io::Result<Option<Event>> {
        self.polls += 1;
        if self.polls <= self.idle_polls || self.keys.is_empty() {
            return Ok(None);
        }
        Ok(Some(Event::Key(self.keys.remove(0))))
    }
}

#[test]
fn thousands_of_events_cost_a_few_draws() {
    let events = finished();
    assert!(events.len() > 11_000);
    let n = events.len();
    let mut state = lgc_state(&[]);
    let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
    let mut input = Script {
        idle_polls: 0,
        keys: vec![key(KeyCode::Char('q'))],
        polls: 0,
    };
    let end = run_loop(
        &mut terminal,
        &mut state,
        &mut events.into_iter(),
        &mut input,
        None,
        Duration::from_millis(40),
        None,
    )
    .unwrap();
    assert_eq!(state.events_seen, n);
    assert!(state.finished());
    assert!(end.frames <= 3, "{} frames for {n} events", end.frames);
}

#[test]
fn q_mid_run_stops_the_run_and_leaves_once_it_has_finished() {
    let control = Control::new();
    let mut state = lgc_state(&mid_lqr());
    let (tx, mut rx) = std::sync::mpsc::channel();
    let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
    // The runner's part: once asked to stop, it finishes interrupted.
    let runner = std::thread::scope(|scope| {
        let control = &control;
        let handle = scope.spawn(move || {
            while !control.stop_requested() {
                std::thread::sleep(Duration::from_millis(5));
            }
            tx.send(ev(
                2.0,
                RunEventKind::RunFinished(summary(RunOutcome::Interrupted, 4)),
            ))
            .unwrap();
        });
        let mut input = Script {
            idle_polls: 2,
            keys: vec![key(KeyCode::Char('q'))],
            polls: 0,
        };
        let end = run_loop(
            &mut terminal,
            &mut state,
            &mut rx,
            &mut input,
            Some(control),
            Duration::from_millis(5),
            None,
        )
        .unwrap();
        handle.join().unwrap();
        end
    });
    assert!(!runner.aborted);
    assert!(control.stop_requested());
    assert_eq!(state.outcome_label(), "interrupted");
}

#[test]
fn keys_pause_stop_and_abort() {
    let mut state = lgc_state(&mid_lqr());
    assert_eq!(state.on_key(key(KeyCode::Char('p'))), Action::Pause(true));
    assert!(state.paused);
    assert_eq!(state.on_key(key(KeyCode::Char('p'))), Action::Pause(false));
    // Ctrl-C in raw mode is a key: the same as q.
    assert_eq!(state.on_key(ctrl_c()), Action::Stop);
    assert!(!state.should_exit(), "waits for the run to finish");
    assert_eq!(state.on_key(key(KeyCode::Char('q'))), Action::None);
    assert_eq!(state.on_key(ctrl_c()), Action::Abort);
    state.apply(&ev(
        2.0,
        RunEventKind::RunFinished(summary(RunOutcome::Interrupted, 4)),
    ));
    assert!(state.should_exit());
}

#[test]
fn q_after_the_end_quits_and_the_viewer_quits_at_once() {
    let mut state = lgc_state(&finished());
    assert!(!state.should_exit(), "a finished run stays on screen");
    assert_eq!(state.on_key(key(KeyCode::Char('p'))), Action::None);
    assert_eq!(state.on_key(key(KeyCode::Char('q'))), Action::None);
    assert!(state.should_exit());

    let mut viewer = state_of(Mode::View, &mid_lqr());
    assert_eq!(viewer.on_key(key(KeyCode::Char('p'))), Action::None);
    assert_eq!(viewer.on_key(key(KeyCode::Char('q'))), Action::None);
    assert!(viewer.should_exit());
}

#[test]
fn a_run_that_ends_without_a_summary_closes_the_live_ui() {
    let mut state = lgc_state(&[]);
    state.source_closed = true;
    assert!(state.should_exit());
}

#[test]
fn tab_moves_focus_and_arrows_scroll_the_focused_panel() {
    let mut state = mid_llm();
    assert_eq!(state.focus, Focus::Iterations);
    state.on_key(key(KeyCode::Tab));
    assert_eq!(state.focus, Focus::Llm);
    state.on_key(key(KeyCode::Up));
    assert_eq!(state.llm_selected, Some(1));
    state.on_key(key(KeyCode::PageUp));
    assert_eq!(state.llm_selected, Some(0));
    state.on_key(key(KeyCode::PageDown));
    assert_eq!(state.llm_selected, None, "past the end follows the latest");
    state.on_key(key(KeyCode::Tab));
    assert_eq!(state.focus, Focus::Iterations);
}

#[test]
fn memory_stays_bounded() {
    let state = lgc_state(&finished());
    let trace = state.trace.as_ref().unwrap();
    assert_eq!(
        trace.points.len(),
        200,
        "only rollout 0 of the latest batch"
    );
    assert_eq!(trace.iteration, None);

    let mut state = mid_llm();
    for i in 0..MAX_EXCHANGES + 7 {
        state.apply(&replied(i + 4, 1, ParseResult::Ok, "[0, 0, 0, 0]"));
    }
    assert_eq!(state.exchanges.len(), MAX_EXCHANGES);
    assert_eq!(state.exchanges_dropped, 10);
}

#[test]
fn tokens_add_up() {
    let state = mid_llm();
    let expected: u64 = (1..=3).map(|s| 312 + 40 * s + 12).sum();
    assert_eq!(state.tokens(), expected);
    assert_eq!(state.cached_tokens, 3 * 256);
}

fn colours(buf: &Buffer) -> Vec<Color> {
    buf.content()
        .iter()
        .flat_map(|c| [c.fg, c.bg])
        .filter(|c| *c != Color::Reset)
        .collect()
}

#[test]
fn no_color_draws_without_colours() {
    assert_eq!(
        Theme::from_no_color(Some(std::ffi::OsStr::new("1"))),
        Theme::PLAIN
    );
    assert_eq!(
        Theme::from_no_color(Some(std::ffi::OsStr::new(""))),
        Theme::COLOR
    );
    assert_eq!(Theme::from_no_color(None), Theme::COLOR);

    let area = Rect::new(0, 0, 100, 30);
    let mut state = lgc_state(&mid_lqr());
    let mut coloured = Buffer::empty(area);
    (&state).render(area, &mut coloured);
    assert!(!colours(&coloured).is_empty());

    state.theme = Theme::PLAIN;
    let mut plain = Buffer::empty(area);
    (&state).render(area, &mut plain);
    assert_eq!(colours(&plain), Vec::<Color>::new());
}

#[test]
fn events_round_trip_with_the_llm_reply() {
    let event = replied(3, 2, ParseResult::Clipped { count: 2 }, "[1, 2, 3, 4]");
    let json = serde_json::to_string(&event).unwrap();
    assert!(json.contains(r#""type":"llm_replied""#), "{json}");
    assert!(
        json.contains(r#""parse":{"clipped":{"count":2}}"#),
        "{json}"
    );
    assert_eq!(serde_json::from_str::<RunEvent>(&json).unwrap(), event);
    let repaired = serde_json::to_string(&ParseResult::Repaired).unwrap();
    assert_eq!(repaired, r#""repaired""#);
}

#[test]
fn ui_types_cross_threads() {
    fn send<T: Send>() {}
    send::<UiState>();
    send::<RunEvent>();
    send::<crate::runner::RunFailure>();
}

pub(super) fn header_line(state: &UiState) -> String {
    let terminal = draw(state, 100, 30);
    let buf = terminal.backend().buffer();
    (0..100).map(|x| buf[(x, 2)].symbol()).collect::<String>()
}

#[test]
fn the_phase_follows_the_run() {
    let mut events = vec![started("lgc")];
    assert!(header_line(&lgc_state(&events)).contains("│starting "));
    assert!(header_line(&mid_llm()).contains("│LLM phase (step 3) "));
    events.extend(iterations(4));
    let mut batch: Vec<RunEvent> = iterations(5).split_off(iterations(4).len());
    batch.pop(); // iteration 5's rollouts are recorded, not yet its metrics
    events.extend(batch);
    assert!(
        header_line(&lgc_state(&events)).contains("iteration 5 of 10 (fit and optimise)"),
        "{}",
        header_line(&lgc_state(&events))
    );
    events.push(step(Phase::Lqr, None, 0, 1, 4.0));
    assert!(header_line(&lgc_state(&events)).contains("evaluating the final controller"));
    assert!(header_line(&lgc_state(&finished())).contains("│done "));
}

#[test]
fn a_task_with_obstacles_gets_a_collision_column() {
    let plain = draw(&lgc_state(&mid_lqr()), 120, 36).backend().to_string();
    assert!(
        !plain.contains(" coll") && !plain.contains(" 0.37"),
        "{plain}"
    );
    // The same run on a task whose steps report a clearance.
    let mut events = mid_lqr();
    for e in &mut events {
        if let RunEventKind::StepTaken { clearance, .. } = &mut e.event {
            *clearance = Some(crate::types::Clearance {
                contacts: 1,
                depth: 0.002,
                distance: -0.002,
                collided: true,
            });
        }
        if let RunEventKind::IterationFinished(m) = &mut e.event {
            m.collision_rate = 0.37;
        }
    }
    for width in [120, 80] {
        let shown = draw(&lgc_state(&events), width, 36).backend().to_string();
        assert!(shown.contains(" coll"), "{width} columns:\n{shown}");
        assert!(shown.contains(" 0.37"), "{width} columns:\n{shown}");
    }
}
