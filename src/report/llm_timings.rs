//! `llm.png` / `llm.svg` of `crto plot RUN_DIR`: where a local LLM server
//! spent each call of the LLM phase, from the `timings` llama.cpp's server
//! reports (recorded in `llm.jsonl`): the prompt tokens it evaluated (those
//! its prefix cache did not hold), the time it took over them, and the time
//! per generated token. Runs whose server reports no timings have no such
//! figure.

use std::path::Path;

use serde::Deserialize;

use super::figure::{Figure, Panel, Series, color};
use super::plot::title;
use super::runs::RunData;
use crate::llm::ServerTimings;

/// The file stem of the figure.
pub const LLM_STEM: &str = "llm";

/// The part of an `llm.jsonl` line this figure reads.
#[derive(Deserialize)]
struct Line {
    step: usize,
    attempt: u32,
    #[serde(default)]
    timings: Option<ServerTimings>,
}

/// (step, attempt, timings) of each attempt that has timings, in file order;
/// lines that do not parse (cut short by a kill) are skipped.
pub fn read_timings(run_dir: &Path) -> Vec<(usize, u32, ServerTimings)> {
    let text = std::fs::read_to_string(run_dir.join("llm.jsonl")).unwrap_or_default();
    text.lines()
        .filter_map(|l| serde_json::from_str::<Line>(l).ok())
        .filter_map(|l| Some((l.step, l.attempt, l.timings?)))
        .collect()
}

/// A panel's name, unit and value.
type Quantity = (&'static str, &'static str, fn(&ServerTimings) -> f64);

/// The figure, when the run's LLM calls carry timings.
pub fn llm_figure(run: &RunData) -> Option<Figure> {
    let timings = read_timings(&run.dir);
    if timings.is_empty() {
        return None;
    }
    // A repaired step's attempts sit side by side: x = step + attempt / 10.
    let x = |step: usize, attempt: u32| step as f64 + 0.1 * f64::from(attempt);
    let quantities: [Quantity; 3] = [
        ("prompt tokens evaluated", "tokens", |t| t.prompt_n as f64),
        ("prompt evaluation", "ms", |t| t.prompt_ms),
        ("generation", "ms per token", |t| t.predicted_per_token_ms),
    ];
    let panels = quantities
        .iter()
        .map(|(name, unit, of)| Panel {
            title: format!("{name}: {} on {}", run.method, run.task),
            x_label: "LLM step".to_owned(),
            y_label: (*unit).to_owned(),
            series: vec![Series {
                color: color(0),
                line: timings.iter().map(|(s, a, t)| (x(*s, *a), of(t))).collect(),
                band: Vec::new(),
                dashed: false,
                markers: true,
            }],
            y_range: None,
        })
        .collect();
    let calls = timings.len();
    let generated: u64 = timings.iter().map(|(_, _, t)| t.predicted_n).sum();
    let total_s: f64 = timings
        .iter()
        .map(|(_, _, t)| t.prompt_ms + t.predicted_ms)
        .sum::<f64>()
        / 1e3;
    Some(Figure {
        title: title(
            run,
            &format!("the LLM server's time, {calls} calls, {generated} tokens generated, {total_s:.1} s"),
        ),
        columns: 3,
        panels,
        legend: Vec::new(),
        caption: Some("from llama.cpp's `timings` in llm.jsonl; a repaired step's attempts at step + 0.1, + 0.2".into()),
    })
}
