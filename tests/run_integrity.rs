//! What a run directory must stand up to besides kills (see
//! `crash_consistency.rs`): SIGTERM and SIGHUP (Slurm's time limit, a
//! closed terminal), a second writer, and the provenance a run keeps in
//! `run.json`.

mod common;
#[path = "common/server.rs"]
mod server;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{assert_ok, crto, only_run_dir as run_dir, resume, run_until_iteration};
use serde_json::Value;
use server::Server;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn signal(child: &Child, name: &str) {
    let sent = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
}

fn stderr_of(child: Child) -> (Option<i32>, String) {
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const LONG: [&str; 4] = [
    "run",
    "workflows/button-press-lgc.toml",
    "--set",
    "lqr.iterations=8",
];

#[test]
fn sigterm_and_sighup_stop_after_the_rollouts_in_flight_with_128_plus_the_signal() {
    for (name, code) in [("TERM", 143), ("HUP", 129)] {
        let out = tempfile::tempdir().unwrap();
        let child = run_until_iteration(&LONG, out.path(), 1);
        signal(&child, name);
        let (exit, stderr) = stderr_of(child);
        assert_eq!(exit, Some(code), "SIG{name}: {stderr}");
        assert!(
            stderr.contains(&format!("interrupted by SIG{name}")),
            "{stderr}"
        );
        let dir = run_dir(out.path());
        let summary = json(&dir.join("summary.json"));
        assert_eq!(summary["outcome"], "interrupted", "SIG{name}");
        assert!(
            !dir.join("run.lock").exists(),
            "SIG{name}: the lock is released"
        );
        let starts = json(&dir.join("run.json"))["starts"].clone();
        assert_eq!(starts[0]["outcome"], "interrupted");
        if name == "TERM" {
            // Slurm's requeue: the same command with --resume finishes it.
            let resumed = resume(&dir, &[]);
            assert!(
                resumed.status.success(),
                "{}",
                String::from_utf8_lossy(&resumed.stderr)
            );
            assert_eq!(json(&dir.join("summary.json"))["outcome"], "completed");
            let starts = json(&dir.join("run.json"))["starts"].clone();
            assert_eq!(starts.as_array().unwrap().len(), 2);
            assert!(
                starts[1]["resumed_after"].as_u64().unwrap() >= 1,
                "{starts}"
            );
            assert_eq!(starts[1]["outcome"], "completed");
            // The job log has both processes' lines.
            let log = std::fs::read_to_string(dir.join("crto.log")).unwrap();
            for needle in [
                "row 1:",
                "interrupted after",
                "resumed after row",
                "completed after 8/8",
            ] {
                assert!(log.contains(needle), "no {needle:?} in crto.log:\n{log}");
            }
        }
    }
}

#[test]
fn sigterm_during_an_llm_request_cancels_it_at_once() {
    // A server that takes a minute to answer, with a two-minute timeout.
    let mut slow = server::ok("action = [0, 0, 0, 1]");
    slow.delay = Duration::from_secs(60);
    let server = Server::start(vec![slow]);
    let out = tempfile::tempdir().unwrap();
    let child = crto()
        .args(["run", "workflows/button-press-crto.toml", "--headless"])
        .args(["--set", &format!("llm.base_url=\"{}\"", server.base_url())])
        .args(["--set", "llm.timeout_s=120", "--set", "llm.retries=0"])
        .arg("--out")
        .arg(out.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let waiting = Instant::now();
    while server.requests().is_empty() {
        assert!(
            waiting.elapsed() < Duration::from_secs(20),
            "no request came"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = Instant::now();
    signal(&child, "TERM");
    let (exit, stderr) = stderr_of(child);
    let took = sent.elapsed();
    assert_eq!(exit, Some(143), "{stderr}");
    assert!(
        took < Duration::from_secs(5),
        "the run took {took:?} to stop"
    );
    let dir = run_dir(out.path());
    assert_eq!(json(&dir.join("summary.json"))["outcome"], "interrupted");
    // The server's model list is the run's provenance.
    let start = &json(&dir.join("run.json"))["starts"][0];
    assert_eq!(
        start["llm_server_models"]["Ok"][0],
        server::MODEL_ID,
        "{start}"
    );
    assert_eq!(server.model_requests().len(), 1);
}

#[test]
fn a_second_writer_is_refused_while_the_first_runs() {
    let out = tempfile::tempdir().unwrap();
    let first = run_until_iteration(&LONG, out.path(), 1);
    let dir = run_dir(out.path());
    let lock = std::fs::read_to_string(dir.join("run.lock")).unwrap();
    assert!(lock.contains(&format!("pid = {}", first.id())), "{lock}");
    let summary_before = std::fs::read(dir.join("summary.json")).unwrap();
    let second = resume(&dir, &[]);
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("is being written by crto pid {}", first.id())),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(dir.join("summary.json")).unwrap(),
        summary_before,
        "a refused writer leaves the summary alone"
    );
    signal(&first, "TERM");
    let (exit, _) = stderr_of(first);
    assert_eq!(exit, Some(143));
    // With the first gone, the directory is free again.
    let resumed = resume(&dir, &[]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let rows = std::fs::read_to_string(dir.join("iterations.csv")).unwrap();
    assert_eq!(
        rows.lines().count(),
        10,
        "a header and rows 0 to 8:\n{rows}"
    );
}

#[test]
fn run_json_records_the_command_line_the_settings_and_their_origins_and_the_versions() {
    let out = tempfile::tempdir().unwrap();
    assert_ok(
        crto()
            .args(["run", "workflows/button-press-lgc.toml", "--headless"])
            .args(["--set", "lqr.iterations=1", "--set", "task.horizon=30"])
            .env("CRTO_LQR__SAMPLES", "3")
            .arg("--out")
            .arg(out.path()),
    );
    let dir = run_dir(out.path());
    let start = &json(&dir.join("run.json"))["starts"][0];
    let words: Vec<&str> = start["command_line"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert_eq!(&words[1..3], ["run", "workflows/button-press-lgc.toml"]);
    let settings = &start["settings"];
    assert_eq!(settings["lqr.iterations"], "--set lqr.iterations=1");
    assert_eq!(
        settings["lqr.samples"],
        "environment variable CRTO_LQR__SAMPLES"
    );
    assert_eq!(settings["name"], "workflows/button-press-lgc.toml");
    assert!(settings.get("seed").is_none() || settings["seed"] != "built-in default");
    assert_eq!(start["mujoco_version"], "2.2.2");
    assert_eq!(start["crto_version"], env!("CARGO_PKG_VERSION"));
    let commit = start["git_commit"].as_str().unwrap();
    assert!(
        commit == "unknown" || commit.trim_end_matches("-dirty").len() == 40,
        "{commit}"
    );
    assert!(!start["host"].as_str().unwrap().is_empty());
    assert!(start["threads"].as_u64().unwrap() >= 1);
    assert_eq!(start["outcome"], "completed");
    assert!(start["ended_at"].as_str().unwrap() >= start["started_at"].as_str().unwrap());
    assert!(
        start["llm_server_models"].is_null(),
        "LGC asks no LLM server"
    );

    // `crto check --print --origin` says the same.
    let check = crto()
        .args([
            "check",
            "workflows/button-press-lgc.toml",
            "--print",
            "--origin",
        ])
        .args(["--set", "lqr.iterations=1"])
        .env("CRTO_LQR__SAMPLES", "3")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success());
    for line in [
        "lqr.iterations = 1  # --set lqr.iterations=1",
        "lqr.samples = 3  # environment variable CRTO_LQR__SAMPLES",
        "name = \"button-press-lgc\"  # workflows/button-press-lgc.toml",
    ] {
        assert!(
            text.lines().any(|l| l == line),
            "no line {line:?} in:\n{text}"
        );
    }
}
