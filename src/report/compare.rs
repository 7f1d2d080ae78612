//! `crto compare DIR...`: the paper's Fig. 4 (and, with `--by
//! lqr.prior_ratio`, Fig. 5) from many run directories.
//!
//! Runs are grouped by task and method, and by the value of each `--by`
//! workflow key (read from the run's resolved `workflow.toml`). For each
//! task the figure has one row of three panels, the mean final reachDist,
//! the mean final goalDist and the success rate against the iteration, with
//! one line per group: the mean over the group's runs (seeds), and a shaded
//! band from the minimum to the maximum over them. With three seeds a
//! min–max band shows every run, where ±1 std would be a poor estimate.
//!
//! LCCT runs have no iterations. They are drawn as a dashed horizontal line
//! at the mean of their final values (the LLM phase's last step: reachDist,
//! goalDist, and success 1 or 0 by whether any step succeeded), with their
//! min–max band, across the task's iterations, so the LLM alone can be read
//! against the optimisers; in the table they have no iterations to success.
//!
//! A partial run (killed, stopped, failed) counts with the iterations it
//! has: at iteration i the mean is over the runs that reached i. The table
//! counts partial runs in their own column and lists them under it.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub use super::compare_table::table;
use super::figure::{Figure, LegendEntry, Panel, Series, color};
use super::plot::ITERATION_QUANTITIES;
use super::runs::{FinalValues, RunData, load_runs};
use super::{ReportError, count};
use crate::runner::IterationMetrics;

/// The success rate the table's "iterations to success" column waits for.
pub const SUCCESS_TARGET: f64 = 0.9;

/// The file stem of the figure (`compare.png`, `compare.svg`).
pub const FIGURE_STEM: &str = "compare";
/// The table's file name.
pub const TABLE_FILE: &str = "table.md";
/// The default output folder.
pub const DEFAULT_OUT: &str = "compare";

/// Mean and extremes of some values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
    pub n: usize,
}

impl Spread {
    /// `None` for no values.
    pub fn of(values: &[f64]) -> Option<Spread> {
        if values.is_empty() {
            return None;
        }
        Some(Spread {
            mean: values.iter().sum::<f64>() / values.len() as f64,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            n: values.len(),
        })
    }

    /// "0.0042 [0.0033–0.0057]" with `digits` decimals (no range for one value).
    pub fn format(&self, digits: usize) -> String {
        if self.n == 1 || self.min == self.max {
            format!("{:.digits$}", self.mean)
        } else {
            format!(
                "{:.digits$} [{:.digits$}–{:.digits$}]",
                self.mean, self.min, self.max
            )
        }
    }
}

/// The updates it took to reach `target`: the first row k >= 1 whose
/// `success_any` reaches it (row 0, before any update, never counts).
pub fn iterations_to(rows: &[IterationMetrics], target: f64) -> Option<usize> {
    rows.iter()
        .find(|m| m.iteration >= 1 && m.success_any >= target)
        .map(|m| m.iteration)
}

/// For each iteration any run has, the spread of `f` over the runs that
/// have it.
pub fn per_iteration(
    runs: &[&[IterationMetrics]],
    f: fn(&IterationMetrics) -> f64,
) -> Vec<(usize, Spread)> {
    let mut by_iteration: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for rows in runs {
        for m in *rows {
            by_iteration.entry(m.iteration).or_default().push(f(m));
        }
    }
    by_iteration
        .into_iter()
        .filter_map(|(i, v)| Spread::of(&v).map(|s| (i, s)))
        .collect()
}

/// What groups runs: the method and the `--by` values (the task is the
/// figure's row).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GroupKey {
    pub method: String,
    /// (key, value) for each `--by` key, in the order given.
    pub by: Vec<(String, String)>,
}

impl GroupKey {
    /// "crto", or "crto prior_ratio=0.5" (the last part of each key).
    pub fn label(&self) -> String {
        let mut label = self.method.clone();
        for (key, value) in &self.by {
            let short = key.rsplit('.').next().unwrap_or(key);
            let _ = write!(label, " {short}={value}");
        }
        label
    }

    /// Sorts LCCT, LGC, CRTO in the paper's order, then the `--by` values
    /// (as numbers where both are).
    fn order(&self, other: &GroupKey) -> std::cmp::Ordering {
        let rank = |m: &str| match m {
            "lcct" => 0,
            "lgc" => 1,
            "crto" => 2,
            _ => 3,
        };
        rank(&self.method)
            .cmp(&rank(&other.method))
            .then_with(|| self.method.cmp(&other.method))
            .then_with(|| {
                for ((_, a), (_, b)) in self.by.iter().zip(&other.by) {
                    let o = match (a.parse::<f64>(), b.parse::<f64>()) {
                        (Ok(x), Ok(y)) => x.total_cmp(&y),
                        _ => a.cmp(b),
                    };
                    if o.is_ne() {
                        return o;
                    }
                }
                std::cmp::Ordering::Equal
            })
    }
}

