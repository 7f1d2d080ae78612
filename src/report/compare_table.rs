//! `crto compare`'s markdown table (`table.md`): per task and group the
//! final values, the area under the success curve and the updates to
//! `success_any` >= 0.9, each a mean over seeds with its 95 % bootstrap CI;
//! then the paired per-seed differences against a baseline group.

use std::fmt::Write as _;

use super::compare::{DEFAULT_BASELINE, Group, SUCCESS_TARGET};
use super::runs::{RunData, replicate_label};
use super::stats::{
    Bootstrap, Estimate, Paired, iterations_to_censored, iterations_to_over_seeds, mean_ci,
    paired_difference, success_auc,
};

/// "0.800 [0.600, 1.000]" with `digits` decimals.
fn est(e: &Estimate, digits: usize) -> String {
    format!("{:.digits$} [{:.digits$}, {:.digits$}]", e.mean, e.lo, e.hi)
}

/// The mean and CI of `values`, or "–" for none.
fn cell(values: &[f64], digits: usize, boot: &Bootstrap) -> String {
    mean_ci(values, boot).map_or("–".to_owned(), |e| est(&e, digits))
}

/// The two "updates to 0.9" cells: over the runs that reached it (with
/// k/n reached) and over all runs with never-reached counted as N + 1.
fn updates_cells(curves: &[(u64, Vec<f64>)], boot: &Bootstrap) -> (String, String) {
    let slices: Vec<&[f64]> = curves.iter().map(|(_, c)| c.as_slice()).collect();
    match iterations_to_over_seeds(&slices, SUCCESS_TARGET, boot) {
        Err(_) => ("–".to_owned(), "–".to_owned()),
        Ok(it) => {
            let (k, n) = (it.reached_count, it.seeds());
            let reached = match &it.reached {
                None => format!("never ({k}/{n} reached)"),
                Some(r) => format!("{} ({k}/{n} reached)", est(r, 2)),
            };
            (reached, est(&it.censored, 2))
        }
    }
}

/// The baseline of `g` among `groups`: the group of `g`'s task labelled
/// `baseline`, or by default the task's `lgc` group with `g`'s `--by`
/// values, else its only `lgc` group. `None` for `g` itself.
fn baseline_of<'g, 'a>(
    g: &Group,
    groups: &'g [Group<'a>],
    baseline: Option<&str>,
) -> Option<&'g Group<'a>> {
    let in_task = groups.iter().filter(|b| b.task == g.task);
    let found = match baseline {
        Some(label) => in_task.into_iter().find(|b| b.key.label() == label),
        None => {
            let lgc: Vec<&Group> = in_task
                .filter(|b| b.key.method == DEFAULT_BASELINE)
                .collect();
            lgc.iter()
                .find(|b| b.key.by == g.key.by)
                .or(if lgc.len() == 1 { lgc.first() } else { None })
                .copied()
        }
    };
    found.filter(|b| b.key != g.key)
}

/// A paired difference as a cell: "-1.000 [-1.600, -0.400]".
fn paired_cell(p: &Result<Paired, super::stats::StatsError>) -> String {
    match p {
        Ok(p) => est(&p.estimate, 3),
        Err(e) => format!("– ({e})"),
    }
}

/// Whether the CI lies wholly below or above zero, in words.
fn excludes_zero(p: &Result<Paired, super::stats::StatsError>) -> Option<bool> {
    let e = p.as_ref().ok()?.estimate;
    if e.hi < 0.0 {
        Some(false)
    } else if e.lo > 0.0 {
        Some(true)
    } else {
        None
    }
}

