//! The iteration table: one row per row k of `iterations.csv`, its columns
//! fitted to the width (cost, success_any and success_last, goal_dist_last
//! and goal_dist_min, eta, KL, step multiplier, time split; the last row,
//! the final controller, has no update columns).

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Rect};
use ratatui::text::Span;
use ratatui::widgets::{Cell, Paragraph, Row, Table, Widget};

use super::render::block;
use super::state::{Focus, UiState};

impl UiState {
    /// The richest set of columns that fits `width`: narrow tables round
    /// the time split, then drop the goalDist columns (goal_dist_last has a
    /// chart), then the time split and the update's columns.
    pub(super) fn table_columns(width: u16) -> Vec<Column> {
        use Column::*;
        let sets = [
            vec![
                It,
                Cost,
                Success,
                SuccessLast,
                GoalDist,
                GoalDistMin,
                Eta,
                Kl,
                Step,
                Times { digits: 2 },
            ],
            vec![
                It,
                Cost,
                Success,
                SuccessLast,
                GoalDist,
                GoalDistMin,
                Eta,
                Kl,
                Step,
                Times { digits: 1 },
            ],
            vec![
                It,
                Cost,
                Success,
                SuccessLast,
                GoalDist,
                Eta,
                Kl,
                Step,
                Times { digits: 1 },
            ],
            vec![
                It,
                Cost,
                Success,
                SuccessLast,
                Eta,
                Kl,
                Step,
                Times { digits: 1 },
            ],
            vec![It, Cost, Success, SuccessLast, Eta, Kl, Step],
            vec![It, Cost, Success, SuccessLast, Kl],
            vec![It, Cost, Success, Kl],
        ];
        let fits = |set: &Vec<Column>| Column::row_width(set) <= width;
        sets.iter()
            .find(|set| fits(set))
            .unwrap_or(&sets[sets.len() - 1])
            .clone()
    }

    pub(super) fn render_table(&self, area: Rect, buf: &mut Buffer) {
        let t = &self.theme;
        let focused = self.focus == Focus::Iterations;
        let title = format!(
            " Iterations {}/{} ",
            self.iterations.last().map_or(0, |m| m.iteration),
            self.iterations_planned
        );
        let block = block(Span::styled(title, t.title()), t.border(focused));
        let inner = block.inner(area);
        let mut columns = Self::table_columns(inner.width);
        if self.obstacles {
            // The collision rate after the successes; columns from the
            // right make room for it.
            let at = columns
                .iter()
                .position(|c| *c == Column::SuccessLast)
                .unwrap_or(2)
                + 1;
            columns.insert(at.min(columns.len()), Column::Collided);
            while Column::row_width(&columns) > inner.width && columns.len() > 4 {
                columns.pop();
            }
        }
        let visible = inner.height.saturating_sub(1) as usize;
        let len = self.iterations.len();
        // Following the latest: the last rows. A selection: a full window
        // that holds it, the selection at its bottom when it can be (Home
        // shows the first rows, not the first row alone).
        let (start, end) = match self.table_selected {
            None => (len.saturating_sub(visible), len),
            Some(i) => {
                let start = i
                    .min(len.saturating_sub(1))
                    .saturating_sub(visible.saturating_sub(1));
                (start, (start + visible).min(len))
            }
        };
        let rows = self.iterations[start..end]
            .iter()
            .enumerate()
            .map(|(k, m)| {
                let cells = columns.iter().map(|c| {
                    let cell = Cell::from(c.value(m));
                    match c {
                        Column::Success if m.success_any >= 0.9 => cell.style(t.good()),
                        Column::SuccessLast if m.success_last >= 0.9 => cell.style(t.good()),
                        Column::Collided if m.collision_rate > 0.0 => cell.style(t.bad()),
                        _ => cell,
                    }
                });
                let row = Row::new(cells);
                if self.table_selected == Some(start + k) {
                    row.style(t.selected())
                } else {
                    row
                }
            });
        let header = Row::new(columns.iter().map(|c| c.header())).style(t.label());
        Table::new(rows, columns.iter().map(|c| Constraint::Length(c.width())))
            .header(header)
            .column_spacing(1)
            .block(block)
            .render(area, buf);
        if len == 0 {
            let empty = Rect {
                y: inner.y + 1,
                height: inner.height.saturating_sub(1),
                ..inner
            };
            Paragraph::new(Span::styled("no iteration yet", t.label())).render(empty, buf);
        }
    }
}

