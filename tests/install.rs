//! An installed `crto`: the binary alone, copied into an empty folder (as
//! `cargo install` puts it on PATH, with no checkout beside it), makes a
//! project with `crto init`, checks and runs it, and runs the expert on the
//! scenes built into it.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The test's `crto` copied alone into a fresh empty folder.
fn installed() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let exe = bin.join("crto");
    std::fs::copy(env!("CARGO_BIN_EXE_crto"), &exe).unwrap();
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    (dir, exe)
}

fn run_in(exe: &Path, cwd: &Path, args: &[&str]) -> Output {
    let mut cmd = Command::new(exe);
    cmd.current_dir(cwd)
        .args(args)
        .env("TMPDIR", cwd.parent().unwrap());
    for (key, _) in std::env::vars() {
        if key.starts_with("CRTO_") {
            cmd.env_remove(key);
        }
    }
    // A binary copied a moment ago can be "busy" for an instant: another
    // test thread's fork may still hold the copy's file open until its exec.
    for _ in 0..100 {
        match cmd.output() {
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy => {
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            result => return result.unwrap(),
        }
    }
    panic!("{} stayed busy", exe.display());
}

fn ok(out: Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn init_writes_a_project_that_checks_for_every_task_and_method() {
    let (dir, exe) = installed();
    let work = dir.path().join("work");
    for task in crto::sim::TaskKind::ALL {
        for method in ["crto", "lgc", "lcct"] {
            let name = format!("{}-{method}-mine", task.name());
            let printed = ok(
                run_in(
                    &exe,
                    &work,
                    &["init", &name, "--task", task.name(), "--method", method],
                ),
                &name,
            );
            let file = work.join(&name).join(format!("{name}.toml"));
            assert!(
                printed.contains(&format!(
                    "crto check {}",
                    Path::new(&name).join(format!("{name}.toml")).display()
                )),
                "{printed}"
            );
            let text = std::fs::read_to_string(&file).unwrap();
            assert!(
                text.starts_with(&format!("# {name}: made by `crto init`")),
                "{text}"
            );
            assert!(text.contains(&format!("name = \"{name}\"")));
            assert!(
                !text.contains("../"),
                "paths point beside the file:\n{text}"
            );
            let checked = ok(
                run_in(&exe, &work, &["check", file.to_str().unwrap()]),
                &name,
            );
            assert!(
                checked.contains(&format!("({method} on {task}")),
                "{checked}"
            );
        }
    }
    // A folder that exists and holds something is left alone.
    let again = run_in(&exe, &work, &["init", "button-press-crto-mine"]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists and is not empty"));
    for (args, says) in [
        (vec!["init", "x", "--task", "pick-place"], "no such task"),
        (
            vec!["init", "x", "--method", "ppo"],
            "expected crto, lgc or lcct",
        ),
        (vec!["init", "a/b"], "without slashes"),
    ] {
        let out = run_in(&exe, &work, &args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(says),
            "{args:?}"
        );
    }
}

#[test]
fn the_installed_binary_runs_an_initialised_project_and_the_expert_from_an_empty_folder() {
    let (dir, exe) = installed();
    let work = dir.path().join("work");
    ok(
        run_in(
            &exe,
            &work,
            &["init", "mine", "--task", "drawer-close", "--method", "lgc"],
        ),
        "init",
    );
    ok(
        run_in(
            &exe,
            &work,
            &[
                "run",
                "mine/mine.toml",
                "--headless",
                "--set",
                "lqr.iterations=1",
                "--set",
                "task.horizon=40",
                "--out",
                "runs",
            ],
        ),
        "run",
    );
    let summary = std::fs::read_dir(work.join("runs/mine"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["outcome"], "completed");
    // No scenes/ here: the expert uses the scenes built into crto.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let lines = ok(
        run_in(
            &exe,
            &empty,
            &["expert", "--task", "button-press", "--episodes", "2"],
        ),
        "expert",
    );
    let last: serde_json::Value = serde_json::from_str(lines.lines().last().unwrap()).unwrap();
    assert_eq!(last["success_rate"], 1.0, "{lines}");
    // A scenes folder that is named but missing is an error, not a fallback.
    let missing = run_in(
        &exe,
        &empty,
        &["expert", "--task", "button-press", "--scenes", "nope"],
    );
    assert_eq!(
        missing.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&missing.stderr)
    );
}
