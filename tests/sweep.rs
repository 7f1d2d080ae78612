//! `crto sweep`: grid expansion, ids, `--list`, shards, a real sweep with a
//! restart, and the errors for bad input.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crto::sweep::experiment::Experiment;
use crto::sweep::grid::{self, Axis};
use crto::sweep::{self as sweep, IndexLine};

mod common;
use common::{crto, sweep_index as index, sweep_run_dir as run_dir};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn output(cmd: &mut Command) -> Output {
    cmd.output().unwrap()
}

/// The `crto run` lines of `crto sweep ARGS --list`; fails unless it exits 0.
///
/// Without `--out` in `args` the sweep lists into an empty temporary
/// folder, so runs a developer completed under runs/sweeps are not skipped.
fn list(args: &[&str]) -> Vec<String> {
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = crto();
    cmd.arg("sweep").args(args).arg("--list");
    if !args.contains(&"--out") {
        cmd.arg("--out").arg(tmp.path());
    }
    let out = output(&mut cmd);
    assert!(
        out.status.success(),
        "crto sweep {args:?} --list: {}",
        text(&out.stderr)
    );
    let lines: Vec<String> = text(&out.stdout).lines().map(str::to_string).collect();
    for line in &lines {
        assert!(
            line.starts_with(env!("CARGO_BIN_EXE_crto")) && line.contains(" run "),
            "not a crto run command: {line}"
        );
    }
    lines
}

fn axis(key: &str, values: &[&str]) -> Axis {
    Axis {
        key: key.into(),
        values: values.iter().map(|v| v.to_string()).collect(),
    }
}

#[test]
fn the_product_has_every_point_once_first_key_slowest() {
    let axes = [
        axis("seed", &["1", "2", "3"]),
        axis("lqr.prior_ratio", &["0.0", "0.5"]),
    ];
    let points = grid::product(&axes);
    assert_eq!(points.len(), 6);
    let labels: Vec<String> = points.iter().map(|p| grid::run_id("wf", p)).collect();
    assert_eq!(
        labels,
        [
            "wf/seed=1,lqr.prior_ratio=0.0",
            "wf/seed=1,lqr.prior_ratio=0.5",
            "wf/seed=2,lqr.prior_ratio=0.0",
            "wf/seed=2,lqr.prior_ratio=0.5",
            "wf/seed=3,lqr.prior_ratio=0.0",
            "wf/seed=3,lqr.prior_ratio=0.5",
        ]
    );
    assert_eq!(labels.iter().collect::<HashSet<_>>().len(), 6);
    // No axes: one run without overrides.
    assert_eq!(grid::product(&[]), vec![Vec::new()]);
    assert_eq!(grid::run_id("wf", &[]), "wf");
}

#[test]
fn set_values_split_on_top_level_commas_only() {
    let a = grid::parse_set("seed=1,2,3").unwrap();
    assert_eq!(a.key, "seed");
    assert_eq!(a.values, ["1", "2", "3"]);
    let a = grid::parse_set("x=[1, 2],[3,4]").unwrap();
    assert_eq!(a.values, ["[1, 2]", "[3,4]"]);
    let a = grid::parse_set("llm.model=\"a,b\",'c,d',gpt-4o").unwrap();
    assert_eq!(a.values, ["\"a,b\"", "'c,d'", "gpt-4o"]);
    let a = grid::parse_set("t={ a = 1, b = 2 }").unwrap();
    assert_eq!(a.values, ["{ a = 1, b = 2 }"]);
    assert!(grid::parse_set("seed=1,,2").is_err());
    assert!(grid::parse_set("seed").is_err());
}

#[test]
fn ids_are_stable_readable_folder_names() {
    let p = grid::product(&[axis("llm.model", &["\"gpt-4o\"", "\"a/b c\""])]);
    assert_eq!(
        grid::run_id("button-press-crto", &p[0]),
        "button-press-crto/llm.model=gpt-4o"
    );
    assert_eq!(
        grid::run_id("button-press-crto", &p[1]),
        "button-press-crto/llm.model=a_b_c"
    );
}

