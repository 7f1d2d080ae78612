//! The scene panel (half-blocks of a given image, no renderer needed), the
//! header's spinner and running LLM call time on a fake clock, the ETA, and
//! the viewer's episode keys.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crossterm::event::KeyCode;
use ratatui::style::Color;

use super::scene::SceneFrame;
use super::state::{Mode, UiState};
use super::tests::{draw, ev, key, mid_llm, mid_lqr, started, state_of, step};
use super::theme::Theme;
use crate::runner::replay::{Episode, Recorded};
use crate::runner::{Phase, RunEventKind};
use crate::sim::render::Image;

/// A test card: a red-to-blue gradient left to right, with a white bar
/// across the upper third.
fn card(width: u32, height: u32) -> Image {
    let mut rgb = Vec::new();
    for y in 0..height {
        for x in 0..width {
            if y < height / 3 && y >= height / 3 - 2 {
                rgb.extend([255, 255, 255]);
            } else {
                let r = (255 * (width - 1 - x) / (width - 1)) as u8;
                rgb.extend([r, 40, 255 - r]);
            }
        }
    }
    Image { width, height, rgb }
}

fn with_scene(mut state: UiState, image: Image) -> UiState {
    state.scene.available = true;
    state.scene.frame = Some(SceneFrame {
        image: Arc::new(image),
        caption: "step 120".into(),
    });
    state
}

#[test]
fn snapshot_scene_panel_120x36() {
    let state = with_scene(state_of(Mode::Live, &mid_lqr()), card(34, 24));
    let area = ratatui::layout::Rect::new(0, 0, 120, 36);
    let panel = state.scene_area(area).expect("shown from 100 columns");
    let terminal = draw(&state, 120, 36);
    let buf = terminal.backend().buffer();
    // Each cell shows two pixels: the upper as ▀'s foreground, the lower
    // as its background, the picture filling the panel's inside.
    let (w, h) = UiState::scene_pixels(panel);
    assert_eq!((w, h), (34, 24), "the feed is asked for the panel's pixels");
    let image = card(w, h);
    for cy in 0..(h / 2) as u16 {
        for cx in 0..w as u16 {
            let cell = &buf[(panel.x + 1 + cx, panel.y + 1 + cy)];
            let px = |y: u32| {
                let p = image.pixel(u32::from(cx), y);
                Color::Rgb(p[0], p[1], p[2])
            };
            assert_eq!(cell.symbol(), "▀");
            assert_eq!(cell.fg, px(2 * u32::from(cy)), "({cx}, {cy})");
            assert_eq!(cell.bg, px(2 * u32::from(cy) + 1), "({cx}, {cy})");
        }
    }
    insta::assert_snapshot!(terminal.backend());
}

#[test]
fn snapshot_scene_panel_80x24_hidden_until_v() {
    let mut state = with_scene(state_of(Mode::Live, &mid_lqr()), card(20, 10));
    state.screen_width = 80;
    assert!(!state.scene_visible(80), "hidden below 100 columns");
    insta::assert_snapshot!("scene_80x24_hidden", draw(&state, 80, 24).backend());
    state.on_key(key(KeyCode::Char('v')));
    assert!(state.scene_visible(80), "v shows it");
    insta::assert_snapshot!("scene_80x24_shown", draw(&state, 80, 24).backend());
    state.on_key(key(KeyCode::Char('v')));
    assert!(!state.scene_visible(80));
    // Without a feed there is no panel, and v does nothing.
    let mut plain = state_of(Mode::Live, &mid_lqr());
    plain.on_key(key(KeyCode::Char('v')));
    assert!(!plain.scene_visible(120));
}

#[test]
fn without_colour_the_panel_is_a_brightness_ramp() {
    let mut state = with_scene(state_of(Mode::Live, &mid_lqr()), card(34, 24));
    state.theme = Theme::PLAIN;
    let terminal = draw(&state, 120, 36);
    let panel = state
        .scene_area(ratatui::layout::Rect::new(0, 0, 120, 36))
        .unwrap();
    let buf = terminal.backend().buffer();
    // The white bar is the brightest row: '@' (rows 6 and 7 of pixels).
    let bar = &buf[(panel.x + 10, panel.y + 1 + 3)];
    assert_eq!(bar.symbol(), "@");
    assert_eq!(buf[(panel.x + 10, panel.y + 1 + 8)].fg, Color::Reset);
}

fn header(state: &UiState) -> String {
    let terminal = draw(state, 120, 36);
    let buf = terminal.backend().buffer();
    (0..120).map(|x| buf[(x, 2)].symbol().to_owned()).collect()
}

