//! The paper's Table I for `crto compare`: on panda-shelf, per group, the
//! final controller's success rate over its evaluation rollouts, as mean ±
//! std over the configurations (the paper's format), with the 95 %
//! bootstrap CI of the mean, the collision rate and the TCP path length;
//! then the rows the paper quotes, labelled as quoted.

use std::fmt::Write as _;

use super::compare::Group;
use super::stats::{Bootstrap, mean_ci};

/// The task Table I is about.
pub const TASK: &str = "panda-shelf";

/// Rows of the paper's Table I that crto does not run: (method, success
/// mean, std, source), success in %.
const QUOTED: [(&str, f64, f64, &str); 3] = [
    ("GPMP", 88.0, 32.5, "quoted by the paper from MPD [39]"),
    ("MPD", 100.0, 0.0, "quoted by the paper from MPD [39]"),
    ("CRTO", 94.9, 11.29, "the paper's own result"),
];

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// The Table I section for the panda-shelf groups, or `None` without any.
pub fn table1(groups: &[Group], boot: &Bootstrap) -> Option<String> {
    let groups: Vec<&Group> = groups.iter().filter(|g| g.task == TASK).collect();
    if groups.is_empty() {
        return None;
    }
    let mut t = String::from("\n## Table I: panda-shelf\n\n");
    t.push_str(
        "| method | runs (configurations) | rollouts per run | success % (mean ± std) | success % [95 % CI] | collision rate % | path length (m) | source |\n",
    );
    t.push_str("|---|---|---|---|---|---|---|---|\n");
    for g in &groups {
        let finals: Vec<_> = g.runs.iter().filter_map(|r| r.final_values()).collect();
        let success: Vec<f64> = finals.iter().map(|v| 100.0 * v.success_any).collect();
        let collisions: Vec<f64> = finals.iter().map(|v| 100.0 * v.collision_rate).collect();
        let paths: Vec<f64> = finals
            .iter()
            .map(|v| v.path_length)
            .filter(|p| p.is_finite())
            .collect();
        let mut configurations: Vec<String> = g
            .runs
            .iter()
            .map(|r| r.key("task.configuration").unwrap_or_else(|| "0".into()))
            .collect();
        configurations.sort();
        configurations.dedup();
        let rollouts: Vec<String> = {
            let mut v: Vec<String> = g
                .runs
                .iter()
                .map(|r| match r.key("lqr.eval_samples").as_deref() {
                    None | Some("0") => r.key("lqr.samples").unwrap_or_else(|| "5".into()),
                    Some(n) => n.to_owned(),
                })
                .collect();
            v.sort();
            v.dedup();
            v
        };
        let rollouts = if g.without_iterations() {
            "1 (the LLM's episode)".to_owned()
        } else {
            rollouts.join(", ")
        };
        let (cell, ci) = if success.is_empty() {
            ("–".to_owned(), "–".to_owned())
        } else {
            let (m, s) = mean_std(&success);
            let ci = mean_ci(&success, boot)
                .map_or("–".to_owned(), |e| format!("[{:.1}, {:.1}]", e.lo, e.hi));
            (format!("{m:.1} ± {s:.1}"), ci)
        };
        let mean_cell = |v: &[f64], digits: usize| {
            if v.is_empty() {
                "–".to_owned()
            } else {
                let (m, s) = mean_std(v);
                format!("{m:.digits$} ± {s:.digits$}")
            }
        };
        let _ = writeln!(
            t,
            "| {} | {} ({}) | {rollouts} | {cell} | {ci} | {} | {} | crto, these runs |",
            g.key.label(),
            g.runs.len(),
            configurations.len(),
            mean_cell(&collisions, 1),
            mean_cell(&paths, 3),
        );
    }
    for (method, mean, std, source) in QUOTED {
        let _ = writeln!(
            t,
            "| {method} | 10 (10) | 100 | {mean:.1} ± {std} | – | – | – | {source} |"
        );
    }
    t.push_str(
        "\nsuccess: `success_any` of the final controller's evaluation rollouts (the TCP within 0.05 m of the goal at some step, and no arm contact with the shelf or the table at any step), per run; then mean ± sample std over the runs (table1.toml runs one per configuration, as the paper's ± is over its ten configurations) and the 95 % percentile-bootstrap CI of the mean. collision rate: the share of those rollouts in which the arm touched the shelf or the table. The quoted rows come from the paper (MPD's setup: a Panda in Panda-gym/PyBullet, other configurations), not from runs of crto: read them as context, not as a same-setup comparison.\n",
    );
    Some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_std_is_the_sample_std() {
        let (m, s) = mean_std(&[100.0, 100.0, 70.0, 90.0]);
        assert!((m - 90.0).abs() < 1e-12);
        // Σ (x - m)² = 100 + 100 + 400 + 0 = 600; / 3 = 200.
        assert!((s - 200f64.sqrt()).abs() < 1e-12);
        assert_eq!(mean_std(&[42.0]), (42.0, 0.0));
    }
}
