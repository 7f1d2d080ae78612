//! Draws the scene panel: the feed's latest image in half-block characters
//! (each cell shows two pixels, the upper as the foreground of `▀`, the
//! lower as its background), which any terminal with true colour shows.
//! Without colour (`NO_COLOR`) the cells get a brightness ramp instead.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::Span;
use ratatui::widgets::{Paragraph, Widget, Wrap};

use crossterm::event::KeyCode;

use super::render::block;
use super::scene::SceneFrame;
use super::state::UiState;
use crate::runner::replay::{Episode, Recorded};
use crate::sim::render::Image;

/// The narrowest screen that shows the scene panel unless `v` asks.
pub const SCENE_MIN_WIDTH: u16 = 100;

/// The scene panel: MuJoCo's picture of the rollout in progress (live) or
/// of a recorded episode (`crto view`).
#[derive(Debug, Clone, Default)]
pub struct ScenePanel {
    /// A feed draws pictures (without one there is no panel).
    pub available: bool,
    /// The user's choice (`v`); none: shown when the screen is wide enough.
    pub shown: Option<bool>,
    pub frame: Option<SceneFrame>,
    /// Why there is no picture.
    pub note: Option<String>,
    /// `crto view`: the episodes the run recorded, the one playing, and
    /// one the keys asked for (the loop passes it to the feed).
    pub recorded: Option<Recorded>,
    pub episode: Option<Episode>,
    pub requested: Option<Episode>,
}

/// The characters of the brightness ramp, dark to light.
const RAMP: &[u8] = b" .:-=+*#%@";

impl UiState {
    /// `crto view`: `]`/`[` the next/previous iteration (the LLM phase
    /// comes before iteration 0), `r` the next rollout, `l` the LLM phase.
    pub(super) fn choose_episode(&mut self, key: KeyCode) {
        let Some(recorded) = &self.scene.recorded else {
            return;
        };
        // Every episode start, in order: the LLM phase, then each row.
        let mut order: Vec<Option<usize>> = Vec::new();
        if recorded.llm_steps > 0 {
            order.push(None);
        }
        order.extend(recorded.rows.iter().map(|r| Some(r.0)));
        if order.is_empty() {
            return;
        }
        let (row, rollout) = match self.scene.episode {
            Some(Episode::Llm) => (None, 0),
            Some(Episode::Iteration { iteration, rollout }) => (Some(iteration), rollout),
            Some(Episode::Final { rollout }) => (recorded.rows.last().map(|r| r.0), rollout),
            None => (recorded.rows.last().map(|r| r.0), 0),
        };
        let at = order
            .iter()
            .position(|r| *r == row)
            .unwrap_or(order.len() - 1);
        let rollouts = |row: Option<usize>| {
            row.and_then(|k| recorded.rows.iter().find(|r| r.0 == k))
                .map_or(1, |r| r.1)
        };
        let (row, rollout) = match key {
            KeyCode::Char(']') => (order[(at + 1) % order.len()], 0),
            KeyCode::Char('[') => (order[(at + order.len() - 1) % order.len()], 0),
            KeyCode::Char('r') => (row, (rollout + 1) % rollouts(row)),
            _ if recorded.llm_steps > 0 => (None, 0),
            _ => return,
        };
        let episode = match row {
            None => Episode::Llm,
            Some(iteration) => Episode::Iteration { iteration, rollout },
        };
        self.scene.episode = Some(episode);
        self.scene.requested = Some(episode);
    }

    /// The scene panel's share of the charts' row on a screen `width`
    /// columns wide: about 30 %, near 4:3 in half-blocks.
    pub fn scene_width(width: u16) -> u16 {
        (width * 3 / 10).max(16)
    }

    /// The pixels the panel shows in `area`: its inner cells, two pixels
    /// a cell vertically.
    pub fn scene_pixels(area: Rect) -> (u32, u32) {
        let inner = block("", Style::new()).inner(area);
        (u32::from(inner.width), 2 * u32::from(inner.height))
    }

    pub(super) fn render_scene(&self, area: Rect, buf: &mut Buffer) {
        let t = &self.theme;
        let caption = self.scene.frame.as_ref().map(|f| f.caption.as_str());
        let title = match caption {
            Some(c) => format!(" Scene: {c} "),
            None => " Scene ".to_owned(),
        };
        let block = block(Span::styled(title, t.title()), t.border(false));
        let inner = block.inner(area);
        block.render(area, buf);
        match (&self.scene.frame, &self.scene.note) {
            (_, Some(note)) => Paragraph::new(Span::styled(note.clone(), t.label()))
                .wrap(Wrap { trim: true })
                .render(inner, buf),
            (Some(frame), None) => half_blocks(&frame.image, inner, buf, t.color),
            (None, None) => Paragraph::new(Span::styled("waiting for the first frame", t.label()))
                .render(inner, buf),
        }
    }
}

/// Draws `image` scaled (nearest pixel) to fill `area`.
pub fn half_blocks(image: &Image, area: Rect, buf: &mut Buffer, color: bool) {
    if image.width == 0 || image.height == 0 {
        return;
    }
    let (cols, rows) = (u32::from(area.width), 2 * u32::from(area.height));
    let at = |x: u32, y: u32| image.pixel(x * image.width / cols, y * image.height / rows);
    for cy in 0..area.height {
        for cx in 0..area.width {
            let (x, y) = (u32::from(cx), 2 * u32::from(cy));
            let (top, bottom) = (at(x, y), at(x, y + 1));
            let cell = &mut buf[(area.x + cx, area.y + cy)];
            if color {
                let rgb = |p: [u8; 3]| Color::Rgb(p[0], p[1], p[2]);
                cell.set_symbol("▀")
                    .set_style(Style::new().fg(rgb(top)).bg(rgb(bottom)));
            } else {
                let luma = |p: [u8; 3]| {
                    0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2])
                };
                let level = (luma(top) + luma(bottom)) / 2.0 / 256.0;
                let c = RAMP[((level * RAMP.len() as f64) as usize).min(RAMP.len() - 1)];
                cell.set_char(c as char);
            }
        }
    }
}
