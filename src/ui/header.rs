//! The header: what runs (workflow, method, task, model, seed), where it
//! is (phase, a spinner and the running LLM call's time while the run
//! waits, elapsed time, time left, tokens, outcome) and the run directory.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Widget};

use super::render::{block, elapsed, thousands};
use super::state::{Mode, RunPhase, UiState};
use crate::workflow::Method;

/// Braille spinner frames, one every 100 ms of the run.
const SPINNER: [&str; 10] = ["⠋", "⠙", "⠹", "⠸", "⠼", "⠴", "⠦", "⠧", "⠇", "⠏"];

/// When the run's parts went, for the ETA (elapsed seconds of the run).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timing {
    /// The LLM phase's length in steps (none: the method has none).
    pub llm_steps: Option<usize>,
    /// The run (or its resumption) started.
    pub started_s: Option<f64>,
    /// The latest LLM step and when it was taken.
    pub llm_last: Option<(usize, f64)>,
    /// When each LQR row finished in this session.
    pub rows_s: Vec<f64>,
}

impl UiState {
    /// Seconds since the last event while a live run goes on: during the
    /// LLM phase, the running time of the request in flight.
    pub fn waiting_s(&self) -> Option<f64> {
        match (self.mode, self.finished(), self.now, self.last_event_at) {
            (Mode::Live, false, Some(now), Some(at)) => {
                Some(now.saturating_duration_since(at).as_secs_f64())
            }
            _ => None,
        }
    }

    /// The time left, from the measured time per LLM step and per LQR
    /// row: `(seconds, complete)`, where `complete` is false while a part
    /// still to run has no measured rate yet (the ETA is then a lower
    /// bound). None before anything has been measured, and once done.
    pub fn eta_s(&self) -> Option<(f64, bool)> {
        if self.finished() {
            return None;
        }
        let t = &self.timing;
        let start = t.started_s?;
        // Rows 0..=iterations; LCCT has none (the LLM runs the whole horizon).
        let rows_total = match self.method {
            Some(Method::Lcct) | None => 0,
            Some(_) => self.iterations_planned + 1,
        };
        let rows_left = rows_total.saturating_sub(self.iterations.len().max(t.rows_s.len()));
        let mut left = 0.0;
        let mut complete = true;
        let mut known = false;
        let llm_end = match (t.llm_steps, t.llm_last) {
            (Some(steps), Some((done, at))) if done < steps && t.rows_s.is_empty() => {
                let rate = (at - start) / done.max(1) as f64;
                left += rate * (steps - done) as f64;
                known = true;
                at
            }
            (Some(steps), None) if steps > 0 => {
                complete = false;
                start
            }
            (_, Some((_, at))) => at,
            _ => start,
        };
        match (t.rows_s.first(), t.rows_s.last()) {
            (Some(_), Some(&last)) if rows_left > 0 => {
                let rate = (last - llm_end) / t.rows_s.len() as f64;
                left += rate * rows_left as f64;
                known = true;
            }
            _ if rows_left > 0 => complete = false,
            _ => {}
        }
        // The time since the last measurement already counts against it.
        let since = self.shown_elapsed_s() - self.elapsed_s;
        known.then_some(((left - since).max(0.0), complete))
    }

    /// The spinner while a live run goes on and, while it waits on an LLM
    /// request, the request's running time ("LLM call 3.5s").
    fn activity(&self) -> Option<(&'static str, Option<String>)> {
        let waiting = self.waiting_s()?;
        if self.paused || matches!(self.phase, RunPhase::Done) {
            return None;
        }
        let spin = SPINNER[(self.shown_elapsed_s() * 10.0) as usize % SPINNER.len()];
        let llm = matches!(self.phase, RunPhase::Llm { .. })
            || (matches!(self.phase, RunPhase::Starting) && self.timing.llm_steps.is_some());
        let call = (llm && waiting >= 0.5).then(|| format!("LLM call {}", elapsed(waiting)));
        Some((spin, call))
    }

    fn eta_label(&self) -> Option<String> {
        let (s, complete) = self.eta_s()?;
        Some(if complete {
            elapsed(s)
        } else {
            format!(">{}", elapsed(s))
        })
    }