/// The runs of one task and group.
#[derive(Debug, Clone)]
pub struct Group<'a> {
    pub task: String,
    pub key: GroupKey,
    pub runs: Vec<&'a RunData>,
}

impl Group<'_> {
    /// Whether the group's runs have no iterations (LCCT).
    pub fn without_iterations(&self) -> bool {
        self.runs.iter().all(|r| r.iterations.is_empty())
    }

    pub fn partial(&self) -> usize {
        self.runs.iter().filter(|r| r.is_partial()).count()
    }

    pub(super) fn finals(&self, f: fn(&FinalValues) -> f64) -> Option<Spread> {
        let v: Vec<f64> = self
            .runs
            .iter()
            .filter_map(|r| r.final_values())
            .map(|v| f(&v))
            .collect();
        Spread::of(&v)
    }
}

/// The value of a `--by` key in a run; "(unset)" where its workflow has none.
const UNSET: &str = "(unset)";

/// Groups runs by task, method and `--by` values; tasks in name order,
/// groups in [`GroupKey`] order within a task.
pub fn group_runs<'a>(runs: &'a [RunData], by: &[String]) -> Vec<Group<'a>> {
    let mut groups: Vec<Group<'a>> = Vec::new();
    for run in runs {
        let key = GroupKey {
            method: run.method.clone(),
            by: by
                .iter()
                .map(|k| (k.clone(), run.key(k).unwrap_or_else(|| UNSET.to_owned())))
                .collect(),
        };
        match groups
            .iter_mut()
            .find(|g| g.task == run.task && g.key == key)
        {
            Some(g) => g.runs.push(run),
            None => groups.push(Group {
                task: run.task.clone(),
                key,
                runs: vec![run],
            }),
        }
    }
    groups.sort_by(|a, b| a.task.cmp(&b.task).then_with(|| a.key.order(&b.key)));
    groups
}

/// What `crto compare` made.
#[derive(Debug)]
pub struct CompareReport {
    /// The markdown table (also in `<out>/table.md`).
    pub table: String,
    /// The files written: the figure as PNG and SVG, then the table.
    pub files: Vec<PathBuf>,
    /// How many runs were used.
    pub runs: usize,
}

/// Reads the runs under `paths`, draws the figure and writes the table into
/// `out`. Paths that are missing or hold no usable run are reported through
/// `warn` (one line each) and skipped; with no usable run at all it fails.
pub fn compare(
    paths: &[PathBuf],
    out: &Path,
    by: &[String],
    warn: &mut dyn FnMut(&str),
) -> Result<CompareReport, ReportError> {
    let runs = load_runs(
        paths,
        &|run| {
            (!run.has_results())
                .then(|| "has no completed iteration and no LLM step yet".to_owned())
        },
        warn,
    );
    if runs.is_empty() {
        return Err(ReportError::NothingUsable {
            paths: super::joined(paths),
        });
    }
    for key in by {
        if runs.iter().all(|r| r.key(key).is_none()) {
            return Err(ReportError::UnknownKey {
                flag: "--by",
                key: key.clone(),
            });
        }
    }
    let groups = group_runs(&runs, by);
    let figure = figure(&groups, runs.len());
    let mut files = figure.write(out, FIGURE_STEM)?;
    let table = table(&groups);
    let table_path = out.join(TABLE_FILE);
    std::fs::write(&table_path, &table).map_err(|source| ReportError::Io {
        action: "write",
        path: table_path.clone(),
        source,
    })?;
    files.push(table_path);
    Ok(CompareReport {
        table,
        files,
        runs: runs.len(),
    })
}

/// For each of the per-iteration quantities (in
/// [`ITERATION_QUANTITIES`]' order), the same quantity among a run's final
/// values (what an LCCT run's reference line shows).
const FINAL_OF: [fn(&FinalValues) -> f64; 3] = [
    |v| v.reach_dist_last,
    |v| v.goal_dist_last,
    |v| v.success_any,
];

