//! The header's live parts: the elapsed time between events (a fake
//! clock, no sleeps) and the name of what answers the LLM phase.

use super::state::{Mode, UiState};
use super::tests::{ev, header_line, started, state_of};
use super::theme::Theme;
use crate::llm::Provider;
use crate::runner::{Phase, RunEventKind};

#[test]
fn the_elapsed_time_ticks_between_events_during_a_long_llm_call() {
    // A fake clock: the loop's ticks, no sleeps.
    let t0 = std::time::Instant::now();
    let mut state = UiState::new(Mode::Live, Theme::PLAIN);
    state.tick(t0);
    state.apply(&started("crto"));
    // 36 s into the first request, no event has come since the start.
    state.tick(t0 + std::time::Duration::from_secs(36));
    assert!(
        (state.shown_elapsed_s() - 36.01).abs() < 1e-9,
        "{}",
        state.shown_elapsed_s()
    );
    let header = header_line(&state);
    assert!(header.contains("elapsed 36.0s"), "{header}");
    // The next event resets the base to its own time.
    state.apply(&ev(
        40.0,
        RunEventKind::StepTaken {
            phase: Phase::Llm,
            iteration: None,
            rollout: 0,
            step: 1,
            action: [0.0; 4],
            reward: 0.0,
            reach_dist: 0.1,
            goal_dist: 0.1,
            success: false,
            clearance: None,
        },
    ));
    assert_eq!(state.shown_elapsed_s(), 40.0);
    state.tick(t0 + std::time::Duration::from_secs(38));
    assert_eq!(state.shown_elapsed_s(), 42.0);
}

#[test]
fn the_header_names_what_answers_the_llm_phase() {
    for (provider, model, shown) in [
        (
            Provider::Openai,
            "smollm2-135m-instruct",
            "smollm2-135m-instruct",
        ),
        (Provider::Oracle, "smollm2-135m-instruct", "oracle"),
        (Provider::Scripted, "smollm2-135m-instruct", "oracle"),
        (Provider::Feedback, "smollm2-135m-instruct", "feedback"),
    ] {
        let mut event = started("crto");
        if let RunEventKind::RunStarted {
            provider: p,
            model: m,
            ..
        } = &mut event.event
        {
            *p = Some(provider);
            *m = Some(model.into());
        }
        let state = state_of(Mode::Live, &[event]);
        assert_eq!(state.model.as_deref(), Some(shown), "{provider:?}");
    }
}