#[test]
fn the_header_shows_a_spinner_and_the_running_llm_calls_time() {
    let t0 = Instant::now();
    let mut state = UiState::new(Mode::Live, Theme::PLAIN);
    state.tick(t0);
    state.apply(&started("crto"));
    // 0.2 s in: too soon to call it a wait.
    state.tick(t0 + Duration::from_millis(200));
    let early = header(&state);
    assert!(!early.contains("LLM call"), "{early}");
    // 12.5 s in, still no reply: the call's running time, and it moves.
    state.tick(t0 + Duration::from_millis(12_500));
    let a = header(&state);
    assert!(a.contains("LLM call 12.5s"), "{a}");
    assert!(a.contains("elapsed 12.5s"), "{a}");
    state.tick(t0 + Duration::from_millis(12_600));
    let b = header(&state);
    assert!(b.contains("LLM call 12.6s"), "{b}");
    assert_ne!(a.chars().nth(1), b.chars().nth(1), "the spinner turns");
    // The reply and its step restart the clock of the next call.
    state.apply(&step(Phase::Llm, None, 0, 1, 12.6));
    state.tick(t0 + Duration::from_millis(13_600));
    let c = header(&state);
    assert!(c.contains("LLM call 1.0s"), "{c}");
    // A finished run shows neither.
    let done = state_of(Mode::View, &[started("crto")]);
    assert!(!header(&done).contains("LLM call"));
}

#[test]
fn the_eta_comes_from_measured_step_and_iteration_times() {
    // The LLM phase: 20 steps at 2 s each, nothing known of the LGC yet:
    // a lower bound.
    let mut state = UiState::new(Mode::Live, Theme::PLAIN);
    state.apply(&ev(0.0, started("crto").event));
    for s in 1..=5 {
        state.apply(&step(Phase::Llm, None, 0, s, 2.0 * s as f64));
    }
    let (left, complete) = state.eta_s().unwrap();
    assert!((left - 30.0).abs() < 1e-9, "{left}");
    assert!(!complete, "the LGC's time is unknown yet");
    // LGC alone: the mean row time so far, times the rows left of 11.
    let state = state_of(Mode::Live, &mid_lqr());
    let rows = state.timing.rows_s.len();
    let (left, complete) = state.eta_s().unwrap();
    let start = state.timing.started_s.unwrap();
    let rate = (state.timing.rows_s[rows - 1] - start) / rows as f64;
    assert!(complete);
    assert!((left - rate * (11 - rows) as f64).abs() < 1e-9, "{left}");
    // Nothing is left once the run has finished.
    let mut done = state;
    done.summary = Some(super::tests::finished_summary());
    assert_eq!(done.eta_s(), None);
    // The LLM panel's state: mid-phase, a lower bound.
    assert!(!mid_llm().eta_s().unwrap().1);
    // LCCT has no LQR rows: its LLM phase's time is the whole of it.
    let mut lcct = UiState::new(Mode::Live, Theme::PLAIN);
    lcct.apply(&ev(0.0, started("lcct").event));
    lcct.timing.llm_steps = Some(10);
    for s in 1..=4 {
        lcct.apply(&step(Phase::Llm, None, 0, s, 1.5 * s as f64));
    }
    let (left, complete) = lcct.eta_s().unwrap();
    assert!(complete, "nothing after the LLM phase");
    assert!((left - 9.0).abs() < 1e-9, "{left}");
}

#[test]
fn the_viewer_keys_walk_the_recorded_episodes() {
    let mut state = UiState::new(Mode::View, Theme::PLAIN);
    state.scene.available = true;
    state.scene.recorded = Some(Recorded {
        rows: vec![(0, 5), (1, 5), (2, 5)],
        llm_steps: 20,
    });
    let mut press = |c: char| {
        state.on_key(key(KeyCode::Char(c)));
        state.scene.requested.take()
    };
    // From the final controller's rollout: next wraps to the LLM phase.
    assert_eq!(press(']'), Some(Episode::Llm));
    assert_eq!(
        press(']'),
        Some(Episode::Iteration {
            iteration: 0,
            rollout: 0
        })
    );
    assert_eq!(
        press('r'),
        Some(Episode::Iteration {
            iteration: 0,
            rollout: 1
        })
    );
    assert_eq!(press('['), Some(Episode::Llm));
    assert_eq!(
        press('['),
        Some(Episode::Iteration {
            iteration: 2,
            rollout: 0
        })
    );
    assert_eq!(press('l'), Some(Episode::Llm));
}

#[test]
fn the_final_controllers_row_shows_dashes_where_it_has_no_update() {
    let mut events = vec![started("lgc")];
    let mut last = super::tests::metrics(3);
    (last.eta, last.kl, last.kl_target, last.step_mult) = (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
    events.push(ev(1.0, RunEventKind::IterationFinished(last)));
    let state = state_of(Mode::Live, &events);
    let terminal = draw(&state, 120, 36);
    let buf = terminal.backend().buffer();
    let screen: String = (0..36)
        .flat_map(|y| (0..120).map(move |x| (x, y)))
        .map(|p| buf[p].symbol().to_owned())
        .collect();
    assert!(!screen.contains("NaN"), "no NaN in the table:\n{screen}");
}