#[test]
fn fig4_expands_to_60_runs_lgc_first_then_seed_order() {
    let exp = Experiment::read(&repo("workflows/experiments/fig4.toml")).unwrap();
    let plan = sweep::plan(&exp, &[], None).unwrap();
    assert_eq!(plan.name, "fig4");
    assert_eq!(plan.runs.len(), 60);
    // The evaluation seeds, LGC's 30 network-free runs before CRTO's.
    assert_eq!(plan.runs[0].id, "button-press-lgc/seed=101");
    assert_eq!(plan.runs[11].id, "drawer-close-lgc/seed=102");
    assert_eq!(plan.runs[30].id, "button-press-crto/seed=101");
    assert_eq!(plan.runs[59].id, "drawer-close-crto/seed=110");
    assert!(
        plan.runs[31]
            .dir
            .ends_with("runs/sweeps/fig4/button-press-crto/seed=102")
    );
    let ids: HashSet<&str> = plan.runs.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids.len(), 60);
    for (i, run) in plan.runs.iter().enumerate() {
        assert_eq!(run.index, i);
        assert!(run.workflow.is_file(), "{}", run.workflow.display());
    }
    // Expanding again gives the same runs.
    assert_eq!(sweep::plan(&exp, &[], None).unwrap().runs, plan.runs);
}

#[test]
fn command_line_sets_replace_extend_or_fix_the_grid() {
    let exp = Experiment::read(&repo("workflows/experiments/fig5.toml")).unwrap();
    // A grid key: its values replaced, still in the id.
    let plan = sweep::plan(&exp, &["seed=2".into()], None).unwrap();
    assert_eq!(plan.runs.len(), 5);
    assert_eq!(
        plan.runs[1].id,
        "button-press-crto/lqr.prior_ratio=0.25,seed=2"
    );
    // Another key with several values: swept too, last.
    let plan = sweep::plan(&exp, &["lqr.iterations=1,2".into()], None).unwrap();
    assert_eq!(plan.runs.len(), 100);
    assert_eq!(
        plan.runs[1].id,
        "button-press-crto/lqr.prior_ratio=0.0,seed=101,lqr.iterations=2"
    );
    // One value: a fixed override, in every run's --set but not in its id.
    let plan = sweep::plan(&exp, &["llm.provider=\"feedback\"".into()], None).unwrap();
    assert_eq!(plan.runs.len(), 50);
    assert_eq!(
        plan.runs[0].id,
        "button-press-crto/lqr.prior_ratio=0.0,seed=101"
    );
    assert_eq!(
        plan.runs[0].overrides,
        [
            "llm.provider=\"feedback\"",
            "lqr.prior_ratio=0.0",
            "seed=101"
        ]
    );
}

#[test]
fn every_shipped_experiment_lists_its_runs() {
    let expected = [
        ("fig4.toml", 60),
        ("fig4-providers.toml", 120),
        ("fig4-control.toml", 30),
        ("fig5.toml", 50),
        ("fig5-weight.toml", 30),
        ("ablation.toml", 60),
        ("ablation-lgc.toml", 15),
        ("ablation-weight.toml", 15),
        ("ablation-h60.toml", 5),
        ("table1.toml", 30),
        ("table1-tuning.toml", 120),
        ("table1-crto-tuning.toml", 60),
        ("metaworld-scenes.toml", 60),
    ];
    // metaworld-scenes names Meta-World's own scene files.
    common::metaworld_assets();
    let mut seen = 0;
    for entry in std::fs::read_dir(repo("workflows/experiments")).unwrap() {
        let path = entry.unwrap().path();
        // Folders hold the workflows an experiment file names (table1/).
        if path.is_dir() {
            continue;
        }
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let lines = list(&[path.to_str().unwrap()]);
        if let Some((_, n)) = expected.iter().find(|(f, _)| *f == name) {
            assert_eq!(lines.len(), *n, "{name}");
            seen += 1;
        } else {
            assert!(!lines.is_empty(), "{name}");
        }
        assert_eq!(lines.iter().collect::<HashSet<_>>().len(), lines.len());
    }
    assert_eq!(seen, expected.len());
    // The network-free variant validates too.
    let lines = list(&[
        "workflows/experiments/fig4.toml",
        "--set",
        "llm.provider=\"oracle\"",
    ]);
    assert_eq!(lines.len(), 60);
    assert!(lines[1].contains("--set 'llm.provider=\"oracle\"' --set seed=102 --out "));
    assert!(
        lines[1].ends_with("/button-press-lgc/seed=102"),
        "{}",
        lines[1]
    );
}