/// The paired differences' section.
fn paired_section(t: &mut String, groups: &[Group], baseline: Option<&str>, boot: &Bootstrap) {
    let wanted = baseline.unwrap_or(DEFAULT_BASELINE);
    let _ = writeln!(
        t,
        "\nPaired differences, seed by seed: group − baseline (baseline: {})\n",
        baseline.map_or(format!("the task's {DEFAULT_BASELINE} group"), |b| format!(
            "group {b}"
        ))
    );
    let _ = writeln!(
        t,
        "| task | group | baseline | paired seeds | Δ updates to success_any ≥ {SUCCESS_TARGET} (never = N+1) | Δ AUC success_any | in words |"
    );
    let _ = writeln!(t, "|---|---|---|---:|---|---|---|");
    let mut any = false;
    for g in groups.iter().filter(|g| !g.without_iterations()) {
        let Some(b) = baseline_of(g, groups, baseline) else {
            continue;
        };
        let (a_curves, b_curves) = (g.curves(), b.curves());
        let values = |curves: &[(u64, Vec<f64>)], f: &dyn Fn(&[f64]) -> f64| -> Vec<(u64, f64)> {
            curves.iter().map(|(s, c)| (*s, f(c))).collect()
        };
        let updates = |c: &[f64]| iterations_to_censored(c, SUCCESS_TARGET).unwrap_or(f64::NAN);
        let auc = |c: &[f64]| success_auc(c).unwrap_or(f64::NAN);
        let d_updates = paired_difference(
            &values(&a_curves, &updates),
            &values(&b_curves, &updates),
            boot,
        );
        let d_auc = paired_difference(&values(&a_curves, &auc), &values(&b_curves, &auc), boot);
        let seeds = match (&d_updates, &d_auc) {
            (Ok(p), _) | (_, Ok(p)) => {
                let mut s = p.seeds.len().to_string();
                let list = |v: &[u64], label: String| {
                    let seeds: Vec<String> = v.iter().map(|&r| replicate_label(r)).collect();
                    (!v.is_empty()).then(|| format!("{} only in {label}", seeds.join(", ")))
                };
                let unpaired: Vec<String> = [
                    list(&p.only_a, g.key.label()),
                    list(&p.only_b, b.key.label()),
                ]
                .into_iter()
                .flatten()
                .collect();
                if !unpaired.is_empty() {
                    let _ = write!(s, " (unpaired: {})", unpaired.join("; "));
                }
                s
            }
            _ => "0".to_owned(),
        };
        let mut words = Vec::new();
        match excludes_zero(&d_updates) {
            Some(false) => words.push("fewer updates (CI excludes 0)"),
            Some(true) => words.push("more updates (CI excludes 0)"),
            None => {}
        }
        match excludes_zero(&d_auc) {
            Some(true) => words.push("higher AUC (CI excludes 0)"),
            Some(false) => words.push("lower AUC (CI excludes 0)"),
            None => {}
        }
        let words = if words.is_empty() {
            "neither CI excludes 0".to_owned()
        } else {
            words.join("; ")
        };
        let _ = writeln!(
            t,
            "| {} | {} | {} | {seeds} | {} | {} | {words} |",
            g.task,
            g.key.label(),
            b.key.label(),
            paired_cell(&d_updates),
            paired_cell(&d_auc),
        );
        any = true;
    }
    if !any {
        let _ = writeln!(
            t,
            "| – | – | {wanted} | 0 | – | – | no task has a {wanted} group and another group with iterations |"
        );
    }
    let _ = writeln!(
        t,
        "\nΔ: the mean over the paired seeds (a seed both groups ran, and the same configuration where a task has several: the same seed gives the same object position) of the group's value minus the baseline's, with its 95 % percentile-bootstrap CI (the pairs resampled). Δ updates < 0: the group needs fewer updates. A CI that excludes 0 is named in words; one that contains 0 shows no difference at this number of seeds."
    );
}

/// The markdown table of `groups`: see the legend it writes under itself.
/// `baseline` names the paired differences' baseline group (default: the
/// task's `lgc` group).
pub fn table(groups: &[Group], baseline: Option<&str>, boot: &Bootstrap) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| task | group | runs | partial | n | final success_any | final success_last | final goal_dist_last (m) | AUC success_any | updates to success_any ≥ {SUCCESS_TARGET} | updates, never = N+1 |"
    );
    let _ = writeln!(t, "|---|---|---:|---:|---:|---|---|---|---|---|---|");
    for g in groups {
        let (n, auc, reached, censored) = if g.without_iterations() {
            let n = g.finals(|v| v.success_any).len();
            let none = "– (no iterations)".to_owned();
            (n, none.clone(), none.clone(), none)
        } else {
            let curves = g.curves();
            let aucs: Vec<f64> = curves
                .iter()
                .filter_map(|(_, c)| success_auc(c).ok())
                .collect();
            let (reached, censored) = updates_cells(&curves, boot);
            (curves.len(), cell(&aucs, 3, boot), reached, censored)
        };
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {n} | {} | {} | {} | {auc} | {reached} | {censored} |",
            g.task,
            g.key.label(),
            g.runs.len(),
            g.partial(),
            cell(&g.finals(|v| v.success_any), 3, boot),
            cell(&g.finals(|v| v.success_last), 3, boot),
            cell(&g.finals(|v| v.goal_dist_last), 4, boot),
        );
    }
    let _ = writeln!(
        t,
        "\nEach value: the mean over the group's runs (seeds) [its 95 % percentile-bootstrap CI, B = {}]. Row k of a run is fresh rollouts after k LGC updates; row 0 is before any update; N = lqr.iterations.",
        boot.resamples
    );
    for line in [
        "- runs: run directories in the group (one per seed); partial: those killed, stopped or short of row N.",
        "- n: the runs the statistics are over (those with every row 1..N; for LCCT, those with an LLM phase).",
        "- final success_any / final success_last: row N, the final controller's rollouts: share solved at any step / at the last step (LCCT: its LLM phase's rollout).",
        "- final goal_dist_last: goalDist after the last step at row N (m).",
        "- AUC success_any: the mean of success_any over rows 1..N (row 0 left out), in [0, 1]; higher is sooner.",
        "- updates to success_any ≥ 0.9: the first row k ≥ 1 reaching it, over the runs that reached it only, with k/n reached (optimistic when some never do).",
        "- updates, never = N+1: the same over every run, a run that never reached it counted as N+1 (a lower bound when any is censored; the paired Δ uses it).",
    ] {
        let _ = writeln!(t, "{line}");
    }
    paired_section(&mut t, groups, baseline, boot);
    let partial: Vec<&RunData> = groups
        .iter()
        .flat_map(|g| g.runs.iter().copied())
        .filter(|r| r.is_partial())
        .collect();
    if !partial.is_empty() {
        let _ = writeln!(
            t,
            "\nPartial runs (drawn with the rows they have; left out of the table's statistics):"
        );
        for r in partial {
            let _ = writeln!(
                t,
                "- {}: {} of {} rows, {}",
                r.dir.display(),
                r.iterations.len(),
                r.iterations_planned + 1,
                r.ending()
            );
        }
    }
    t
}
