//! `crto plot RUN_DIR`: the figures of one run.
//!
//! - `steps.png` / `steps.svg` (the paper's Fig. 3): reachDist, goalDist,
//!   reward and the x action (`action[0]`) against the step. Of the LLM
//!   phase when the run has one (LCCT, CRTO: the trajectory the LLM chose),
//!   else of the last completed iteration's rollouts, drawn as their mean
//!   over the rollouts with a min–max band (the title says which).
//! - `iterations.png` / `iterations.svg` (LGC, CRTO): the mean final
//!   reachDist and goalDist and the success rate against the iteration.
//!
//! A run that did not finish is drawn with what it has, and its titles say
//! so ("partial: 2 of 10 iterations").

use std::path::{Path, PathBuf};

use super::ReportError;
use super::figure::{Figure, Panel, Series, color};
use super::runs::{RunData, Step};
use crate::runner::IterationMetrics;

/// The file stems `crto plot` writes (each as `.png` and `.svg`).
pub const STEPS_STEM: &str = "steps";
pub const ITERATIONS_STEM: &str = "iterations";

/// The default output folder inside a run directory.
pub const PLOTS_DIR: &str = "plots";

/// Draws the figures of the run in `run_dir` into `out` (default
/// `RUN_DIR/plots/`); returns the paths written, PNG then SVG per figure.
pub fn plot_run(run_dir: &Path, out: Option<&Path>) -> Result<Vec<PathBuf>, ReportError> {
    let run = RunData::load(run_dir)?;
    let out = out.map_or_else(|| run_dir.join(PLOTS_DIR), Path::to_path_buf);
    let figures = figures(&run);
    if figures.is_empty() {
        return Err(ReportError::NothingToPlot {
            dir: run_dir.to_path_buf(),
        });
    }
    let mut written = Vec::new();
    for (stem, figure) in figures {
        written.extend(figure.write(&out, stem)?);
    }
    Ok(written)
}

/// The figures a run has data for, with their file stems.
pub fn figures(run: &RunData) -> Vec<(&'static str, Figure)> {
    let mut out = Vec::new();
    if let Some(f) = steps_figure(run) {
        out.push((STEPS_STEM, f));
    }
    if let Some(f) = iterations_figure(run) {
        out.push((ITERATIONS_STEM, f));
    }
    out
}

/// "(partial: 2 of 10 iterations, killed)" for a run that did not finish.
pub fn partial_note(run: &RunData) -> Option<String> {
    if !run.is_partial() {
        return None;
    }
    let how = run.ending();
    Some(if run.iterations_planned == 0 {
        format!(
            "(partial: LLM phase stopped at step {}, {how})",
            run.llm_steps.last().map_or(0, |s| s.step)
        )
    } else {
        format!(
            "(partial: {} of {} iterations, {how})",
            run.iterations.len(),
            run.iterations_planned
        )
    })
}

fn title(run: &RunData, what: &str) -> String {
    let mut t = format!("{}\n{what}", run.label());
    if let Some(note) = partial_note(run) {
        t.push(' ');
        t.push_str(&note);
    }
    t
}

/// One quantity a panel shows: its name, its axis label, how to read it
/// and, for a rate, its fixed range.
pub struct Quantity<T> {
    pub name: &'static str,
    pub y_label: &'static str,
    pub of: fn(&T) -> f64,
    pub y_range: Option<(f64, f64)>,
}

/// The four per-step quantities (the paper's Fig. 3).
pub const STEP_QUANTITIES: [Quantity<Step>; 4] = [
    Quantity {
        name: "reachDist",
        y_label: "reachDist (m)",
        of: |s| s.reach_dist,
        y_range: None,
    },
    Quantity {
        name: "goalDist",
        y_label: "goalDist (m)",
        of: |s| s.goal_dist,
        y_range: None,
    },
    Quantity {
        name: "reward",
        y_label: "reward",
        of: |s| s.reward,
        y_range: None,
    },
    Quantity {
        name: "x action",
        y_label: "action[0] (x)",
        of: |s| s.action[0],
        y_range: None,
    },
];

