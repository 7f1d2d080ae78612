//! Draws a [`UiState`]: a pure function of the state (`impl Widget for
//! &UiState`), so a frame costs the same whatever the event rate, and tests
//! draw it into a `TestBackend`.
//!
//! Layout, top to bottom: the header (4 rows), the charts (per-step distances
//! of the rollout in progress, mean goalDist and success rate per iteration),
//! the iteration table beside the LLM exchanges, the footer (1 row). It stays
//! readable down to 80x24.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Style;
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType, Paragraph, Widget};

use super::state::{Focus, LlmExchange, Mode, UiState};
use super::table::Column;
use crate::runner::{ParseResult, Phase};

/// The screen's rows: the header, the charts' row, the lower row (table
/// and LLM exchanges), the footer.
fn rows(area: Rect) -> [Rect; 4] {
    let [header, body, footer] = Layout::vertical([
        Constraint::Length(4),
        Constraint::Min(8),
        Constraint::Length(1),
    ])
    .areas(area);
    let [charts, lower] =
        Layout::vertical([Constraint::Percentage(45), Constraint::Percentage(55)]).areas(body);
    [header, charts, lower, footer]
}

impl Widget for &UiState {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let [header, charts, lower, footer] = rows(area);
        let (charts, scene) = self.split_scene(charts, area.width);
        let [steps, goal, success] = Layout::horizontal([
            Constraint::Percentage(40),
            Constraint::Percentage(30),
            Constraint::Percentage(30),
        ])
        .areas(charts);
        // In the LLM phase (no iteration yet) the LLM exchanges get the room.
        let table_width = if self.iterations.is_empty() && !self.exchanges.is_empty() {
            area.width * 2 / 5
        } else {
            Column::table_width(area.width).min(area.width * 2 / 3)
        };
        let [table, llm] =
            Layout::horizontal([Constraint::Length(table_width), Constraint::Min(20)]).areas(lower);
        self.render_header(header, buf);
        self.render_steps(steps, buf);
        self.render_goal_chart(goal, buf);
        self.render_success_chart(success, buf);
        self.render_table(table, buf);
        self.render_llm(llm, buf);
        self.render_footer(footer, buf);
        if let Some(scene) = scene {
            self.render_scene(scene, buf);
        }
        if self.show_help {
            self.render_help(area, buf);
        }
    }
}

pub(super) fn block<'a>(title: impl Into<Line<'a>>, border: Style) -> Block<'a> {
    Block::bordered().title(title).border_style(border)
}

pub(super) fn elapsed(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.1}s")
    } else {
        let m = (s / 60.0).floor();
        format!("{}m{:04.1}s", m as u64, s - m * 60.0)
    }
}

/// 12345 → "12,345".
pub(super) fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A compact axis label: 0.0123 → "0.012", 1.5 → "1.5".
fn tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 10.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

/// The top of a y-axis that holds `max`, with some headroom.
fn y_top(max: f64) -> f64 {
    if max.is_finite() && max > 0.0 {
        max * 1.1
    } else {
        1.0
    }
}

/// Splits `text` into lines of at most `width` characters at spaces (a
/// longer word is cut), keeping its own line breaks.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let width = width.max(1);
    let mut lines = Vec::new();
    for para in text.lines() {
        let mut line = String::new();
        let mut len = 0;
        for word in para.split(' ') {
            let mut word: Vec<char> = word.chars().collect();
            if len > 0 && len + 1 + word.len() <= width {
                line.push(' ');
                line.extend(&word);
                len += 1 + word.len();
                continue;
            }
            if len > 0 {
                lines.push(std::mem::take(&mut line));
            }
            while word.len() > width {
                lines.push(word.drain(..width).collect());
            }
            len = word.len();
            line = word.into_iter().collect();
        }
        lines.push(line);
    }
    if lines.is_empty() {
        lines.push(String::new());
    }
    lines
}

impl UiState {
    /// The charts' row without and with the scene panel (on its right) on
    /// a screen `width` columns wide.
    pub fn split_scene(&self, charts: Rect, width: u16) -> (Rect, Option<Rect>) {
        if !self.scene_visible(width) {
            return (charts, None);
        }
        let [main, scene] = Layout::horizontal([
            Constraint::Min(0),
            Constraint::Length(Self::scene_width(width)),
        ])
        .areas(charts);
        (main, Some(scene))
    }

    /// The scene panel's area on a screen of `area` (the frame loop asks,
    /// to tell the feed its size).
    pub fn scene_area(&self, area: Rect) -> Option<Rect> {
        let [_, charts, _, _] = rows(area);
        self.split_scene(charts, area.width).1
    }

