//! `crto compare` end to end: real short runs of the binary (finished,
//! killed with SIGKILL, cut short by hand) and run directories of known
//! values made from them, then the figure and the table with its
//! statistics: grouping, the refusal to pool unlike runs, and the means,
//! CIs and paired differences against a hand computation.

use std::path::Path;

use crto::report::compare::{FIGURE_STEM, TABLE_FILE};
use serde_json::Value;

mod common;
use common::crto;

#[path = "common/runs.rs"]
mod runs_common;
use runs_common::*;

#[test]
fn compare_of_one_run_counts_in_the_singular() {
    let out = tempfile::tempdir().unwrap();
    assert_ok(
        crto()
            .arg("compare")
            .arg(&runs().crto)
            .arg("--out")
            .arg(out.path()),
    );
    let svg = read(&out.path().join(format!("{FIGURE_STEM}.svg")));
    assert!(
        svg.contains("crto compare: 1 run, 1 group, 1 task"),
        "{svg}"
    );
}

/// The first table's data rows, cells trimmed.
fn rows(table: &str) -> Vec<Vec<String>> {
    table
        .lines()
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
fn compare_groups_good_and_partial_runs_and_warns_about_the_rest() {
    let r = runs();
    let out = tempfile::tempdir().unwrap();
    let missing = r.root.join("no-such-run");
    let not_a_run = tempfile::tempdir().unwrap();
    let cut = tempfile::tempdir().unwrap();
    truncated_copy(&r.lgc[1], cut.path());
    // The killed run was set up for 10 iterations, the others for 2:
    // --by lqr.iterations keeps them apart.
    let result = assert_ok(
        crto()
            .arg("compare")
            .arg(&r.root) // the finished runs and (below killed/) the killed one
            .arg(&missing)
            .arg(not_a_run.path())
            .arg(cut.path())
            .args(["--by", "lqr.iterations", "--out"])
            .arg(out.path()),
    );
    let stderr = String::from_utf8_lossy(&result.stderr);
    let warnings = bad_path_warnings(&stderr, &missing, not_a_run.path());
    assert_eq!(warnings.len(), 2, "{stderr}");

    let table = String::from_utf8(result.stdout).unwrap();
    assert_eq!(read(&out.path().join(TABLE_FILE)), table);
    let rows = rows(&table);
    let summary: Vec<(&str, &str, &str, &str, &str)> = rows
        .iter()
        .map(|r| {
            (
                r[0].as_str(),
                r[1].as_str(),
                r[2].as_str(),
                r[3].as_str(),
                r[4].as_str(),
            )
        })
        .collect();
    // LGC: seeds 1 and 2 and the cut copy of seed 2 (partial, left out of
    // the statistics), and apart the killed seed 3.
    assert_eq!(
        summary,
        [
            ("button-press", "lcct iterations=2", "1", "0", "1"),
            ("button-press", "lgc iterations=2", "3", "1", "2"),
            ("button-press", "lgc iterations=10", "1", "1", "0"),
            ("button-press", "crto iterations=2", "1", "0", "1"),
        ],
        "{table}"
    );
    assert_eq!(rows[0][9], "– (no iterations)");
    let to_target = &rows[1][9];
    assert!(to_target.contains("/2 reached)"), "{to_target}");
    // Both partial runs are listed under the table.
    assert!(table.contains(&r.killed.display().to_string()), "{table}");
    assert!(table.contains(&cut.path().display().to_string()), "{table}");
    // CRTO is paired with the LGC group of its own iteration count.
    let paired = paired_rows(&table);
    assert_eq!(paired.len(), 1, "{table}");
    assert_eq!(
        &paired[0][1..4],
        [
            "crto iterations=2",
            "lgc iterations=2",
            "1 (unpaired: seed 2 only in lgc iterations=2)"
        ],
        "{table}"
    );

    let png = out.path().join(format!("{FIGURE_STEM}.png"));
    let (w, h) = png_size(&png);
    // One task: one row of three panels.
    assert!(w > h && w >= 3 * 300, "{w}x{h}");
    let svg = read(&out.path().join(format!("{FIGURE_STEM}.svg")));
    assert!(svg.contains("<svg"));
    assert!(svg.contains("button-press: success_any"), "{svg}");
    assert!(
        svg.contains("2 of them partial"),
        "the title counts the partial runs"
    );
    // The bands are CIs and the legend says over how many seeds.
    assert!(svg.contains("mean and 95 % bootstrap CI over the runs"));
    assert!(svg.contains("lgc iterations=2 (mean and 95 % CI over 3 runs)"));
    assert!(svg.contains("grey strip at x = 0: row 0, the batch before any update"));
}

/// The paired differences' data rows.
fn paired_rows(table: &str) -> Vec<Vec<String>> {
    let from = table.find("| task | group | baseline |").unwrap();
    rows(&table[from..])
}

/// Copies a run directory's files into `to` and rewrites its
/// `workflow.toml` with `edit`.
fn edited_copy(dir: &Path, to: &Path, edit: impl FnOnce(&mut toml::Table)) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
        }
    }
    let mut workflow: toml::Table = read(&to.join("workflow.toml")).parse().unwrap();
    edit(&mut workflow);
    std::fs::write(to.join("workflow.toml"), workflow.to_string()).unwrap();
}