/// The three per-iteration quantities.
pub const ITERATION_QUANTITIES: [Quantity<IterationMetrics>; 3] = [
    Quantity {
        name: "mean final reachDist",
        y_label: "reachDist (m)",
        of: |m| m.mean_final_reach_dist,
        y_range: None,
    },
    Quantity {
        name: "mean final goalDist",
        y_label: "goalDist (m)",
        of: |m| m.mean_final_goal_dist,
        y_range: None,
    },
    Quantity {
        name: "success rate",
        y_label: "success rate",
        of: |m| m.success_rate,
        y_range: Some((0.0, 1.0)),
    },
];

/// The steps the per-step figure draws.
enum StepSource<'a> {
    /// The LLM phase: one rollout, drawn as it went.
    Llm(&'a [Step]),
    /// An iteration's rollouts: their mean by step, with a min–max band.
    Rollouts(&'a [Step]),
}

impl StepSource<'_> {
    fn series(&self, f: fn(&Step) -> f64) -> Series {
        let (line, band) = match self {
            StepSource::Llm(steps) => (
                steps.iter().map(|s| (s.step as f64, f(s))).collect(),
                Vec::new(),
            ),
            StepSource::Rollouts(steps) => {
                let per_step = per_step_spread(steps, f);
                (
                    per_step.iter().map(|&(x, m, _, _)| (x, m)).collect(),
                    per_step.iter().map(|&(x, _, lo, hi)| (x, lo, hi)).collect(),
                )
            }
        };
        Series {
            color: color(0),
            line,
            band,
            dashed: false,
            markers: false,
        }
    }
}

/// Per step: the LLM phase, else the last iteration's rollouts.
pub fn steps_figure(run: &RunData) -> Option<Figure> {
    let (what, source) = if !run.llm_steps.is_empty() {
        (
            format!("LLM phase, per step ({} steps)", run.llm_steps.len()),
            StepSource::Llm(&run.llm_steps),
        )
    } else {
        let it = run.last_iteration.as_ref()?;
        if it.steps.is_empty() {
            return None;
        }
        let mut rollouts: Vec<usize> = it.steps.iter().map(|s| s.rollout).collect();
        rollouts.sort_unstable();
        rollouts.dedup();
        let state = if it.complete {
            "last completed iteration"
        } else {
            "stopped while its rollouts ran"
        };
        (
            format!(
                "iteration {} ({state}), per step: mean of {} rollouts, band min–max",
                it.iteration,
                rollouts.len()
            ),
            StepSource::Rollouts(&it.steps),
        )
    };
    let panels = STEP_QUANTITIES
        .iter()
        .map(|q| Panel {
            title: format!("{}: {} on {}", q.name, run.method, run.task),
            x_label: "step".to_owned(),
            y_label: q.y_label.to_owned(),
            series: vec![source.series(q.of)],
            y_range: q.y_range,
        })
        .collect();
    Some(Figure {
        title: title(run, &what),
        columns: 2,
        panels,
        legend: Vec::new(),
        caption: None,
    })
}

/// (step, mean, min, max) of a quantity over the rollouts, by step.
fn per_step_spread(steps: &[Step], f: fn(&Step) -> f64) -> Vec<(f64, f64, f64, f64)> {
    let mut by_step: std::collections::BTreeMap<usize, Vec<f64>> = Default::default();
    for s in steps {
        by_step.entry(s.step).or_default().push(f(s));
    }
    by_step
        .into_iter()
        .map(|(step, v)| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (step as f64, mean, lo, hi)
        })
        .collect()
}

/// Per iteration (LGC, CRTO): mean final reachDist, goalDist, success rate.
pub fn iterations_figure(run: &RunData) -> Option<Figure> {
    if run.iterations.is_empty() {
        return None;
    }
    let panels = ITERATION_QUANTITIES
        .iter()
        .map(|q| Panel {
            title: format!("{}: {} on {}", q.name, run.method, run.task),
            x_label: "iteration".to_owned(),
            y_label: q.y_label.to_owned(),
            series: vec![Series {
                color: color(0),
                line: run
                    .iterations
                    .iter()
                    .map(|m| (m.iteration as f64, (q.of)(m)))
                    .collect(),
                band: Vec::new(),
                dashed: false,
                markers: true,
            }],
            y_range: q.y_range,
        })
        .collect();
    Some(Figure {
        title: title(
            run,
            &format!("per iteration ({} iterations)", run.iterations.len()),
        ),
        columns: 3,
        panels,
        legend: Vec::new(),
        caption: None,
    })
}
