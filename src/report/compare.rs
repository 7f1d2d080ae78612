//! `crto compare DIR...`: the paper's Fig. 4 (and, with `--by
//! lqr.prior_ratio`, Fig. 5) from many run directories, with statistics
//! over seeds.
//!
//! Runs are grouped by task and method, by the LLM for runs with an LLM
//! phase (its model for an `openai` provider, else the provider; named in
//! the label where the runs' LLMs differ), and by the value of each `--by`
//! workflow key (read from the run's resolved `workflow.toml`). Within a
//! group the runs must agree on every other result-affecting key (see
//! `compare_pool`): compare refuses to pool them otherwise.
//!
//! Every value is a mean over the group's runs (seeds) with its 95 %
//! percentile-bootstrap confidence interval (`report::stats`). For each
//! task the figure has one row of three panels, the mean reachDist and
//! goalDist at the last step and `success_any` against the updates (row 0,
//! the batch before any update, at x = 0), one line per group and its CI as
//! a band. The table (`compare_table`) gives the final values, the area
//! under the success curve, the updates to `success_any` >= 0.9 and the
//! paired per-seed differences against a baseline group.
//!
//! LCCT runs have no iterations. They are drawn as a dashed horizontal line
//! at the mean of their final values (the LLM phase's last step: reachDist,
//! goalDist, and success 1 or 0 by whether any step succeeded), with their
//! CI, across the task's iterations, so the LLM alone can be read against
//! the optimisers; in the table they have no updates to success.
//!
//! A partial run (killed, stopped, failed) counts with the rows it has: at
//! row k the figure's mean is over the runs that reached k. The table's
//! statistics are over the runs with every row; the partial ones are
//! counted in their own column and listed under it.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub use super::compare_figure::figure;
pub use super::compare_table::table;
use super::overlay::{provider_label, short_model};
use super::runs::{RunData, load_runs};
use super::stats::Bootstrap;
use super::{ReportError, compare_pool};
use crate::workflow::Method;

/// The success rate the table's "updates to success" columns wait for.
pub const SUCCESS_TARGET: f64 = 0.9;

/// The file stem of the figure (`compare.png`, `compare.svg`).
pub const FIGURE_STEM: &str = "compare";
/// The table's file name.
pub const TABLE_FILE: &str = "table.md";
/// The default output folder.
pub const DEFAULT_OUT: &str = "compare";
/// The method whose group is the paired differences' default baseline.
pub const DEFAULT_BASELINE: &str = "lgc";

/// The bootstrap every interval of compare uses (B = 10 000, seed 0, 95 %).
pub fn bootstrap() -> Bootstrap {
    Bootstrap::default()
}

/// The run's `success_any` curve over rows 1..=N (N = its planned
/// iterations), or `None` when it lacks one of those rows (a partial run)
/// or has no iterations (LCCT).
pub fn success_curve(run: &RunData) -> Option<Vec<f64>> {
    let n = run.iterations_planned;
    if n == 0 {
        return None;
    }
    (1..=n)
        .map(|k| {
            run.iterations
                .iter()
                .find(|m| m.iteration == k)
                .map(|m| m.success_any)
        })
        .collect()
}

/// What groups runs: the method, the LLM and the `--by` values (the task
/// is the figure's row).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GroupKey {
    pub method: String,
    /// The LLM of a run with an LLM phase, where the runs' LLMs differ
    /// ("oracle (privileged positions)", "feedback", "smollm2-135m-instruct").
    pub llm: Option<String>,
    /// (key, value) for each `--by` key, in the order given.
    pub by: Vec<(String, String)>,
}

impl GroupKey {
    /// "crto", "crto feedback", or "crto prior_ratio=0.5" (the last part of
    /// each key).
    pub fn label(&self) -> String {
        let mut label = self.method.clone();
        if let Some(llm) = &self.llm {
            let _ = write!(label, " {llm}");
        }
        for (key, value) in &self.by {
            let short = key.rsplit('.').next().unwrap_or(key);
            let _ = write!(label, " {short}={value}");
        }
        label
    }