/// Sets `section.key` in a workflow table.
fn set(workflow: &mut toml::Table, section: &str, key: &str, value: toml::Value) {
    workflow[section]
        .as_table_mut()
        .unwrap()
        .insert(key.to_owned(), value);
}

#[test]
fn compare_refuses_runs_that_differ_in_a_result_affecting_key_unless_by_names_it() {
    let r = runs();
    let other = tempfile::tempdir().unwrap();
    edited_copy(&r.lgc[1], other.path(), |w| {
        set(w, "lqr", "kl_step", toml::Value::Float(0.5));
    });
    let out = tempfile::tempdir().unwrap();
    let result = output(
        crto()
            .arg("compare")
            .arg(&r.lgc[0])
            .arg(other.path())
            .arg("--out")
            .arg(out.path()),
    );
    assert_eq!(result.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&result.stderr);
    let error = stderr.trim();
    assert_eq!(error.lines().count(), 1, "{stderr}");
    for part in [
        "lqr.kl_step",
        "0.2 in",
        "0.5 in",
        &r.lgc[0].display().to_string(),
        &other.path().display().to_string(),
        "--by lqr.kl_step",
    ] {
        assert!(error.contains(part), "{part} not in {stderr}");
    }
    assert!(!out.path().join(TABLE_FILE).exists());

    let result = assert_ok(
        crto()
            .arg("compare")
            .arg(&r.lgc[0])
            .arg(other.path())
            .args(["--by", "lqr.kl_step", "--out"])
            .arg(out.path()),
    );
    let table = String::from_utf8(result.stdout).unwrap();
    let groups: Vec<String> = rows(&table).iter().map(|r| r[1].clone()).collect();
    assert_eq!(groups, ["lgc kl_step=0.2", "lgc kl_step=0.5"], "{table}");
}

#[test]
fn compare_pools_lgc_runs_that_differ_only_in_llm_keys() {
    let r = runs();
    let other = tempfile::tempdir().unwrap();
    edited_copy(&r.lgc[1], other.path(), |w| {
        set(
            w,
            "llm",
            "model",
            toml::Value::String("another-model".into()),
        );
        set(w, "llm", "temperature", toml::Value::Float(0.9));
        set(w, "run", "threads", toml::Value::Integer(7));
    });
    let out = tempfile::tempdir().unwrap();
    let result = assert_ok(
        crto()
            .arg("compare")
            .arg(&r.lgc[0])
            .arg(other.path())
            .arg("--out")
            .arg(out.path()),
    );
    let table = String::from_utf8(result.stdout).unwrap();
    let rows = rows(&table);
    assert_eq!(rows.len(), 1, "{table}");
    assert_eq!(&rows[0][1..3], ["lgc", "2"], "{table}");
}

/// A run directory of known values made from a real run's `workflow.toml`
/// and the start and end lines of its `events.jsonl`: `method`, `seed`,
/// and rows 0..=2 of `iterations.csv` with these `success_any` values
/// (`success_last` the same, `goal_dist_last` = `goal`).
fn fixture_run(dir: &Path, method: &str, seed: u64, success: [f64; 3], goal: [f64; 3]) {
    let real = &runs().lgc[0];
    edited_copy(real, dir, |w| {
        w.insert("method".into(), toml::Value::String(method.into()));
        w.insert("seed".into(), toml::Value::Integer(seed as i64));
        set(w, "lqr", "iterations", toml::Value::Integer(2));
    });
    for file in ["timings.csv", "summary.json", "controller.json"] {
        let _ = std::fs::remove_file(dir.join(file));
    }
    let events: Vec<String> = read(&real.join("events.jsonl"))
        .lines()
        .filter_map(|l| {
            let mut e: Value = serde_json::from_str(l).ok()?;
            let kind = e["event"]["type"].as_str()?.to_owned();
            (kind == "run_started" || kind == "run_finished").then(|| {
                e["event"]["seed"] = seed.into();
                e.to_string()
            })
        })
        .collect();
    assert_eq!(events.len(), 2, "{}", real.display());
    std::fs::write(dir.join("events.jsonl"), events.join("\n") + "\n").unwrap();
    let mut csv = crto::runner::IterationMetrics::CSV_HEADER.join(",") + "\n";
    for k in 0..3 {
        let (s, g) = (success[k], goal[k]);
        csv += &format!("{k},{s},{s},{g},{g},0.1,0.1,-1,-1,1,1,1,1,0,0.5\n");
    }
    std::fs::write(dir.join("iterations.csv"), csv).unwrap();
}