/// A column of the iteration table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Column {
    It,
    Cost,
    Success,
    SuccessLast,
    /// The share of rollouts that touched an obstacle (tasks with obstacles).
    Collided,
    GoalDist,
    GoalDistMin,
    Eta,
    Kl,
    Step,
    Times {
        digits: usize,
    },
}

impl Column {
    fn header(self) -> &'static str {
        match self {
            Column::It => " it",
            Column::Cost => "   cost",
            Column::Success => "s.any",
            Column::SuccessLast => "s.last",
            Column::Collided => " coll",
            Column::GoalDist => "gd.last",
            Column::GoalDistMin => " gd.min",
            Column::Eta => "   eta",
            Column::Kl => "KL/target",
            Column::Step => "step",
            Column::Times { digits: 1 } => "sim/fit/opt",
            Column::Times { .. } => "sim/fit/opt s",
        }
    }

    fn width(self) -> u16 {
        match self {
            Column::It => 3,
            Column::Cost => 7,
            Column::Success => 5,
            Column::SuccessLast => 6,
            Column::Collided => 5,
            Column::GoalDist => 7,
            Column::GoalDistMin => 7,
            Column::Eta => 6,
            Column::Kl => 9,
            Column::Step => 4,
            Column::Times { digits } => 3 * digits as u16 + 8,
        }
    }

    fn value(self, m: &crate::runner::IterationMetrics) -> String {
        let fit = |v: f64, decimals: usize, width: usize| {
            let s = format!("{v:>width$.decimals$}");
            if s.len() > width {
                format!("{v:>width$.0}")
            } else {
                s
            }
        };
        match self {
            Column::It => format!("{:>3}", m.iteration),
            Column::Cost => fit(m.sample_cost, 1, 7),
            Column::Success => format!("{:>5.2}", m.success_any),
            Column::SuccessLast => format!("{:>6.2}", m.success_last),
            Column::Collided => format!("{:>5.2}", m.collision_rate),
            Column::GoalDist => format!("{:>7.4}", m.goal_dist_last),
            Column::GoalDistMin => format!("{:>7.4}", m.goal_dist_min),
            // The last row (the final controller) has no update: a dash.
            Column::Eta if m.eta.is_nan() => format!("{:>6}", "-"),
            Column::Kl if m.kl.is_nan() => format!("{:>9}", "-"),
            Column::Step if m.step_mult.is_nan() => format!("{:>4}", "-"),
            Column::Eta => format!("{:>6.1e}", m.eta),
            Column::Kl => format!("{:>9}", format!("{:.1}/{:.1}", m.kl, m.kl_target)),
            Column::Step => fit(m.step_mult, 2, 4),
            Column::Times { digits } => format!(
                "{:.d$}/{:.d$}/{:.d$}",
                m.simulate_s,
                m.fit_s,
                m.optimize_s,
                d = digits
            ),
        }
    }

    fn row_width(columns: &[Column]) -> u16 {
        columns.iter().map(|c| c.width()).sum::<u16>() + columns.len() as u16 - 1
    }

    /// The lower row's split: the table as wide as the columns that suit
    /// the screen (the medium set from 100 columns up, the full from 120).
    pub(super) fn table_width(screen: u16) -> u16 {
        use Column::*;
        let set = match screen {
            120.. => vec![
                It,
                Cost,
                Success,
                GoalDist,
                Eta,
                Kl,
                Step,
                Times { digits: 2 },
            ],
            100.. => vec![
                It,
                Cost,
                Success,
                GoalDist,
                Eta,
                Kl,
                Step,
                Times { digits: 1 },
            ],
            _ => vec![It, Cost, Success, Eta, Kl, Step, Times { digits: 1 }],
        };
        Column::row_width(&set) + 2
    }
}
