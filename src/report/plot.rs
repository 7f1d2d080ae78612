//! `crto plot RUN_DIR`: the figures of one run.
//!
//! - `steps.png` / `steps.svg` (the paper's Fig. 3): reachDist, goalDist,
//!   reward and the x action (`action[0]`) against the step. Of the LLM
//!   phase when the run has one (LCCT, CRTO: the trajectory the LLM chose),
//!   else of the last completed iteration's rollouts, drawn as their mean
//!   over the rollouts with a min–max band (the title says which).
//! - `iterations.png` / `iterations.svg` (LGC, CRTO): `reach_dist_last`,
//!   `goal_dist_last` and `success_any` against the row k (LGC updates;
//!   row 0 is before any update, the last row the final controller).
//!
//! - `llm.png` / `llm.svg` (a run whose LLM server reports llama.cpp's
//!   `timings`): per LLM call, the prompt tokens evaluated, the prompt's
//!   time and the time per generated token (`super::llm_timings`).
//!
//! A run that did not finish is drawn with what it has, and its titles say
//! so ("partial: 2 of 11 rows").
//!
//! `crto plot RUN_DIR RUN_DIR...` (or a folder holding several runs) draws
//! the same two figures with one line per run in every panel, each run in
//! its own colour with a legend entry (see [`run_labels`] for the labels):
//! several LLMs' LCCT runs on a task in one figure, as the paper's Fig. 3
//! compares them. Runs of different lengths end where they end.

use std::path::{Path, PathBuf};

use super::ReportError;
use super::figure::{Figure, Panel, Series, color};
pub use super::overlay::{
    overlay_figures, overlay_iterations_figure, overlay_steps_figure, run_labels, short_model,
};
use super::runs::{RunData, Step, find_run_dirs, is_run_dir, load_runs};
use crate::runner::IterationMetrics;

/// The file stems `crto plot` writes (each as `.png` and `.svg`).
pub const STEPS_STEM: &str = "steps";
pub const ITERATIONS_STEM: &str = "iterations";

/// The default output folder: inside the run directory for one run, in
/// the current directory for several.
pub const PLOTS_DIR: &str = "plots";

/// `crto plot PATH...`: one run directory alone is drawn by [`plot_run`]
/// (its own figures, by default into `RUN_DIR/plots/`); anything else
/// (several paths, or a folder holding runs) by [`plot_runs`] (one line per
/// run, by default into `plots/` in the current directory). `labels` are
/// the `--label` keys, used only for several runs.
pub fn plot(
    paths: &[PathBuf],
    out: Option<&Path>,
    labels: &[String],
    warn: &mut dyn FnMut(&str),
) -> Result<Vec<PathBuf>, ReportError> {
    // A single path that is no run and holds none is reported by the
    // loader of one run ("not a crto run directory (no workflow.toml)").
    if let [one] = paths
        && (is_run_dir(one) || find_run_dirs(one).is_empty())
    {
        return plot_run(one, out);
    }
    let out = out.map_or_else(|| PathBuf::from(PLOTS_DIR), Path::to_path_buf);
    plot_runs(paths, &out, labels, warn)
}

/// Draws the runs under `paths` into `out`, one line per run: the per-step
/// figure, and the per-iteration one when a run has iterations. Paths that
/// are missing or hold no run with a step or an iteration are reported
/// through `warn` and skipped; with no such run at all it fails.
pub fn plot_runs(
    paths: &[PathBuf],
    out: &Path,
    labels: &[String],
    warn: &mut dyn FnMut(&str),
) -> Result<Vec<PathBuf>, ReportError> {
    let runs = load_runs(
        paths,
        &|run| {
            (step_source(run).is_none() && run.iterations.is_empty())
                .then(|| "has no step and no completed iteration yet".to_owned())
        },
        warn,
    );
    if runs.is_empty() {
        return Err(ReportError::NothingToPlotIn {
            paths: super::joined(paths),
        });
    }
    for key in labels {
        if runs.iter().all(|r| r.key(key).is_none()) {
            return Err(ReportError::UnknownKey {
                flag: "--label",
                key: key.clone(),
            });
        }
    }
    let names = run_labels(&runs, labels);
    let mut written = Vec::new();
    for (stem, figure) in overlay_figures(&runs, &names) {
        written.extend(figure.write(out, stem)?);
    }
    Ok(written)
}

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
    if let Some(f) = super::llm_timings::llm_figure(run) {
        out.push((super::llm_timings::LLM_STEM, f));
    }
    out
}