#[test]
fn compare_table_matches_a_hand_computation_on_runs_of_known_values() {
    let root = tempfile::tempdir().unwrap();
    // (method, seed, success_any at rows 0..=2, goal_dist_last).
    let fixtures = [
        ("lgc", 1, [0.0, 0.4, 1.0], [0.2, 0.1, 0.01]), // AUC 0.7, 2 updates
        ("lgc", 2, [0.0, 0.2, 0.6], [0.2, 0.1, 0.03]), // AUC 0.4, never: 3
        ("crto", 1, [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]), // AUC 1.0, 1 update
        ("crto", 2, [1.0, 0.8, 1.0], [0.0, 0.0, 0.0]), // AUC 0.9, 2 updates
    ];
    for (method, seed, success, goal) in fixtures {
        let dir = root.path().join(format!("{method}-s{seed}"));
        std::fs::create_dir(&dir).unwrap();
        fixture_run(&dir, method, seed, success, goal);
    }
    let out = tempfile::tempdir().unwrap();
    let result = assert_ok(
        crto()
            .arg("compare")
            .arg(root.path())
            .arg("--out")
            .arg(out.path()),
    );
    let table = String::from_utf8(result.stdout).unwrap();
    // Two values x <= y: the bootstrap's resample means are x, (x+y)/2 and
    // y with probabilities 1/4, 1/2, 1/4, so its 95 % interval is [x, y].
    let rows = rows(&table);
    assert_eq!(
        rows[0],
        [
            "button-press",
            "lgc",
            "2",
            "0",
            "2",
            "0.800 [0.600, 1.000]",
            "0.800 [0.600, 1.000]",
            "0.0200 [0.0100, 0.0300]",
            "0.550 [0.400, 0.700]",
            "2.00 [2.00, 2.00] (1/2 reached)",
            "2.50 [2.00, 3.00]",
        ],
        "{table}"
    );
    assert_eq!(
        &rows[1][8..],
        [
            "0.950 [0.900, 1.000]",
            "1.50 [1.00, 2.00] (2/2 reached)",
            "1.50 [1.00, 2.00]"
        ],
        "{table}"
    );
    // Per seed crto - lgc: updates 1 - 2 and 2 - 3, AUC 0.3 and 0.5.
    assert_eq!(
        paired_rows(&table),
        [[
            "button-press",
            "crto",
            "lgc",
            "2",
            "-1.000 [-1.000, -1.000]",
            "0.400 [0.300, 0.500]",
            "fewer updates (CI excludes 0); higher AUC (CI excludes 0)",
        ]],
        "{table}"
    );
    // The legend defines every column, one line each.
    for column in ["- n:", "- AUC success_any:", "- updates, never = N+1:"] {
        assert!(table.contains(column), "{column} not in {table}");
    }
}

#[test]
fn compare_by_a_workflow_key_splits_the_groups() {
    let r = runs();
    let out = tempfile::tempdir().unwrap();
    let result = assert_ok(
        crto()
            .arg("compare")
            .args(&r.lgc)
            .arg(&r.crto)
            .args(["--by", "seed", "--out"])
            .arg(out.path()),
    );
    let table = String::from_utf8(result.stdout).unwrap();
    let groups: Vec<String> = rows(&table).iter().map(|r| r[1].clone()).collect();
    assert_eq!(
        groups,
        ["lgc seed=1", "lgc seed=2", "crto seed=1"],
        "{table}"
    );

    let result = output(
        crto()
            .arg("compare")
            .arg(&r.crto)
            .args(["--by", "lqr.no_such_key", "--out"])
            .arg(out.path()),
    );
    assert_eq!(result.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&result.stderr).contains("--by lqr.no_such_key"));
}