    /// Sorts LCCT, LGC, CRTO in the paper's order, then the LLMs, then the
    /// `--by` values (as numbers where both are).
    pub(super) fn order(&self, other: &GroupKey) -> std::cmp::Ordering {
        let rank = |m: &str| match m {
            "lcct" => 0,
            "lgc" => 1,
            "crto" => 2,
            _ => 3,
        };
        rank(&self.method)
            .cmp(&rank(&other.method))
            .then_with(|| self.method.cmp(&other.method))
            .then_with(|| self.llm.cmp(&other.llm))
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

    /// `f` of each run's final values, over the runs that have them.
    pub(super) fn finals(&self, f: fn(&super::runs::FinalValues) -> f64) -> Vec<f64> {
        self.runs
            .iter()
            .filter_map(|r| r.final_values())
            .map(|v| f(&v))
            .collect()
    }

    /// (replicate, success curve) of the runs with every row 1..=N; the
    /// replicate pairs runs across groups (see `RunData::replicate`).
    pub(super) fn curves(&self) -> Vec<(u64, Vec<f64>)> {
        self.runs
            .iter()
            .filter_map(|r| success_curve(r).map(|c| (r.replicate(), c)))
            .collect()
    }
}

/// The value of a `--by` key in a run; "(unset)" where its workflow has none.
const UNSET: &str = "(unset)";

/// The LLM of a run with an LLM phase, as labels name it.
fn llm_of(run: &RunData) -> Option<String> {
    if run.method == Method::Lgc.as_str() {
        return None;
    }
    let provider = run.key("llm.provider").unwrap_or_else(|| UNSET.to_owned());
    Some(match (provider.as_str(), run.key("llm.model")) {
        ("openai", Some(model)) => short_model(&model).to_owned(),
        _ => provider_label(&provider),
    })
}

/// Groups runs by task, method, LLM and `--by` values; tasks in name
/// order, groups in [`GroupKey`] order within a task.
pub fn group_runs<'a>(runs: &'a [RunData], by: &[String]) -> Vec<Group<'a>> {
    let llms: BTreeSet<String> = runs.iter().filter_map(llm_of).collect();
    let name_llm = llms.len() > 1;
    let mut groups: Vec<Group<'a>> = Vec::new();
    for run in runs {
        let key = GroupKey {
            method: run.method.clone(),
            llm: llm_of(run).filter(|_| name_llm),
            // A key the run never reads (LGC's llm.*) would only label
            // copies of the same experiment apart.
            by: by
                .iter()
                .filter(|k| super::compare_pool::read_by(&run.method, k))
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

/// Reads the runs under `paths`, checks that each group pools only runs
/// that differ in their seed, draws the figure and writes the table into
/// `out`; `baseline` names the group label the paired differences are
/// taken against (default: the task's `lgc` group). Paths that are missing
/// or hold no usable run are reported through `warn` (one line each) and
/// skipped; with no usable run at all it fails.
pub fn compare(
    paths: &[PathBuf],
    out: &Path,
    by: &[String],
    baseline: Option<&str>,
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
    compare_pool::check_pooled(&groups, by)?;
    if let Some(label) = baseline
        && !groups.iter().any(|g| g.key.label() == label)
    {
        return Err(ReportError::UnknownBaseline {
            label: label.to_owned(),
        });
    }
    let boot = bootstrap();
    let figure = figure(&groups, runs.len(), &boot);
    let mut files = figure.write(out, FIGURE_STEM)?;
    let mut table = table(&groups, baseline, &boot);
    if let Some(t1) = super::table1::table1(&groups, &boot) {
        table.push_str(&t1);
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runner::{IterationMetrics, RunOutcome, RunSummary};

    fn row(iteration: usize, success_rate: f64, goal: f64) -> IterationMetrics {
        let mut m = IterationMetrics::from_rows(&[0.0; 15], None).unwrap();
        m.iteration = iteration;
        m.success_any = success_rate;
        m.success_last = success_rate / 2.0;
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
            "name = \"{task}-{method}\"\nmethod = \"{method}\"\nseed = {seed}\n[task]\nkind = \"{task}\"\n[lqr]\nprior_ratio = {prior:?}\niterations = 3\n[llm]\nprovider = \"oracle\"\n"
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
                final_collision_rate: None,
                final_path_length: None,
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

    /// Rows 0..=3 with these success rates and goalDists.
    fn rows(success: [f64; 4], goal: [f64; 4]) -> Vec<IterationMetrics> {
        (0..4).map(|k| row(k, success[k], goal[k])).collect()
    }

    #[test]
    fn the_success_curve_is_rows_1_to_n_and_needs_every_one() {
        let r = run(
            "lgc",
            "button-press",
            1,
            1.0,
            rows([1.0, 0.2, 0.4, 0.9], [0.0; 4]),
        );
        assert_eq!(success_curve(&r), Some(vec![0.2, 0.4, 0.9]));
        let mut cut = r.clone();
        cut.iterations.truncate(3);
        assert_eq!(success_curve(&cut), None);
    }

    #[test]
    fn groups_by_task_method_and_key_in_the_papers_order() {
        let r = || rows([0.0; 4], [0.0; 4]);
        let runs = vec![
            run("crto", "button-press", 1, 0.5, r()),
            run("lgc", "button-press", 1, 1.0, r()),
            run("crto", "button-press", 2, 0.5, r()),
            run("crto", "button-press", 1, 0.25, r()),
            run("lgc", "drawer-close", 1, 1.0, r()),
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
                // LGC never reads lqr.prior_ratio: its label leaves it out.
                ("button-press".into(), "lgc".into(), 1),
                ("button-press".into(), "crto prior_ratio=0.25".into(), 1),
                ("button-press".into(), "crto prior_ratio=0.5".into(), 2),
                ("drawer-close".into(), "lgc".into(), 1),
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
    fn groups_name_the_llm_where_the_runs_llms_differ() {
        let r = || rows([0.0; 4], [0.0; 4]);
        let mut feedback = run("crto", "button-press", 1, 1.0, r());
        feedback.workflow["llm"]
            .as_table_mut()
            .unwrap()
            .insert("provider".into(), toml::Value::String("feedback".into()));
        let mut model = run("crto", "button-press", 1, 1.0, r());
        model.workflow["llm"]
            .as_table_mut()
            .unwrap()
            .insert("provider".into(), toml::Value::String("openai".into()));
        model.workflow["llm"].as_table_mut().unwrap().insert(
            "model".into(),
            toml::Value::String("m/smollm2-135m-instruct.gguf".into()),
        );
        let runs = vec![
            run("lgc", "button-press", 1, 1.0, r()),
            run("crto", "button-press", 1, 1.0, r()),
            feedback,
            model,
        ];
        let labels: Vec<String> = group_runs(&runs, &[])
            .iter()
            .map(|g| g.key.label())
            .collect();
        assert_eq!(
            labels,
            [
                "lgc",
                "crto feedback",
                "crto oracle (privileged positions)",
                "crto smollm2-135m-instruct"
            ]
        );
    }

    /// The data rows of a table, cells trimmed.
    fn cells(t: &str, header: &str) -> Vec<Vec<String>> {
        t.lines()
            .skip_while(|l| !l.starts_with(header))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                l.trim_matches('|')
                    .split('|')
                    .map(|c| c.trim().to_owned())
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_table_matches_a_hand_computation_on_two_seeds() {
        // Two seeds each: every bootstrap interval of two values x <= y is
        // [x, y] (the resample means x, (x+y)/2, y have probabilities 1/4,
        // 1/2, 1/4), so the table can be computed by hand.
        let runs = vec![
            // AUC (0.4+0.6+1)/3 = 2/3, updates 3; final 1.0, goal 0.01.
            run(
                "lgc",
                "button-press",
                1,
                1.0,
                rows([0.0, 0.4, 0.6, 1.0], [0.3, 0.1, 0.05, 0.01]),
            ),
            // AUC 0.4, never (3+1 = 4); final 0.6, goal 0.03.
            run(
                "lgc",
                "button-press",
                2,
                1.0,
                rows([0.0, 0.2, 0.4, 0.6], [0.3, 0.1, 0.05, 0.03]),
            ),
            // AUC 1, updates 1.
            run(
                "crto",
                "button-press",
                1,
                1.0,
                rows([1.0, 1.0, 1.0, 1.0], [0.0; 4]),
            ),
            // AUC 0.9, updates 2.
            run(
                "crto",
                "button-press",
                2,
                1.0,
                rows([1.0, 0.7, 1.0, 1.0], [0.0; 4]),
            ),
        ];
        let groups = group_runs(&runs, &[]);
        let t = table(&groups, None, &bootstrap());
        let main = cells(&t, "| task | group |");
        assert_eq!(
            main[0],
            [
                "button-press",
                "lgc",
                "2",
                "0",
                "2",
                "0.800 [0.600, 1.000]",
                "0.400 [0.300, 0.500]",
                "0.0200 [0.0100, 0.0300]",
                "0.533 [0.400, 0.667]",
                "3.00 [3.00, 3.00] (1/2 reached)",
                "3.50 [3.00, 4.00]",
            ],
            "{t}"
        );
        assert_eq!(main[1][8], "0.950 [0.900, 1.000]", "{t}");
        assert_eq!(main[1][9], "1.50 [1.00, 2.00] (2/2 reached)", "{t}");
        assert_eq!(main[1][10], "1.50 [1.00, 2.00]", "{t}");
        let paired = cells(&t, "| task | group | baseline |");
        // Updates: 1 - 3 = -2 and 2 - 4 = -2; AUC: 1/3 and 0.5.
        assert_eq!(
            paired,
            [[
                "button-press",
                "crto",
                "lgc",
                "2",
                "-2.000 [-2.000, -2.000]",
                "0.417 [0.333, 0.500]",
                "fewer updates (CI excludes 0); higher AUC (CI excludes 0)",
            ]],
            "{t}"
        );
        // Against crto as the baseline, lgc needs more updates.
        let t = table(&groups, Some("crto"), &bootstrap());
        let paired = cells(&t, "| task | group | baseline |");
        assert_eq!(paired[0][4], "2.000 [2.000, 2.000]", "{t}");
        assert!(paired[0][6].starts_with("more updates"), "{t}");
    }

    #[test]
    fn the_table_counts_partial_runs_and_leaves_them_out_of_the_statistics() {
        // Killed after row 1: no final summary, no row 3.
        let mut partial = run(
            "lgc",
            "button-press",
            3,
            1.0,
            vec![row(0, 0.0, 0.06), row(1, 1.0, 0.05)],
        );
        partial.summary = None;
        let runs = vec![
            run(
                "lgc",
                "button-press",
                1,
                1.0,
                rows([1.0, 0.2, 0.9, 1.0], [0.3, 0.04, 0.02, 0.01]),
            ),
            partial,
        ];
        let t = table(&group_runs(&runs, &[]), None, &bootstrap());
        let main = cells(&t, "| task | group |");
        assert_eq!(&main[0][2..5], ["2", "1", "1"], "{t}");
        assert_eq!(main[0][9], "2.00 [2.00, 2.00] (1/1 reached)", "{t}");
        assert!(t.contains("runs/button-press-lgc/s3: 2 of 4 rows"), "{t}");
        // No baseline besides lgc itself: no paired row.
        assert!(
            t.contains("no task has a lgc group and another group"),
            "{t}"
        );
    }
}