#[test]
fn shards_cover_every_run_exactly_once() {
    let file = "workflows/experiments/fig4.toml";
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let all = list(&[file, "--out", out]);
    assert_eq!(all.len(), 60);
    for n in 1..=4 {
        let mut union: Vec<String> = Vec::new();
        for i in 1..=n {
            let shard = format!("{i}/{n}");
            let part = list(&[file, "--shard", &shard, "--out", out]);
            // Shard i holds runs i-1, i-1+n, ... of the whole list.
            let expected: Vec<String> = all.iter().skip(i - 1).step_by(n).cloned().collect();
            assert_eq!(part, expected, "--shard {shard}");
            union.extend(part);
        }
        assert_eq!(union.len(), all.len(), "N = {n}: duplicates or gaps");
        let set: HashSet<&String> = union.iter().collect();
        assert_eq!(set, all.iter().collect::<HashSet<_>>(), "N = {n}");
    }
}

#[test]
fn a_restarted_sweep_runs_only_what_is_not_completed() {
    let out = tempfile::tempdir().unwrap();
    let sweep = |jobs: &str| {
        output(
            crto()
                .args(["sweep", "workflows/button-press-lgc.toml"])
                .args(["--set", "lqr.iterations=1", "--set", "task.horizon=20"])
                .args(["--set", "seed=1,2,3", "--jobs", jobs, "--out"])
                .arg(out.path()),
        )
    };
    let first = sweep("2");
    let stderr = text(&first.stderr);
    assert!(first.status.success(), "{stderr}");
    assert!(first.stdout.is_empty());
    assert!(stderr.contains("3 ran, 0 skipped, 0 failed"), "{stderr}");
    let lines = index(out.path());
    assert_eq!(lines.len(), 3);
    let mut ids: Vec<&str> = lines.iter().map(|l| l.id.as_str()).collect();
    ids.sort();
    assert_eq!(
        ids,
        [
            "button-press-lgc/seed=1",
            "button-press-lgc/seed=2",
            "button-press-lgc/seed=3"
        ]
    );
    assert!(
        lines
            .iter()
            .all(|l| l.outcome == "completed" && l.action == "run")
    );
    let folder = |seed: u32| out.path().join(format!("button-press-lgc/seed={seed}"));
    for seed in 1..=3 {
        let log = std::fs::read_to_string(folder(seed).join("sweep.log")).unwrap();
        assert!(log.contains("completed after 1/1 iterations"), "{log}");
        assert!(
            log.contains("--set run.threads=1"),
            "2 jobs on 2 cores: {log}"
        );
    }

    // Seed 2 "killed" after its checkpoint (a killed run's summary says
    // running): resumed. Seed 3 killed before any checkpoint: started again.
    let dir2 = run_dir(&folder(2));
    let summary = dir2.join("summary.json");
    let killed = std::fs::read_to_string(&summary)
        .unwrap()
        .replace("\"completed\"", "\"running\"");
    std::fs::write(&summary, killed).unwrap();
    let dir3 = run_dir(&folder(3));
    std::fs::remove_file(dir3.join("summary.json")).unwrap();
    for e in std::fs::read_dir(dir3.join("checkpoint")).unwrap() {
        std::fs::remove_file(e.unwrap().path()).unwrap();
    }
    let listed = list(&[
        "workflows/button-press-lgc.toml",
        "--set",
        "lqr.iterations=1",
        "--set",
        "task.horizon=20",
        "--set",
        "seed=1,2,3",
        "--out",
        out.path().to_str().unwrap(),
    ]);
    assert_eq!(listed.len(), 2, "{listed:?}");
    assert!(
        listed[0].contains(&format!("run --resume {}", dir2.display())),
        "{listed:?}"
    );
    assert!(listed[1].contains("--set seed=3 --out"), "{listed:?}");

    let second = sweep("1");
    let stderr = text(&second.stderr);
    assert!(second.status.success(), "{stderr}");
    assert!(
        stderr.contains("skip     button-press-lgc/seed=1"),
        "{stderr}"
    );
    assert!(
        stderr.contains("resume   button-press-lgc/seed=2"),
        "{stderr}"
    );
    assert!(
        stderr.contains("restart  button-press-lgc/seed=3"),
        "{stderr}"
    );
    assert!(stderr.contains("2 ran, 1 skipped, 0 failed"), "{stderr}");
    let lines = index(out.path());
    let new: Vec<(&str, &str, &str)> = lines[3..]
        .iter()
        .map(|l| (l.id.as_str(), l.action.as_str(), l.outcome.as_str()))
        .collect();
    assert_eq!(
        new,
        [
            ("button-press-lgc/seed=1", "skip", "completed"),
            ("button-press-lgc/seed=2", "resume", "completed"),
            ("button-press-lgc/seed=3", "restart", "completed"),
        ]
    );
    assert_eq!(lines[4].run_dir.as_deref(), Some(dir2.to_str().unwrap()));

    // Everything completed: nothing runs.
    let third = sweep("1");
    let stderr = text(&third.stderr);
    assert!(third.status.success(), "{stderr}");
    assert!(stderr.contains("0 ran, 3 skipped, 0 failed"), "{stderr}");
    assert!(!stderr.contains("start "), "{stderr}");

    // A shard appends to its own index: runs 0 and 2 of 3 for shard 1/2.
    let shard = output(
        crto()
            .args(["sweep", "workflows/button-press-lgc.toml"])
            .args(["--set", "lqr.iterations=1", "--set", "task.horizon=20"])
            .args(["--set", "seed=1,2,3", "--shard", "1/2", "--out"])
            .arg(out.path()),
    );
    assert!(shard.status.success(), "{}", text(&shard.stderr));
    let lines: Vec<IndexLine> =
        std::fs::read_to_string(out.path().join("index-shard-1-of-2.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
    let ids: Vec<(usize, &str)> = lines.iter().map(|l| (l.index, l.action.as_str())).collect();
    assert_eq!(ids, [(0, "skip"), (2, "skip")]);
    assert_eq!(
        index(out.path()).len(),
        9,
        "the unsharded index is untouched"
    );

    // Other fixed overrides do not reuse these folders.
    let other = output(
        crto()
            .args(["sweep", "workflows/button-press-lgc.toml"])
            .args(["--set", "lqr.iterations=2", "--set", "seed=1,2,3", "--out"])
            .arg(out.path()),
    );
    assert_eq!(other.status.code(), Some(2));
    assert!(text(&other.stderr).contains("give the sweep another --out"));
    // Another thread count does not change results: the folders are reused.
    let threads = output(
        crto()
            .args(["sweep", "workflows/button-press-lgc.toml"])
            .args(["--set", "lqr.iterations=1", "--set", "task.horizon=20"])
            .args(["--set", "seed=1,2,3", "--set", "run.threads=2", "--out"])
            .arg(out.path()),
    );
    assert!(
        text(&threads.stderr).contains("0 ran, 3 skipped"),
        "{}",
        text(&threads.stderr)
    );
}

#[test]
fn a_failed_run_does_not_end_the_sweep() {
    let out = tempfile::tempdir().unwrap();
    // openai at a closed port fails in the LLM phase; scripted completes.
    let result = output(
        crto()
            .args(["sweep", "workflows/button-press-crto.toml"])
            .args(["--set", "lqr.iterations=1", "--set", "task.horizon=30"])
            .args(["--set", "llm.steps=5", "--set", "llm.retries=0"])
            .args(["--set", "llm.base_url=\"http://127.0.0.1:9/v1\""])
            .args(["--set", "llm.provider=openai,scripted", "--out"])
            .arg(out.path()),
    );
    let stderr = text(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("1 ran, 0 skipped, 1 failed"), "{stderr}");
    assert!(
        stderr.contains("button-press-crto/llm.provider=openai"),
        "{stderr}"
    );
    let lines = index(out.path());
    let outcomes: Vec<(&str, &str)> = lines
        .iter()
        .map(|l| (l.id.as_str(), l.outcome.as_str()))
        .collect();
    assert_eq!(
        outcomes,
        [
            ("button-press-crto/llm.provider=openai", "failed"),
            ("button-press-crto/llm.provider=scripted", "completed"),
        ]
    );
    let log = std::fs::read_to_string(
        out.path()
            .join("button-press-crto/llm.provider=openai/sweep.log"),
    )
    .unwrap();
    assert!(log.contains("LLM"), "{log}");
}

fn assert_usage_error(args: &[&str], needles: &[&str]) {
    let out = output(crto().arg("sweep").args(args));
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(out.stdout.is_empty(), "{args:?}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{args:?}: no {needle:?} in {stderr}"
        );
    }
}

#[test]
fn bad_input_is_a_usage_error_naming_the_problem() {
    let wf = "workflows/button-press-lgc.toml";
    assert_usage_error(
        &[wf, "--shard", "0/3"],
        &["--shard 0/3", "between 1 and N (3)"],
    );
    assert_usage_error(
        &[wf, "--shard", "5/4"],
        &["--shard 5/4", "between 1 and N (4)"],
    );
    assert_usage_error(&[wf, "--shard", "two"], &["--shard two", "I/N"]);
    assert_usage_error(
        &[wf, "--set", "lqr.iteratons=1,2", "--list"],
        &[
            "lqr.iteratons",
            "did you mean `iterations`",
            "no run was started",
        ],
    );

    let dir = tempfile::tempdir().unwrap();
    let lgc = repo("workflows/button-press-lgc.toml");
    let write = |name: &str, body: &str| {
        let path = dir.path().join(name);
        std::fs::write(
            &path,
            format!("workflows = [{:?}]\n{body}", lgc.display().to_string()),
        )
        .unwrap();
        path.display().to_string()
    };
    let file = write("typo.toml", "[gird]\nseed = [1, 2]\n");
    assert_usage_error(
        &[&file, "--list"],
        &["typo.toml", "unknown key `gird`", "did you mean `grid`"],
    );
    let file = write("scalar.toml", "[grid]\nseed = 1\n");
    assert_usage_error(&[&file, "--list"], &["scalar.toml", "grid.seed", "[set]"]);
    let file = write("empty.toml", "[grid]\nseed = []\n");
    assert_usage_error(&[&file, "--list"], &["empty.toml", "grid.seed", "empty"]);
    let path = dir.path().join("missing.toml");
    std::fs::write(&path, "workflows = [\"nope.toml\"]\n").unwrap();
    assert_usage_error(
        &[path.to_str().unwrap(), "--list"],
        &["missing.toml", "workflows[0]", "nope.toml"],
    );
    // An experiment's own [set] key that no workflow has.
    let file = write("badset.toml", "[set]\n\"lqr.bogus\" = 1\n");
    assert_usage_error(&[&file, "--list"], &["lqr.bogus", "unknown key"]);
    // A good experiment file in the same folder lists its runs.
    let file = write(
        "ok.toml",
        "name = \"tiny\"\n[grid]\nseed = [1, 2]\n[set]\n\"lqr.iterations\" = 1\n",
    );
    let lines = list(&[&file]);
    assert_eq!(lines.len(), 2);
    assert!(
        lines[0].contains("--set lqr.iterations=1 --set seed=1 --out ")
            && lines[0].ends_with("/button-press-lgc/seed=1"),
        "{lines:?}"
    );
}
