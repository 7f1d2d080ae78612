//! `crto run` end to end: the real binary, real MuJoCo, the shipped
//! workflows; determinism, kill -9 and resume, Ctrl-C.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

mod common;
use common::{crto, only_run_dir as run_dir, run_until_iteration};

/// Runs a command to completion; on failure shows what it printed.
fn assert_runs(cmd: &mut Command) {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{:?} failed ({}):\n{}",
        cmd,
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

fn workflow(name: &str) -> String {
    format!("workflows/{name}.toml")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every file of a run directory parses: JSONL line by line, CSV rows of
/// the header's width, JSON files whole.
fn assert_run_dir_parses(dir: &Path) {
    for file in ["events.jsonl", "memory.jsonl"] {
        for (i, line) in read(&dir.join(file)).lines().enumerate() {
            serde_json::from_str::<Value>(line)
                .unwrap_or_else(|e| panic!("{file} line {}: {e}: {line:.80}", i + 1));
        }
    }
    for file in ["iterations.csv", "timings.csv"] {
        let text = read(&dir.join(file));
        let mut lines = text.lines();
        let width = lines.next().expect("a header").split(',').count();
        for line in lines {
            assert_eq!(line.split(',').count(), width, "{file}: {line}");
            for field in line.split(',') {
                field
                    .parse::<f64>()
                    .unwrap_or_else(|e| panic!("{file}: {field}: {e}"));
            }
        }
    }
    for file in ["summary.json", "controller.json"] {
        let path = dir.join(file);
        if path.exists() {
            serde_json::from_str::<Value>(&read(&path)).unwrap_or_else(|e| panic!("{file}: {e}"));
        }
    }
    for entry in std::fs::read_dir(dir.join("checkpoint")).unwrap() {
        let path = entry.unwrap().path();
        let bytes = std::fs::read(&path).unwrap();
        crto::runner::checkpoint::decode::<crto::runner::lgc_phase::Checkpoint>(&path, &bytes)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
    toml::from_str::<toml::Value>(&read(&dir.join("workflow.toml"))).expect("workflow.toml parses");
}

#[test]
fn every_shipped_workflow_passes_check() {
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/workflows")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name == "base.toml" {
            continue; // a fragment the task files extend
        }
        if path.is_dir() {
            continue; // experiments/: checked by tests/sweep.rs
        }
        let out = crto().arg("check").arg(&path).output().unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(String::from_utf8_lossy(&out.stdout).starts_with("ok: "));
    }
}

#[test]
fn lgc_solves_button_press() {
    let out = tempfile::tempdir().unwrap();
    assert_runs(
        crto()
            .args([
                "run",
                &workflow("button-press-lgc"),
                "--headless",
                "--set",
                "lqr.iterations=6",
            ])
            .arg("--out")
            .arg(out.path()),
    );
    let dir = run_dir(out.path());
    let rows = crto::runner::RunFiles::new(&dir).iterations();
    for m in &rows {
        println!(
            "row {}: success any {:.2} last {:.2}, goalDist last {:.4}, reachDist last {:.4}",
            m.iteration, m.success_any, m.success_last, m.goal_dist_last, m.reach_dist_last
        );
    }
    // Rows 0 (before any update) to 6 (the final controller).
    let ks: Vec<usize> = rows.iter().map(|m| m.iteration).collect();
    assert_eq!(ks, (0..=6).collect::<Vec<_>>());
    let best = rows[1..].iter().map(|m| m.success_any).fold(0.0, f64::max);
    assert!(best >= 0.8, "best success_any after an update {best}");
    let summary: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    assert_eq!(summary["outcome"], "completed");
    assert_eq!(summary["iterations_completed"], 6);
    assert_run_dir_parses(&dir);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let run = |threads: usize| {
        let out = tempfile::tempdir().unwrap();
        assert_runs(
            crto()
                .args(["run", &workflow("drawer-close-lgc"), "--headless"])
                .args([
                    "--set",
                    "lqr.iterations=2",
                    "--set",
                    &format!("run.threads={threads}"),
                ])
                .arg("--out")
                .arg(out.path()),
        );
        let dir = run_dir(out.path());
        (
            read(&dir.join("iterations.csv")),
            read(&dir.join("controller.json")),
            out,
        )
    };
    let (csv1, controller1, _a) = run(1);
    let (csv2, controller2, _b) = run(2);
    assert_eq!(csv1.lines().count(), 4, "a header and rows 0, 1, 2");
    assert_eq!(csv1, csv2, "iterations.csv differs between 1 and 2 threads");
    assert!(
        controller1 == controller2,
        "controller.json differs between 1 and 2 threads"
    );
}

#[test]
fn a_killed_run_parses_and_resumes_to_the_same_controller() {
    let args = [
        "run",
        "workflows/window-close-lgc.toml",
        "--set",
        "lqr.iterations=3",
    ];
    // Uninterrupted.
    let whole = tempfile::tempdir().unwrap();
    assert_runs(
        crto()
            .args(args)
            .arg("--headless")
            .arg("--out")
            .arg(whole.path()),
    );
    let expected = read(&run_dir(whole.path()).join("controller.json"));

    // Killed (SIGKILL, no chance to clean up) after iteration 1, then resumed.
    let cut = tempfile::tempdir().unwrap();
    let mut child = run_until_iteration(&args, cut.path(), 1);
    child.kill().unwrap();
    child.wait().unwrap();
    let dir = run_dir(cut.path());
    assert_run_dir_parses(&dir);
    let summary: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    assert_eq!(
        summary["outcome"], "running",
        "a killed run cannot say more"
    );

    // --set of a result-affecting key is refused (exit 2) and changes
    // nothing; a result-neutral one is taken.
    let before = read(&dir.join("iterations.csv"));
    let summary_before = read(&dir.join("summary.json"));
    let refused = crto()
        .args(["run", "--headless", "--set", "seed=5", "--resume"])
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("changes seed from 1") && stderr.contains("to 5"),
        "{stderr}"
    );
    assert_eq!(read(&dir.join("iterations.csv")), before);
    assert_eq!(
        read(&dir.join("summary.json")),
        summary_before,
        "a refused resume leaves the summary alone"
    );
    assert_runs(
        crto()
            .args(["run", "--headless", "--set", "run.threads=1", "--resume"])
            .arg(&dir),
    );
    assert_run_dir_parses(&dir);
    let summary: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    assert_eq!(summary["outcome"], "completed");
    assert_eq!(summary["iterations_completed"], 3);
    let rows = read(&dir.join("iterations.csv"));
    assert_eq!(
        rows.lines().count(),
        5,
        "one header and rows 0 to 3:\n{rows}"
    );
    assert!(
        read(&dir.join("controller.json")) == expected,
        "the resumed run ends with another controller"
    );
    assert_eq!(rows, read(&run_dir(whole.path()).join("iterations.csv")));

    // Resuming the completed run changes nothing and says so.
    let events = read(&dir.join("events.jsonl"));
    let again = crto()
        .args(["run", "--headless", "--resume"])
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{stderr}");
    assert!(
        stderr.contains("is completed; nothing to resume"),
        "{stderr}"
    );
    assert_eq!(read(&dir.join("iterations.csv")), rows);
    assert_eq!(read(&dir.join("events.jsonl")), events);
}