    fn render_steps(&self, area: Rect, buf: &mut Buffer) {
        let t = &self.theme;
        let title = match &self.trace {
            None => " Steps ".to_owned(),
            Some(trace) => match (trace.phase, trace.iteration) {
                (Phase::Llm, _) => " Steps: LLM ".to_owned(),
                (Phase::Lqr, Some(i)) => format!(" Steps: iter {i}, rollout 1 "),
                (Phase::Lqr, None) => " Steps: evaluation ".to_owned(),
            },
        };
        let block = block(Span::styled(title, t.title()), t.border(false));
        let points = self.trace.as_ref().map_or(&[][..], |tr| &tr.points[..]);
        if points.is_empty() {
            Paragraph::new(Span::styled("waiting for the first step", t.label()))
                .block(block)
                .render(area, buf);
            return;
        }
        let reach: Vec<(f64, f64)> = points.iter().map(|&(s, r, _)| (s, r)).collect();
        let goal: Vec<(f64, f64)> = points.iter().map(|&(s, _, g)| (s, g)).collect();
        let max = points
            .iter()
            .flat_map(|&(_, r, g)| [r, g])
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let top = y_top(max);
        let last_step = points.last().map_or(1.0, |p| p.0);
        let horizon = (self.horizon as f64).max(last_step).max(1.0);
        let datasets = vec![
            Dataset::default()
                .name("reachDist")
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(t.reach())
                .data(&reach),
            Dataset::default()
                .name("goalDist")
                .marker(if t.color {
                    Marker::Braille
                } else {
                    Marker::Dot
                })
                .graph_type(GraphType::Line)
                .style(t.goal())
                .data(&goal),
        ];
        Chart::new(datasets)
            .block(block)
            .x_axis(
                Axis::default()
                    .bounds([0.0, horizon])
                    .labels(["0".to_owned(), format!("{horizon:.0}")]),
            )
            .y_axis(
                Axis::default()
                    .bounds([0.0, top])
                    .labels(["0".to_owned(), tick(top)]),
            )
            .legend_position(Some(ratatui::widgets::LegendPosition::TopRight))
            .hidden_legend_constraints((Constraint::Min(0), Constraint::Min(0)))
            .render(area, buf);
    }

