//! `crto compare`'s markdown table (`table.md`).

use std::fmt::Write as _;

use super::compare::{Group, SUCCESS_TARGET, Spread, iterations_to};
use super::runs::RunData;

/// The markdown table: per task and group, the runs, the partial runs, the
/// iterations until the success rate reaches 0.9, the final goalDist and
/// the final success rate.
pub fn table(groups: &[Group]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| task | group | runs | partial | iterations to success ≥ {SUCCESS_TARGET} | final goalDist (m) | final success rate |"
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
            fmt(g.finals(|v| v.goal_dist), 4),
            fmt(g.finals(|v| v.success_rate), 2),
        );
    }
    let _ = writeln!(
        t,
        "\nValues: mean [min–max] over the group's runs. Iterations to success: the first iteration whose success rate is ≥ {SUCCESS_TARGET}, over the runs that reached it (a run that did not is counted as not reached, not as a number). Final values: the last iteration a run completed; for LCCT, its LLM phase's last step."
    );
    let partial: Vec<&RunData> = groups
        .iter()
        .flat_map(|g| g.runs.iter().copied())
        .filter(|r| r.is_partial())
        .collect();
    if !partial.is_empty() {
        let _ = writeln!(t, "\nPartial runs (used for the iterations they have):");
        for r in partial {
            let _ = writeln!(
                t,
                "- {}: {} of {} iterations, {}",
                r.dir.display(),
                r.iterations.len(),
                r.iterations_planned,
                r.ending()
            );
        }
    }
    t
}
