//! `crto sweep` and signals: a SIGTERM to the sweep reaches its runs in
//! flight, and a sweep killed with SIGKILL leaves no run behind.

use std::path::Path;
use std::process::Command;

mod common;
use common::{crto, sweep_index as index, sweep_run_dir as run_dir};

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Waits up to 60 s for `ready`.
fn wait_for(what: &str, ready: impl Fn() -> bool) {
    let started = std::time::Instant::now();
    while !ready() {
        assert!(started.elapsed().as_secs() < 60, "waited 60 s for {what}");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

fn rows(folder: &Path) -> usize {
    let Ok(tasks) = std::fs::read_dir(folder.join("button-press-lgc")) else {
        return 0;
    };
    tasks
        .flatten()
        .map(|d| std::fs::read_to_string(d.path().join("iterations.csv")).unwrap_or_default())
        .map(|t| t.lines().count().saturating_sub(1))
        .sum()
}

#[test]
fn a_signal_reaches_the_runs_in_flight_and_a_killed_sweep_leaves_no_run_behind() {
    let out = tempfile::tempdir().unwrap();
    let seed1 = out.path().join("button-press-lgc/seed=1");
    let sweep = || {
        crto()
            .args(["sweep", "workflows/button-press-lgc.toml"])
            .args([
                "--set",
                "lqr.iterations=8",
                "--set",
                "seed=1,2",
                "--jobs",
                "1",
            ])
            .arg("--out")
            .arg(out.path())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let kill = |signal: &str, pid: u32| {
        let sent = Command::new("kill")
            .args([signal, &pid.to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
    };

    // SIGTERM to the sweep alone (as `kill PID` sends it): passed on.
    let first = sweep();
    wait_for("two rows of seed=1", || rows(&seed1) >= 2);
    kill("-TERM", first.id());
    let done = first.wait_with_output().unwrap();
    let stderr = text(&done.stderr);
    assert_eq!(done.status.code(), Some(143), "{stderr}");
    assert!(stderr.contains("interrupted by SIGTERM"), "{stderr}");
    let lines = index(out.path());
    assert_eq!(lines.len(), 1, "seed=2 never started");
    assert_eq!(lines[0].outcome, "interrupted");
    assert_eq!(lines[0].exit_code, Some(143));
    let dir = run_dir(&seed1);
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"outcome\": \"interrupted\""),
        "{summary}"
    );

    // SIGKILL to the sweep: its run gets SIGTERM from the kernel and stops
    // (its lock goes with it), so a restarted sweep finds no run beside it.
    let second = sweep();
    wait_for("the resumed run's lock", || dir.join("run.lock").exists());
    kill("-KILL", second.id());
    let _ = second.wait_with_output();
    wait_for("the orphaned run to stop", || {
        !dir.join("run.lock").exists()
    });
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"outcome\": \"interrupted\""),
        "{summary}"
    );
}
