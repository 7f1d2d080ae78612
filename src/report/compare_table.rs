//! `crto compare`'s markdown table (`table.md`).

use std::fmt::Write as _;

use super::compare::{Group, SUCCESS_TARGET, Spread, iterations_to};
use super::runs::RunData;

/// The markdown table: per task and group, the runs, the partial runs, the
/// updates until `success_any` reaches 0.9 (row 0 never counts), and the
/// final controller's `goal_dist_last` and `success_any` (row
/// `lqr.iterations`).
pub fn table(groups: &[Group]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| task | group | runs | partial | updates to success_any ≥ {SUCCESS_TARGET} | final goal_dist_last (m) | final success_any |"
    );
    let _ = writeln!(t, "|---|---|---:|---:|---|---|---|");
    for g in groups {
        let to_target = if g.without_iterations() {
            "– (no iterations)".to_owned()
        } else {
            let reached: Vec<f64> = g
                .runs
                .iter()
                .filter_map(|r| iterations_to(&r.iterations, SUCCESS_TARGET))
                .map(|i| i as f64)
                .collect();
            let n = g.runs.len();
            match Spread::of(&reached) {
                None => format!("not reached (0/{n})"),
                Some(s) => {
                    let not = n - reached.len();
                    let tail = if not > 0 {
                        format!(", not reached by {not}")
                    } else {
                        String::new()
                    };
                    format!("{} ({}/{n} reached{tail})", s.format(1), reached.len())
                }
            }
        };
        let fmt = |s: Option<Spread>, digits| s.map_or("–".to_owned(), |s| s.format(digits));
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} |",
            g.task,
            g.key.label(),
            g.runs.len(),
            g.partial(),
            to_target,
            fmt(g.finals(|v| v.goal_dist_last), 4),
            fmt(g.finals(|v| v.success_any), 2),
        );
    }
    let _ = writeln!(
        t,
        "\nValues: mean [min–max] over the group's runs. Updates to success: the first row k ≥ 1 (k LGC updates; row 0, before any update, never counts) whose success_any is ≥ {SUCCESS_TARGET}, over the runs that reached it (a run that did not is counted as not reached, not as a number). Final values: row `lqr.iterations`, fresh rollouts of the final controller (a run stopped before it has none); for LCCT, its LLM phase's rollout."
    );
    let partial: Vec<&RunData> = groups
        .iter()
        .flat_map(|g| g.runs.iter().copied())
        .filter(|r| r.is_partial())
        .collect();
    if !partial.is_empty() {
        let _ = writeln!(
            t,
            "\nPartial runs (used for the rows they have; no final values):"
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