#[test]
fn ctrl_c_stops_after_the_rollouts_in_flight() {
    let out = tempfile::tempdir().unwrap();
    let mut child = run_until_iteration(
        &[
            "run",
            "workflows/button-press-lgc.toml",
            "--set",
            "lqr.iterations=8",
        ],
        out.path(),
        1,
    );
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let dir = run_dir(out.path());
    assert_run_dir_parses(&dir);
    let summary: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    assert_eq!(summary["outcome"], "interrupted");
    let done = summary["iterations_completed"].as_u64().unwrap();
    assert!((1..8).contains(&done), "{done} iterations completed");
    let last: Value =
        serde_json::from_str(read(&dir.join("events.jsonl")).lines().last().unwrap()).unwrap();
    assert_eq!(last["event"]["type"], "run_finished");
}

#[test]
fn crto_with_the_scripted_provider_starts_from_the_experts_samples() {
    let out = tempfile::tempdir().unwrap();
    assert_runs(
        crto()
            .args(["run", &workflow("button-press-crto"), "--headless"])
            .args([
                "--set",
                "llm.provider=scripted",
                "--set",
                "lqr.iterations=3",
            ])
            .arg("--out")
            .arg(out.path()),
    );
    let dir = run_dir(out.path());
    assert_run_dir_parses(&dir);
    // The LLM phase: H = 20 steps through the text protocol, in memory and
    // in llm.jsonl, before the first iteration.
    let llm: Vec<Value> = read(&dir.join("llm.jsonl"))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(llm.len(), 20);
    assert!(
        llm.iter()
            .all(|r| r["provider"] == "oracle" && r["parse"]["result"] == "ok")
    );
    let memory = read(&dir.join("memory.jsonl"));
    assert_eq!(
        memory
            .lines()
            .filter(|l| l.contains("\"phase\":\"llm\""))
            .count(),
        20
    );
    // prior_ratio 1: every rollout of row 0 (drawn before any update)
    // replays the expert's 20 steps, so row 0 already succeeds.
    let rows = crto::runner::RunFiles::new(&dir).iterations();
    let ks: Vec<usize> = rows.iter().map(|m| m.iteration).collect();
    assert_eq!(ks, [0, 1, 2, 3]);
    assert!(rows[0].success_any >= 0.9, "row 0: {}", rows[0].success_any);
    // Row 0 is not counted: the updates to the target are the first row
    // k >= 1 at 0.9, and the best success is over rows k >= 1.
    let summary: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    let first = rows[1..]
        .iter()
        .find(|m| m.success_any >= 0.9)
        .map(|m| m.iteration as u64);
    assert_eq!(summary["updates_to_target"].as_u64(), first, "{summary}");
    assert_ne!(summary["updates_to_target"].as_u64(), Some(0), "{summary}");
    let best = rows[1..].iter().map(|m| m.success_any).fold(0.0, f64::max);
    assert_eq!(
        summary["best_success_any"].as_f64(),
        Some(best),
        "{summary}"
    );
    // The final values are row 3's, the final controller's rollouts.
    assert_eq!(
        summary["final_success_any"].as_f64(),
        Some(rows[3].success_any)
    );
    assert_eq!(
        summary["final_goal_dist_min"].as_f64(),
        Some(rows[3].goal_dist_min)
    );
}

