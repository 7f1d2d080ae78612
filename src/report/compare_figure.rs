//! `crto compare`'s figure: per task a row of three panels against the
//! updates, one line per group at the mean over its runs (seeds) and a band
//! for the mean's 95 % bootstrap confidence interval.

use std::collections::BTreeMap;

use super::compare::{Group, GroupKey};
use super::count;
use super::figure::{Figure, LegendEntry, Panel, Series, color};
use super::plot::ITERATION_QUANTITIES;
use super::runs::FinalValues;
use super::stats::{Bootstrap, Estimate, mean_ci};
use crate::runner::IterationMetrics;

/// For each of the per-iteration quantities (in
/// [`ITERATION_QUANTITIES`]' order), the same quantity among a run's final
/// values (what an LCCT run's reference line shows).
const FINAL_OF: [fn(&FinalValues) -> f64; 3] = [
    |v| v.reach_dist_last,
    |v| v.goal_dist_last,
    |v| v.success_any,
];

/// The caption under the legend: what the lines, bands and x = 0 are.
pub const CAPTION: &str = "line: mean over the group's runs (seeds, configurations) after k updates; band: its 95 % bootstrap CI; grey strip at x = 0: row 0, the batch before any update; dashed: LCCT, the LLM phase's final value";

/// For each row any run has, the mean of `f` over the runs that have it
/// and its bootstrap interval.
pub fn per_iteration(
    runs: &[&[IterationMetrics]],
    f: fn(&IterationMetrics) -> f64,
    boot: &Bootstrap,
) -> Vec<(usize, Estimate)> {
    let mut by_iteration: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for rows in runs {
        for m in *rows {
            by_iteration.entry(m.iteration).or_default().push(f(m));
        }
    }
    by_iteration
        .into_iter()
        .filter_map(|(i, v)| mean_ci(&v, boot).ok().map(|e| (i, e)))
        .collect()
}

/// The grey of the strip that marks row 0.
const ROW_0_GREY: plotters::style::RGBColor = plotters::style::RGBColor(120, 120, 120);