    fn phase_label(&self) -> String {
        match self.phase {
            RunPhase::Starting => "starting".into(),
            RunPhase::Llm { step } => format!("LLM phase (step {step})"),
            // The runner records a batch once it is simulated, then fits.
            RunPhase::Iteration { iteration }
                if self.samples > 0 && self.rollouts_done >= self.samples =>
            {
                format!(
                    "iteration {iteration} of {} (fit and optimise)",
                    self.iterations_planned
                )
            }
            RunPhase::Iteration { iteration } => format!(
                "iteration {iteration} of {} ({}/{} rollouts)",
                self.iterations_planned, self.rollouts_done, self.samples
            ),
            RunPhase::Evaluation => "evaluating the final controller".into(),
            RunPhase::Done => "done".into(),
        }
    }

    pub(super) fn render_header(&self, area: Rect, buf: &mut Buffer) {
        let t = &self.theme;
        let field = |label: &'static str, value: String, style: Style| {
            [
                Span::styled(label, t.label()),
                Span::raw(" "),
                Span::styled(value, style),
                Span::raw("  "),
            ]
        };
        let or_dash = |s: &str| {
            if s.is_empty() {
                "-".to_owned()
            } else {
                s.to_owned()
            }
        };
        let mut first = Vec::new();
        first.extend(field("workflow", or_dash(&self.name), t.value()));
        let method = self.method.map(|m| m.as_str()).unwrap_or_default();
        first.extend(field("method", or_dash(method), t.value()));
        first.extend(field("task", or_dash(&self.task), t.value()));
        first.extend(field(
            "model",
            self.model.clone().unwrap_or_else(|| "-".into()),
            t.value(),
        ));
        if let Some(seed) = self.seed {
            first.extend(field("seed", seed.to_string(), t.value()));
        }
        let outcome_style = match self.summary.as_ref().map(|s| s.outcome.label()) {
            Some("completed") => t.good(),
            Some("interrupted") => t.warn(),
            Some(_) => t.bad(),
            None => t.value(),
        };
        let mut outcome = self.outcome_label().to_owned();
        if let Some(s) = &self.summary
            && let (Some(any), Some(last)) = (s.final_success_any, s.final_success_last)
        {
            outcome.push_str(&format!(" (final success any {any:.2} last {last:.2})"));
        }
        let mut second = Vec::new();
        let activity = self.activity();
        if let Some((spin, _)) = &activity {
            second.extend([Span::styled(*spin, t.key()), Span::raw(" ")]);
        }
        second.extend([Span::styled(self.phase_label(), t.value()), Span::raw("  ")]);
        if let Some((_, Some(call))) = activity {
            second.extend([Span::styled(call, t.key()), Span::raw("  ")]);
        }
        second.extend(field("elapsed", elapsed(self.shown_elapsed_s()), t.value()));
        if let Some(eta) = self.eta_label() {
            // "left", not "eta": the table's eta is the KL multiplier.
            second.extend(field("left", eta, t.value()));
        }
        second.extend(field("tokens", thousands(self.tokens()), t.value()));
        second.extend(field("outcome", outcome, outcome_style));
        let flag = if self.paused {
            Some(" PAUSED (p resumes) ")
        } else if self.quit_requested && !self.finished() && self.mode == Mode::Live {
            Some(" stopping after the rollouts in flight ")
        } else {
            None
        };
        let title = match self.mode {
            Mode::Live => " crto run ",
            Mode::View => " crto view ",
        };
        let mut header = block(Span::styled(title, t.title()), t.border(false));
        if let Some(flag) = flag {
            header = header.title(Line::from(Span::styled(flag, t.warn())).right_aligned());
        }
        if !self.run_dir.is_empty() {
            header = header.title_bottom(Line::from(vec![
                Span::styled(" run dir ", t.label()),
                Span::styled(format!("{} ", self.run_dir), t.value()),
            ]));
        }
        Paragraph::new(vec![Line::from(first), Line::from(second)])
            .block(header)
            .render(area, buf);
    }
}
