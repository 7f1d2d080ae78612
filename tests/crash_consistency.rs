//! Crash consistency. A run killed (SIGKILL) at each commit point of an
//! iteration, then resumed, leaves the same files as a run never
//! interrupted; a run that fills its disk fails naming the file, leaves
//! every line whole and no temporary file, and resumes once there is room.
//! Needs the `failpoints` feature (`scripts/test.sh` builds the tests with
//! it): the kill points `FAILPOINT_KILL_AT=POINT:K` arms, and the byte
//! budget `FAILPOINT_DISK_BYTES=N` where no tmpfs can be mounted.

mod common;

use std::path::{Path, PathBuf};

use common::{crto, only_run_dir as run_dir, resume};
use serde_json::Value;

/// The points, in the order one iteration reaches them (as in
/// `src/runner/failpoint.rs`).
const POINTS: [&str; 4] = [
    "after-batch",
    "after-row",
    "before-checkpoint",
    "after-checkpoint",
];

const SHORT: [&str; 6] = common::SHORT_RUN;

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn run(workflow: &str, extra: &[&str], out: &Path, kill_at: Option<&str>) -> std::process::Output {
    let mut cmd = crto();
    cmd.args(["run", workflow, "--headless"])
        .args(SHORT)
        .args(extra)
        .arg("--out")
        .arg(out);
    if let Some(point) = kill_at {
        cmd.env("FAILPOINT_KILL_AT", point);
    }
    cmd.output().unwrap()
}

/// events.jsonl without what differs between processes: the times (of
/// the run, of each LLM call), and the start and end of each process (a
/// resume adds one `run_started`).
fn events_without_times(dir: &Path) -> Vec<Value> {
    read(&dir.join("events.jsonl"))
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|e| {
            !matches!(
                e["event"]["type"].as_str(),
                Some("run_started" | "run_finished")
            )
        })
        .map(|mut e| {
            e.as_object_mut().unwrap().remove("elapsed_s");
            if let Some(event) = e["event"].as_object_mut() {
                for time in ["latency_s", "simulate_s", "fit_s", "optimize_s"] {
                    event.remove(time);
                }
            }
            e
        })
        .collect()
}

/// The files that must be the same, byte for byte (or, for events, but
/// for times).
fn assert_same_run(whole: &Path, resumed: &Path, what: &str) {
    for file in ["iterations.csv", "memory.jsonl", "controller.json"] {
        assert!(
            read(&whole.join(file)) == read(&resumed.join(file)),
            "{what}: {file} differs from the uninterrupted run's"
        );
    }
    let (a, b) = (events_without_times(whole), events_without_times(resumed));
    assert_eq!(
        a.len(),
        b.len(),
        "{what}: events.jsonl has another number of events"
    );
    assert!(
        a == b,
        "{what}: events.jsonl differs from the uninterrupted run's"
    );
    let rows = |dir: &Path| {
        read(&dir.join("timings.csv"))
            .lines()
            .map(|l| l.split(',').next().unwrap().to_owned())
            .collect::<Vec<_>>()
    };
    assert_eq!(rows(whole), rows(resumed), "{what}: timings.csv rows");
    let summary = |dir: &Path| -> Value {
        let mut s: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
        for key in ["wall_s", "run_dir"] {
            s.as_object_mut().unwrap().remove(key);
        }
        s
    };
    assert_eq!(summary(whole), summary(resumed), "{what}: summary.json");
    assert!(
        !resumed.join("run.lock").exists(),
        "{what}: the lock is released"
    );
}

fn killed_then_resumed(
    workflow: &str,
    extra: &[&str],
    point: &str,
) -> (tempfile::TempDir, PathBuf) {
    let out = tempfile::tempdir().unwrap();
    let killed = run(workflow, extra, out.path(), Some(point));
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&killed.status),
        Some(9),
        "{point}: the run was not killed there ({})",
        killed.status
    );
    let dir = run_dir(out.path());
    assert!(
        dir.join("run.lock").exists(),
        "a SIGKILL leaves its lock behind"
    );
    let resumed = resume(&dir, &[]);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{point}: resume failed: {stderr}");
    assert!(
        stderr.contains("no longer running; taking it over"),
        "{point}: the stale lock is taken over with a warning: {stderr}"
    );
    (out, dir)
}