/// "(partial: 2 of 11 rows, killed)" for a run that did not finish (rows
/// 0..=`lqr.iterations`).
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
            "(partial: {} of {} rows, {how})",
            run.iterations.len(),
            run.iterations_planned + 1
        )
    })
}

pub(super) fn title(run: &RunData, what: &str) -> String {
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
        name: "reach_dist_last",
        y_label: "reachDist, last step (m)",
        of: |m| m.reach_dist_last,
        y_range: None,
    },
    Quantity {
        name: "goal_dist_last",
        y_label: "goalDist, last step (m)",
        of: |m| m.goal_dist_last,
        y_range: None,
    },
    Quantity {
        name: "success_any",
        y_label: "success, any step (share)",
        of: |m| m.success_any,
        y_range: Some((0.0, 1.0)),
    },
];

/// The steps the per-step figure draws.
pub(super) enum StepSource<'a> {
    /// The LLM phase: one rollout, drawn as it went.
    Llm(&'a [Step]),
    /// An iteration's rollouts: their mean by step, with a min–max band.
    Rollouts(&'a [Step]),
}

impl StepSource<'_> {
    /// The line (and band) of quantity `f`, in the `i`-th colour.
    pub(super) fn series(&self, f: fn(&Step) -> f64, i: usize) -> Series {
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
            color: color(i),
            line,
            band,
            dashed: false,
            markers: false,
        }
    }
}

/// What the per-step figure draws of a run, in words, and its steps: the
/// LLM phase, else the last iteration's rollouts; `None` without steps.
pub(super) fn step_source(run: &RunData) -> Option<(String, StepSource<'_>)> {
    if !run.llm_steps.is_empty() {
        return Some((
            format!("LLM phase, per step ({} steps)", run.llm_steps.len()),
            StepSource::Llm(&run.llm_steps),
        ));
    }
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
    Some((
        format!(
            "iteration {} ({state}), per step: mean of {} rollouts, band min–max",
            it.iteration,
            rollouts.len()
        ),
        StepSource::Rollouts(&it.steps),
    ))
}

/// Per step: the LLM phase, else the last iteration's rollouts.
pub fn steps_figure(run: &RunData) -> Option<Figure> {
    let (what, source) = step_source(run)?;
    let panels = STEP_QUANTITIES
        .iter()
        .map(|q| Panel {
            title: format!("{}: {} on {}", q.name, run.method, run.task),
            x_label: "step".to_owned(),
            y_label: q.y_label.to_owned(),
            series: vec![source.series(q.of, 0)],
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

/// A run's line of a per-iteration quantity, in the `i`-th colour.
pub(super) fn iteration_series(run: &RunData, f: fn(&IterationMetrics) -> f64, i: usize) -> Series {
    Series {
        color: color(i),
        line: run
            .iterations
            .iter()
            .map(|m| (m.iteration as f64, f(m)))
            .collect(),
        band: Vec::new(),
        dashed: false,
        markers: true,
    }
}

/// (step, mean, min, max) of a quantity over the rollouts, by step.
pub(super) fn per_step_spread(steps: &[Step], f: fn(&Step) -> f64) -> Vec<(f64, f64, f64, f64)> {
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
            x_label: "iteration (updates)".to_owned(),
            y_label: q.y_label.to_owned(),
            series: vec![iteration_series(run, q.of, 0)],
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