/// The figure: one row per task, one line (and band) per group; a group's
/// colour is the same in every row.
pub fn figure(groups: &[Group], runs: usize) -> Figure {
    let mut labels: Vec<(GroupKey, bool)> = Vec::new();
    for g in groups {
        if !labels.iter().any(|(k, _)| *k == g.key) {
            labels.push((g.key.clone(), g.without_iterations()));
        }
    }
    labels.sort_by(|a, b| a.0.order(&b.0));
    let color_of = |key: &GroupKey| color(labels.iter().position(|(k, _)| k == key).unwrap_or(0));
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
                        let s = g.finals(of_final)?;
                        let xs = [1.0, last as f64];
                        return Some(Series {
                            color,
                            line: xs.iter().map(|&x| (x, s.mean)).collect(),
                            band: xs.iter().map(|&x| (x, s.min, s.max)).collect(),
                            dashed: true,
                            markers: false,
                        });
                    }
                    let rows: Vec<&[IterationMetrics]> =
                        g.runs.iter().map(|r| r.iterations.as_slice()).collect();
                    let points = per_iteration(&rows, q.of);
                    Some(Series {
                        color,
                        line: points.iter().map(|(i, s)| (*i as f64, s.mean)).collect(),
                        band: points
                            .iter()
                            .map(|(i, s)| (*i as f64, s.min, s.max))
                            .collect(),
                        dashed: false,
                        markers: true,
                    })
                })
                .collect();
            panels.push(Panel {
                title: format!("{task}: {}", q.name),
                x_label: "iteration".to_owned(),
                y_label: q.y_label.to_owned(),
                series,
                y_range: q.y_range,
            });
        }
    }
    let legend = labels
        .iter()
        .map(|(key, without)| LegendEntry {
            label: if *without {
                format!("{} (no iterations: final value)", key.label())
            } else {
                key.label()
            },
            color: color_of(key),
            dashed: *without,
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
            "crto compare: {}{partial_note}, {}, {}",
            count(runs, "run"),
            count(labels.len(), "group"),
            count(tasks.len(), "task")
        ),
        columns: 3,
        panels,
        legend,
        caption: Some(
            "line: mean over the group's runs (seeds) at each iteration; band: min–max over them; dashed: LCCT, the LLM phase's final value"
                .to_owned(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runner::{RunOutcome, RunSummary};

    fn row(iteration: usize, success_rate: f64, goal: f64) -> IterationMetrics {
        let mut m = IterationMetrics::from_rows(&[0.0; 13], None).unwrap();
        m.iteration = iteration;
        m.success_any = success_rate;
        m.goal_dist_last = goal;
        m
    }

    fn run(
        method: &str,
        task: &str,
        seed: u64,
        prior: f64,
        rows: Vec<IterationMetrics>,
    ) -> RunData {
        let workflow: toml::Table = format!(
            "name = \"{task}-{method}\"\nmethod = \"{method}\"\nseed = {seed}\n[task]\nkind = \"{task}\"\n[lqr]\nprior_ratio = {prior:?}\niterations = 3\n"
        )
        .parse()
        .unwrap();
        RunData {
            dir: PathBuf::from(format!("runs/{task}-{method}/s{seed}")),
            name: format!("{task}-{method}"),
            method: method.to_owned(),
            task: task.to_owned(),
            seed,
            workflow,
            summary: Some(RunSummary {
                name: format!("{task}-{method}"),
                method: serde_json::from_value(method.into()).unwrap(),
                task: task.to_owned(),
                seed,
                outcome: RunOutcome::Completed,
                iterations_completed: rows.len(),
                iterations_planned: 3,
                final_success_any: None,
                final_success_last: None,
                final_goal_dist_last: None,
                final_goal_dist_min: None,
                final_reach_dist_last: None,
                final_reach_dist_min: None,
                best_success_any: None,
                updates_to_target: None,
                wall_s: 0.0,
                run_dir: String::new(),
            }),
            iterations_planned: 3,
            iterations: rows,
            llm_steps: Vec::new(),
            last_iteration: None,
            skipped_lines: 0,
        }
    }

    #[test]
    fn spread_is_mean_min_max() {
        let s = Spread::of(&[1.0, 2.0, 6.0]).unwrap();
        assert_eq!((s.mean, s.min, s.max, s.n), (3.0, 1.0, 6.0, 3));
        assert_eq!(s.format(1), "3.0 [1.0–6.0]");
        assert_eq!(Spread::of(&[0.5]).unwrap().format(2), "0.50");
        assert!(Spread::of(&[]).is_none());
    }

    #[test]
    fn iterations_to_target_is_the_first_row_after_an_update_at_or_above_it() {
        // Row 0 (before any update) at 1.0 does not count.
        let rows = vec![
            row(0, 1.0, 0.1),
            row(1, 0.2, 0.1),
            row(2, 0.9, 0.1),
            row(3, 1.0, 0.1),
        ];
        assert_eq!(iterations_to(&rows, 0.9), Some(2));
        assert_eq!(iterations_to(&rows, 1.0), Some(3));
        assert_eq!(iterations_to(&rows[..2], 0.9), None);
        assert_eq!(iterations_to(&[], 0.9), None);
    }

    #[test]
    fn per_iteration_spreads_over_the_runs_that_have_the_iteration() {
        let a = vec![row(1, 0.0, 0.3), row(2, 0.5, 0.1)];
        let b = vec![row(1, 1.0, 0.1)]; // partial: one iteration
        let s = per_iteration(&[&a, &b], |m| m.goal_dist_last);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].0, 1);
        assert!((s[0].1.mean - 0.2).abs() < 1e-12);
        assert_eq!((s[0].1.min, s[0].1.max, s[0].1.n), (0.1, 0.3, 2));
        assert_eq!((s[1].0, s[1].1.mean, s[1].1.n), (2, 0.1, 1));
    }

    #[test]
    fn groups_by_task_method_and_key_in_the_papers_order() {
        let runs = vec![
            run("crto", "button-press", 1, 0.5, vec![row(1, 1.0, 0.0)]),
            run("lgc", "button-press", 1, 1.0, vec![row(1, 0.0, 0.0)]),
            run("crto", "button-press", 2, 0.5, vec![row(1, 1.0, 0.0)]),
            run("crto", "button-press", 1, 0.25, vec![row(1, 1.0, 0.0)]),
            run("lgc", "drawer-close", 1, 1.0, vec![row(1, 0.0, 0.0)]),
        ];
        let by = ["lqr.prior_ratio".to_owned()];
        let groups = group_runs(&runs, &by);
        let labels: Vec<(String, String, usize)> = groups
            .iter()
            .map(|g| (g.task.clone(), g.key.label(), g.runs.len()))
            .collect();
        assert_eq!(
            labels,
            [
                ("button-press".into(), "lgc prior_ratio=1.0".into(), 1),
                ("button-press".into(), "crto prior_ratio=0.25".into(), 1),
                ("button-press".into(), "crto prior_ratio=0.5".into(), 2),
                ("drawer-close".into(), "lgc prior_ratio=1.0".into(), 1),
            ]
        );
        // Without --by the two crto prior ratios are one group.
        let plain = group_runs(&runs, &[]);
        assert_eq!(plain.len(), 3);
        assert_eq!(plain[1].runs.len(), 3);
        // A key no workflow sets groups as unset.
        let unset = group_runs(&runs, &["lqr.nope".to_owned()]);
        assert!(unset.iter().all(|g| g.key.by[0].1 == UNSET));
    }

    #[test]
    fn the_table_counts_runs_partial_runs_and_runs_that_never_reach_the_target() {
        // Killed after row 1: no final summary, and no final values (row
        // 3, the final controller, never ran).
        let mut partial = run(
            "lgc",
            "button-press",
            3,
            1.0,
            vec![row(0, 0.0, 0.06), row(1, 0.2, 0.05)],
        );
        partial.summary = None;
        // Row 0 (before any update) at 1.0 never counts as reaching 0.9.
        let runs = vec![
            run(
                "lgc",
                "button-press",
                1,
                1.0,
                vec![
                    row(0, 1.0, 0.3),
                    row(1, 0.2, 0.04),
                    row(2, 0.9, 0.02),
                    row(3, 1.0, 0.01),
                ],
            ),
            run(
                "lgc",
                "button-press",
                2,
                1.0,
                vec![
                    row(0, 0.0, 0.3),
                    row(1, 0.2, 0.04),
                    row(2, 0.4, 0.02),
                    row(3, 0.8, 0.03),
                ],
            ),
            partial,
            run(
                "crto",
                "button-press",
                1,
                1.0,
                vec![
                    row(0, 1.0, 0.5),
                    row(1, 0.0, 0.5),
                    row(2, 0.0, 0.5),
                    row(3, 0.0, 0.5),
                ],
            ),
        ];
        let groups = group_runs(&runs, &[]);
        let t = table(&groups);
        let lines: Vec<&str> = t.lines().collect();
        assert!(
            lines[0].starts_with("| task | group | runs | partial |"),
            "{t}"
        );
        assert_eq!(
            lines[2],
            "| button-press | lgc | 3 | 1 | 2.0 (1/3 reached, not reached by 2) | 0.0200 [0.0100–0.0300] | 0.90 [0.80–1.00] |",
            "{t}"
        );
        assert_eq!(
            lines[3],
            "| button-press | crto | 1 | 0 | not reached (0/1) | 0.5000 | 0.00 |"
        );
    }
}