#[test]
fn a_kill_at_any_commit_point_then_resume_equals_an_uninterrupted_run() {
    let workflow = "workflows/button-press-lgc.toml";
    let whole_out = tempfile::tempdir().unwrap();
    assert!(run(workflow, &[], whole_out.path(), None).status.success());
    let whole = run_dir(whole_out.path());
    // Rows 1 and 2: each has a checkpoint before it to resume from.
    for point in POINTS {
        for k in [1, 2] {
            let at = format!("{point}:{k}");
            let (_out, dir) = killed_then_resumed(workflow, &[], &at);
            assert_same_run(&whole, &dir, &at);
        }
    }
}

#[test]
fn crto_killed_after_its_llm_phase_resumes_to_the_same_run() {
    let workflow = "workflows/button-press-crto.toml";
    let oracle = ["--set", "llm.provider=\"oracle\""];
    let whole_out = tempfile::tempdir().unwrap();
    assert!(
        run(workflow, &oracle, whole_out.path(), None)
            .status
            .success()
    );
    let whole = run_dir(whole_out.path());
    let (_out, dir) = killed_then_resumed(workflow, &oracle, "after-row:1");
    assert_same_run(&whole, &dir, "crto after-row:1");
    // The LLM phase ran once, before the kill; its lines are kept once.
    let lines = |d: &Path| read(&d.join("llm.jsonl")).lines().count();
    assert_eq!(lines(&whole), lines(&dir));
    assert!(lines(&dir) > 0);
}

#[test]
fn a_kill_before_the_first_checkpoint_leaves_nothing_to_resume_and_says_so() {
    let out = tempfile::tempdir().unwrap();
    let killed = run(
        "workflows/button-press-lgc.toml",
        &[],
        out.path(),
        Some("after-row:0"),
    );
    assert!(!killed.status.success());
    let dir = run_dir(out.path());
    let resumed = resume(&dir, &[]);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert_eq!(resumed.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("has no completed iteration to resume from"),
        "{stderr}"
    );
}

/// Every JSONL line parses, every CSV row has the header's width, no
/// `.tmp` file is left, and the summary, if any, parses.
fn assert_whole(dir: &Path, what: &str) {
    for file in ["events.jsonl", "memory.jsonl", "llm.jsonl"] {
        let text = std::fs::read_to_string(dir.join(file)).unwrap_or_default();
        assert!(
            text.is_empty() || text.ends_with('\n'),
            "{what}: {file} ends in a torn line"
        );
        for line in text.lines() {
            serde_json::from_str::<Value>(line)
                .unwrap_or_else(|e| panic!("{what}: {file}: {e}: {line:.80}"));
        }
    }
    for file in ["iterations.csv", "timings.csv"] {
        let text = read(&dir.join(file));
        let width = text.lines().next().unwrap().split(',').count();
        for line in text.lines() {
            assert_eq!(line.split(',').count(), width, "{what}: {file}: {line}");
        }
    }
    for sub in [dir.to_path_buf(), dir.join("checkpoint")] {
        for entry in std::fs::read_dir(&sub).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            assert!(
                !name.ends_with(".tmp"),
                "{what}: {name} left behind in {}",
                sub.display()
            );
        }
    }
}