/// A row 0 that is not yet solved, so that reaching 0.8 by row 2 takes the
/// LGC updates: button-press, LGC, seed 3, where row 0 (the initial
/// controller) solves none of its five rollouts. An update that kept the
/// old controller fails this test.
#[test]
fn the_updates_take_button_press_from_an_unsolved_row_0_to_0_8() {
    let out = tempfile::tempdir().unwrap();
    assert_runs(
        crto()
            .args(["run", &workflow("button-press-lgc"), "--headless"])
            .args(["--set", "lqr.iterations=2", "--set", "seed=3"])
            .arg("--out")
            .arg(out.path()),
    );
    let dir = run_dir(out.path());
    let rows = crto::runner::RunFiles::new(&dir).iterations();
    let any: Vec<f64> = rows.iter().map(|m| m.success_any).collect();
    assert_eq!(any.len(), 3, "rows 0, 1, 2: {any:?}");
    assert!(any[0] <= 0.4, "row 0 is not solved yet: {any:?}");
    assert!(
        any[1..].iter().any(|&r| r >= 0.8),
        "row 1 or 2 (after one or two updates) reaches 0.8: {any:?}"
    );
    // updates_to_target (0.9) is the first of rows 1, 2 at 0.9, if any.
    let summary: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    let first = rows[1..]
        .iter()
        .find(|m| m.success_any >= 0.9)
        .map(|m| m.iteration as u64);
    assert_eq!(summary["updates_to_target"].as_u64(), first, "{summary}");
}
