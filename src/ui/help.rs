//! The `?` help: the keys, and what the iteration table's columns mean.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Clear, Paragraph, Widget};

use super::render::block;
use super::state::UiState;

impl UiState {
    pub(super) fn render_help(&self, area: Rect, buf: &mut Buffer) {
        let t = &self.theme;
        let mut keys: Vec<(&str, &str)> = vec![
            (
                "q, Ctrl-C",
                "stop the run after the rollouts in flight, then quit",
            ),
            ("", "(after the end: quit; a second Ctrl-C: leave now)"),
            ("p, Space", "pause / resume the run"),
            ("Tab", "move the focus: iterations, LLM exchanges"),
            ("Up Down", "scroll the focused panel"),
            ("PgUp PgDn", "scroll a page"),
            ("Home End", "the first row / follow the latest"),
        ];
        if self.scene.available {
            keys.push(("v", "show / hide the scene panel"));
        }
        if self.scene.recorded.is_some() {
            keys.push(("[ ]", "scene: previous / next iteration"));
            keys.push(("r, l", "scene: next rollout / the LLM phase"));
        }
        keys.push(("?", "this help (any key closes it)"));
        let columns: [(&str, &str); 6] = [
            (
                "left",
                "time to the end, from the measured step and iteration times",
            ),
            (
                "cost",
                "mean rollout cost, eq. 11 (below 0 once close: its log term)",
            ),
            (
                "s.any",
                "share of rollouts solved at any step (s.last: at the end)",
            ),
            (
                "eta",
                "the Lagrange multiplier of the KL bound (large: tight)",
            ),
            (
                "KL/target",
                "the update's KL divergence / the bound it was held to",
            ),
            (
                "step",
                "the step multiplier of the KL bound (GPS's step_mult)",
            ),
        ];
        let mut lines: Vec<Line> = keys
            .iter()
            .map(|(k, what)| {
                Line::from(vec![
                    Span::styled(format!(" {k:<10} "), t.key()),
                    Span::raw(*what),
                ])
            })
            .collect();
        lines.push(Line::from(Span::styled(" Columns", t.title())));
        lines.extend(columns.iter().map(|(c, what)| {
            Line::from(vec![
                Span::styled(format!(" {c:<10} "), t.label()),
                Span::raw(*what),
            ])
        }));
        let width = area.width.min(78);
        let height = (lines.len() as u16 + 2).min(area.height);
        let popup = Rect {
            x: area.x + (area.width - width) / 2,
            y: area.y + (area.height - height) / 2,
            width,
            height,
        };
        Clear.render(popup, buf);
        Paragraph::new(lines)
            .block(block(Span::styled(" Keys ", t.title()), t.border(true)))
            .render(popup, buf);
    }
}