/// A full disk, `budget` bytes into the run: the run fails (exit 1) naming
/// the run file whose write failed, and leaves the directory whole. With
/// room again, a run that had a checkpoint resumes to the uninterrupted
/// run's rows. `room` makes room (or is a no-op for the byte budget).
fn full_disk_case(
    out: &Path,
    budget: Option<u64>,
    whole_rows: &str,
    room: &dyn Fn(),
    what: &str,
) -> bool {
    let mut cmd = crto();
    cmd.args(["run", "workflows/button-press-lgc.toml", "--headless"])
        .args(SHORT)
        .arg("--out")
        .arg(out);
    if let Some(bytes) = budget {
        cmd.env("FAILPOINT_DISK_BYTES", bytes.to_string());
    }
    let run = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    if run.status.success() {
        return false; // it fitted
    }
    assert_eq!(run.status.code(), Some(1), "{what}: {stderr}");
    assert!(
        stderr.contains("No space left on device"),
        "{what}: {stderr}"
    );
    let dir = run_dir(out);
    // The error names a file of the run, never a temporary name.
    let named = [
        "events.jsonl",
        "memory.jsonl",
        "iterations.csv",
        "timings.csv",
        "controller.json",
        "summary.json",
        "run.json",
        "checkpoint/iter-",
    ];
    assert!(
        named.iter().any(|f| stderr.contains(f)),
        "{what}: no file named: {stderr}"
    );
    // (The temporary folders' own names start with `.tmp`.)
    assert!(
        !stderr.contains(".tmp:") && !stderr.contains(".tmp "),
        "{what}: {stderr}"
    );
    assert_whole(&dir, what);
    room();
    let has_checkpoint = std::fs::read_dir(dir.join("checkpoint"))
        .unwrap()
        .next()
        .is_some();
    if has_checkpoint {
        let resumed = resume(&dir, &[]);
        let stderr = String::from_utf8_lossy(&resumed.stderr);
        assert!(
            resumed.status.success(),
            "{what}: the resume failed: {stderr}"
        );
        assert_whole(&dir, what);
        assert_eq!(
            read(&dir.join("iterations.csv")),
            whole_rows,
            "{what}: rows after resume"
        );
    }
    true
}

/// A small tmpfs when this process may mount one (root), else the byte
/// budget: the same cases either way.
#[test]
fn a_full_disk_fails_naming_the_file_and_leaves_every_line_whole() {
    let whole_out = tempfile::tempdir().unwrap();
    assert!(
        run(
            "workflows/button-press-lgc.toml",
            &[],
            whole_out.path(),
            None
        )
        .status
        .success()
    );
    let whole_rows = read(&run_dir(whole_out.path()).join("iterations.csv"));
    // Sizes that run out during row 0's lines, at the first checkpoint, and
    // in later rows.
    let sizes_kib = [40u64, 300, 800, 1300, 1900, 2500];
    let mount = tempfile::tempdir().unwrap();
    let mounted = |kib: u64| {
        std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(mount.path())
            .status()
            .is_ok_and(|s| s.success())
    };
    let mut failed = 0;
    if mounted(64) {
        let umount = || {
            let _ = std::process::Command::new("umount")
                .arg(mount.path())
                .status();
        };
        umount();
        for kib in sizes_kib {
            assert!(mounted(kib), "mount tmpfs of {kib} KiB");
            let out = mount.path().join("runs");
            let room = || {
                let grown = std::process::Command::new("mount")
                    .args(["-o", "remount,size=64m"])
                    .arg(mount.path())
                    .status()
                    .unwrap();
                assert!(grown.success());
            };
            let what = format!("tmpfs of {kib} KiB");
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                full_disk_case(&out, None, &whole_rows, &room, &what)
            }));
            umount();
            failed += usize::from(result.unwrap_or_else(|e| std::panic::resume_unwind(e)));
        }
    } else {
        for kib in sizes_kib {
            let out = tempfile::tempdir().unwrap();
            let what = format!("a budget of {kib} KiB");
            failed += usize::from(full_disk_case(
                out.path(),
                Some(kib * 1024),
                &whole_rows,
                &|| {},
                &what,
            ));
        }
    }
    assert!(failed >= 4, "only {failed} of the sizes ran out of room");
}