/// `series` behind a grey strip over x in [0, 0.5] where a series has row
/// 0, so the batch before any update reads apart from the rows after an
/// update. The strip spans the panel's y range (or the data's), so it
/// changes no axis.
fn with_row_0_strip(series: Vec<Series>, y_range: Option<(f64, f64)>) -> Vec<Series> {
    if !series.iter().any(|s| s.line.iter().any(|p| p.0 == 0.0)) {
        return series;
    }
    let ys = series.iter().flat_map(|s| {
        s.line
            .iter()
            .map(|p| p.1)
            .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
    });
    let (lo, hi) = y_range.unwrap_or_else(|| {
        ys.filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return series;
    }
    let strip = Series {
        color: ROW_0_GREY,
        line: Vec::new(),
        band: vec![(0.0, lo, hi), (0.5, lo, hi)],
        dashed: false,
        markers: false,
    };
    std::iter::once(strip).chain(series).collect()
}

/// "5 runs", or "3–5 runs" where the group's size differs by task (a
/// group's runs are its seeds, and its configurations where a task has several).
fn seeds_text(sizes: &[usize]) -> String {
    let lo = sizes.iter().copied().min().unwrap_or(0);
    let hi = sizes.iter().copied().max().unwrap_or(0);
    if lo == hi {
        count(lo, "run")
    } else {
        format!("{lo}–{hi} runs")
    }
}

/// The figure: one row per task, one line (and band) per group; a group's
/// colour is the same in every row.
pub fn figure(groups: &[Group], runs: usize, boot: &Bootstrap) -> Figure {
    // Each label once, with whether it has no iterations and its sizes.
    let mut labels: Vec<(GroupKey, bool, Vec<usize>)> = Vec::new();
    for g in groups {
        match labels.iter_mut().find(|(k, _, _)| *k == g.key) {
            Some((_, _, sizes)) => sizes.push(g.runs.len()),
            None => labels.push((g.key.clone(), g.without_iterations(), vec![g.runs.len()])),
        }
    }
    labels.sort_by(|a, b| a.0.order(&b.0));
    let color_of =
        |key: &GroupKey| color(labels.iter().position(|(k, _, _)| k == key).unwrap_or(0));
    let mut tasks: Vec<&str> = groups.iter().map(|g| g.task.as_str()).collect();
    tasks.dedup();
    let mut panels = Vec::new();
    for task in &tasks {
        let in_task: Vec<&Group> = groups.iter().filter(|g| g.task == *task).collect();
        let last = in_task
            .iter()
            .flat_map(|g| {
                g.runs
                    .iter()
                    .flat_map(|r| r.iterations.iter().map(|m| m.iteration))
            })
            .max()
            .unwrap_or(1)
            .max(1);
        for (q, of_final) in ITERATION_QUANTITIES.iter().zip(FINAL_OF) {
            let series = in_task
                .iter()
                .filter_map(|g| {
                    let color = color_of(&g.key);
                    if g.without_iterations() {
                        // LCCT: its final value across the task's iterations.
                        let e = mean_ci(&g.finals(of_final), boot).ok()?;
                        let xs = [1.0, last as f64];
                        return Some(Series {
                            color,
                            line: xs.iter().map(|&x| (x, e.mean)).collect(),
                            band: xs.iter().map(|&x| (x, e.lo, e.hi)).collect(),
                            dashed: true,
                            markers: false,
                        });
                    }
                    let rows: Vec<&[IterationMetrics]> =
                        g.runs.iter().map(|r| r.iterations.as_slice()).collect();
                    let points = per_iteration(&rows, q.of, boot);
                    Some(Series {
                        color,
                        line: points.iter().map(|(i, e)| (*i as f64, e.mean)).collect(),
                        band: points
                            .iter()
                            .map(|(i, e)| (*i as f64, e.lo, e.hi))
                            .collect(),
                        dashed: false,
                        markers: true,
                    })
                })
                .collect();
            let series = with_row_0_strip(series, q.y_range);
            panels.push(Panel {
                title: format!("{task}: {}", q.name),
                x_label: "updates (0: before any update)".to_owned(),
                y_label: q.y_label.to_owned(),
                series,
                y_range: q.y_range,
            });
        }
    }
    let legend = labels
        .iter()
        .map(|(key, without, sizes)| {
            let what = if *without {
                "no iterations: final value, "
            } else {
                ""
            };
            LegendEntry {
                label: format!(
                    "{} ({what}mean and 95 % CI over {})",
                    key.label(),
                    seeds_text(sizes)
                ),
                color: color_of(key),
                dashed: *without,
            }
        })
        .collect();
    let partial: usize = groups.iter().map(Group::partial).sum();
    let partial_note = if partial > 0 {
        format!(", {partial} of them partial")
    } else {
        String::new()
    };
    Figure {
        title: format!(
            "crto compare: {}{partial_note}, {}, {}\nmean and 95 % bootstrap CI over the runs (seeds, configurations) of each group",
            count(runs, "run"),
            count(labels.len(), "group"),
            count(tasks.len(), "task")
        ),
        columns: 3,
        panels,
        legend,
        caption: Some(CAPTION.to_owned()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(iteration: usize, success_any: f64, goal: f64) -> IterationMetrics {
        let mut m = IterationMetrics::from_rows(&[0.0; 15], None).unwrap();
        m.iteration = iteration;
        m.success_any = success_any;
        m.goal_dist_last = goal;
        m
    }

    #[test]
    fn per_iteration_is_the_mean_and_ci_over_the_runs_that_have_the_row() {
        let a = vec![row(1, 0.0, 0.3), row(2, 0.5, 0.1)];
        let b = vec![row(1, 1.0, 0.1)]; // partial: one iteration
        let s = per_iteration(&[&a, &b], |m| m.goal_dist_last, &Bootstrap::default());
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].0, 1);
        // Two values: the resample means are x, (x+y)/2 and y with
        // probabilities 1/4, 1/2, 1/4, so the 2.5 % and 97.5 % points are x
        // and y.
        assert!((s[0].1.mean - 0.2).abs() < 1e-12);
        assert_eq!((s[0].1.lo, s[0].1.hi, s[0].1.n), (0.1, 0.3, 2));
        assert_eq!((s[1].0, s[1].1.mean, s[1].1.lo, s[1].1.n), (2, 0.1, 0.1, 1));
    }

    #[test]
    fn the_legend_counts_seeds_and_ranges_them_across_tasks() {
        assert_eq!(seeds_text(&[5, 5]), "5 runs");
        assert_eq!(seeds_text(&[1]), "1 run");
        assert_eq!(seeds_text(&[3, 5]), "3–5 runs");
    }
}