    fn iteration_chart(&self, area: Rect, buf: &mut Buffer, chart: IterationChart) {
        let IterationChart {
            title,
            value,
            decimals,
            fixed_top,
            style,
        } = chart;
        let t = &self.theme;
        let block = block(Span::styled(title, t.title()), t.border(false));
        if self.iterations.is_empty() {
            Paragraph::new(Span::styled("no iteration yet", t.label()))
                .block(block)
                .render(area, buf);
            return;
        }
        let data: Vec<(f64, f64)> = self
            .iterations
            .iter()
            .map(|m| (m.iteration as f64, value(m)))
            .collect();
        let top = fixed_top.unwrap_or_else(|| {
            y_top(
                data.iter()
                    .map(|p| p.1)
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max),
            )
        });
        let last = data.last().map_or(1.0, |p| p.0);
        let right = (self.iterations_planned as f64).max(last).max(2.0);
        let latest = data.last().map_or(0.0, |p| p.1);
        let marker = if t.color {
            Marker::Braille
        } else {
            Marker::Dot
        };
        Chart::new(vec![
            Dataset::default()
                .marker(marker)
                .graph_type(GraphType::Line)
                .style(style)
                .data(&data),
        ])
        .block(
            block.title_bottom(Line::from(format!(" last {latest:.decimals$} ")).right_aligned()),
        )
        .x_axis(
            Axis::default()
                .bounds([1.0, right])
                .labels(["1".to_owned(), format!("{right:.0}")]),
        )
        .y_axis(
            Axis::default()
                .bounds([0.0, top])
                .labels(["0".to_owned(), tick(top)]),
        )
        .render(area, buf);
    }

    fn render_goal_chart(&self, area: Rect, buf: &mut Buffer) {
        self.iteration_chart(
            area,
            buf,
            IterationChart {
                title: " goal_dist_last ",
                value: |m| m.goal_dist_last,
                decimals: 4,
                fixed_top: None,
                style: self.theme.goal(),
            },
        );
    }

    fn render_success_chart(&self, area: Rect, buf: &mut Buffer) {
        self.iteration_chart(
            area,
            buf,
            IterationChart {
                title: " success_any ",
                value: |m| m.success_any,
                decimals: 2,
                fixed_top: Some(1.0),
                style: self.theme.success(),
            },
        );
    }

    /// An exchange's lines: its head, the message sent, the reply. Past
    /// `max` lines the message is cut (marked `…`) so the reply shows.
    fn exchange_lines(
        &self,
        index: usize,
        x: &LlmExchange,
        width: usize,
        max: usize,
    ) -> Vec<Line<'static>> {
        let t = &self.theme;
        let parse = x.parse.label();
        let style = match x.parse {
            ParseResult::Ok => t.good(),
            ParseResult::Fallback => t.bad(),
            ParseResult::Repaired | ParseResult::Rejected | ParseResult::Clipped { .. } => t.warn(),
        };
        let head_style = if self.llm_selected == Some(index) {
            t.selected()
        } else {
            t.title()
        };
        let head = vec![
            Span::styled(format!("step {} try {}", x.step, x.attempt), head_style),
            Span::raw(" "),
            Span::styled(parse, style),
        ];
        let stats = format!(
            " {:.2}s {}+{} tok ({} cached)",
            x.latency_s, x.prompt_tokens, x.completion_tokens, x.cached_tokens
        );
        let head_width: usize = head.iter().map(|s| s.width()).sum();
        // The stats go on their own line when the panel is narrow.
        let mut lines = if head_width + stats.chars().count() <= width {
            let mut head = head;
            head.push(Span::styled(stats, t.label()));
            vec![Line::from(head)]
        } else {
            vec![
                Line::from(head),
                Line::from(Span::styled(
                    format!("     {}", stats.trim_start()),
                    t.label(),
                )),
            ]
        };
        let body = width.saturating_sub(6).max(1);
        // The message sent, then the reply it got.
        let block_of = |label: &'static str, text: &str, style: Style| -> Vec<Line<'static>> {
            wrap(text, body)
                .into_iter()
                .enumerate()
                .map(|(k, chunk)| {
                    let prefix = if k == 0 { label } else { "      " };
                    Line::from(vec![
                        Span::styled(prefix, t.label()),
                        Span::styled(chunk, style),
                    ])
                })
                .collect()
        };
        let mut sent = block_of("sent  ", &x.sent, Style::new());
        let reply = block_of("reply ", &x.reply, t.value());
        let room = max.saturating_sub(lines.len() + reply.len()).max(2);
        if sent.len() > room {
            sent.truncate(room - 1);
            sent.push(Line::from(Span::styled("      …", t.label())));
        }
        lines.extend(sent);
        lines.extend(reply);
        lines
    }

    fn render_llm(&self, area: Rect, buf: &mut Buffer) {
        let t = &self.theme;
        let focused = self.focus == Focus::Llm;
        let title = if self.exchanges.is_empty() {
            " LLM exchanges ".to_owned()
        } else {
            format!(
                " LLM exchanges {}/{} ",
                self.llm_selected.map_or(self.exchanges.len(), |i| i + 1) + self.exchanges_dropped,
                self.exchanges.len() + self.exchanges_dropped
            )
        };
        let block = block(Span::styled(title, t.title()), t.border(focused));
        let inner = block.inner(area);
        if self.exchanges.is_empty() {
            let text = if self.method.is_some_and(|m| !m.uses_llm()) {
                "no LLM phase in this run"
            } else {
                "no LLM exchange yet"
            };
            Paragraph::new(Span::styled(text, t.label()))
                .block(block)
                .render(area, buf);
            return;
        }
        // The selected exchange (else the latest) sits at the bottom, the
        // ones before it above; a long one shows its top.
        let height = inner.height as usize;
        let width = inner.width as usize;
        let selected = self
            .llm_selected
            .unwrap_or(self.exchanges.len() - 1)
            .min(self.exchanges.len() - 1);
        let mut lines: Vec<Line> =
            self.exchange_lines(selected, &self.exchanges[selected], width, height);
        lines.truncate(height);
        for i in (0..selected).rev() {
            if lines.len() >= height {
                break;
            }
            let mut earlier = self.exchange_lines(i, &self.exchanges[i], width, usize::MAX);
            let room = height - lines.len();
            if earlier.len() > room {
                earlier.drain(..earlier.len() - room);
            }
            earlier.extend(lines);
            lines = earlier;
        }
        Paragraph::new(lines).block(block).render(area, buf);
    }

    fn render_footer(&self, area: Rect, buf: &mut Buffer) {
        let t = &self.theme;
        let quit = match self.mode {
            Mode::View => "close",
            Mode::Live if self.finished() => "quit",
            Mode::Live => "stop",
        };
        let mut spans = vec![Span::styled(" q", t.key()), Span::raw(format!(" {quit}  "))];
        if self.mode == Mode::Live && !self.finished() {
            spans.push(Span::styled("p", t.key()));
            spans.push(Span::raw(if self.paused {
                " resume  "
            } else {
                " pause  "
            }));
        }
        if self.scene.available {
            spans.push(Span::styled("v", t.key()));
            spans.push(Span::raw(" scene  "));
        }
        for (key, what) in [
            ("Tab", " focus  "),
            ("↑↓ PgUp PgDn", " scroll  "),
            ("?", " help"),
        ] {
            spans.push(Span::styled(key, t.key()));
            spans.push(Span::raw(what));
        }
        let used: usize = spans.iter().map(|s| s.width()).sum();
        let events = format!("{} events ", thousands(self.events_seen as u64));
        let pad = (area.width as usize).saturating_sub(used + events.len());
        if pad > 0 {
            spans.push(Span::raw(" ".repeat(pad)));
            spans.push(Span::styled(events, t.label()));
        }
        Line::from(spans).render(area, buf);
    }
}

/// One per-iteration chart: which metric, its digits, its y-axis top (else
/// fitted to the data).
struct IterationChart {
    title: &'static str,
    value: fn(&crate::runner::IterationMetrics) -> f64,
    decimals: usize,
    fixed_top: Option<f64>,
    style: Style,
}
