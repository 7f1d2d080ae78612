//! The terminal UI in a real terminal: `crto run` inside a detached tmux
//! session (its own server socket), read back with `capture-pane`, driven
//! with `send-keys`. Needs the `tmux` binary (CI installs it) and MuJoCo.
//! Every wait is bounded, and the tmux server is killed on every path.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

#[path = "common/server.rs"]
mod server;

const WAIT: Duration = Duration::from_secs(60);

/// A tmux server of its own; dropping it kills the server and its session.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn start(name: &str, command: &str) -> Tmux {
        let tmux = Tmux {
            socket: format!("crto-test-{}-{name}", std::process::id()),
        };
        let status = Command::new("tmux")
            .args(["-L", &tmux.socket, "-f", "/dev/null"])
            .args(["new-session", "-d", "-x", "100", "-y", "30", "-s", "crto"])
            .arg(command)
            .env_remove("TMUX")
            .env("TERM", "xterm-256color")
            .status()
            .expect("tmux must be installed to run this test (apt-get install -y tmux)");
        assert!(status.success(), "tmux new-session failed: {status}");
        tmux
    }

    fn tmux(&self, args: &[&str]) -> String {
        let out = Command::new("tmux")
            .args(["-L", &self.socket])
            .args(args)
            .output()
            .expect("tmux runs");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn capture(&self) -> String {
        self.tmux(&["capture-pane", "-p", "-t", "crto"])
    }

    /// Polls the screen until `pred` holds; panics with the last screen.
    fn wait_for(&self, what: &str, pred: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        loop {
            let screen = self.capture();
            if pred(&screen) {
                return screen;
            }
            if start.elapsed() > WAIT {
                panic!("timed out waiting for {what}; the screen:\n{screen}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["-L", &self.socket, "kill-server"])
            .output();
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `crto run` on the button-press workflow, then its exit code into a file;
/// the shell then waits so the pane (the restored terminal) stays readable.
fn run_command(out: &Path, iterations: usize) -> String {
    format!(
        "cd '{}' && '{}' run workflows/button-press-lgc.toml --set lqr.iterations={iterations} --out '{}'; echo EXIT=$? > '{}/exit'; sleep 120",
        root().display(),
        env!("CARGO_BIN_EXE_crto"),
        out.display(),
        out.display(),
    )
}

fn wait_for_exit(out: &Path, tmux: &Tmux) -> String {
    let start = Instant::now();
    let path = out.join("exit");
    loop {
        if let Ok(text) = std::fs::read_to_string(&path)
            && text.ends_with('\n')
        {
            return text.trim().to_owned();
        }
        if start.elapsed() > WAIT {
            panic!("crto did not exit after q; the screen:\n{}", tmux.capture());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The one run directory under `out`.
fn run_dir(out: &Path) -> PathBuf {
    let runs: Vec<PathBuf> = std::fs::read_dir(out.join("button-press-lgc"))
        .expect("the run directory exists")
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    runs[0].clone()
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn last_event_type(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    let last = text.lines().last().expect("events were written");
    let event: serde_json::Value = serde_json::from_str(last).unwrap();
    event["event"]["type"].as_str().unwrap().to_owned()
}

/// The terminal is back: the alternate screen is off and the cursor shows.
fn assert_restored(tmux: &Tmux) {
    let flags = tmux.tmux(&[
        "display-message",
        "-p",
        "-t",
        "crto",
        "#{alternate_on} #{cursor_flag}",
    ]);
    assert_eq!(flags.trim(), "0 1", "alternate screen, cursor visible");
}

#[test]
fn crto_run_shows_the_ui_and_q_after_the_end_exits_0() {
    let out = tempfile::tempdir().unwrap();
    let tmux = Tmux::start("done", &run_command(out.path(), 3));

    let first = tmux.wait_for("an iteration in the header", |s| {
        s.contains("iteration ") && s.contains(" of 3")
    });
    let last = tmux.wait_for("the end of the run", |s| {
        s.contains("outcome completed") && s.contains("Iterations 3/3")
    });
    assert_ne!(first, last, "the numbers change while the run goes");
    for panel in [
        "crto run",
        "workflow button-press-lgc",
        "Steps",
        "goal_dist_last",
        "success_any",
        "Iterations 3/3",
        "LLM exchanges",
        "no LLM phase in this run",
        "sim/fit/opt",
        "q quit",
    ] {
        assert!(last.contains(panel), "no {panel:?} on the screen:\n{last}");
    }
    println!("the screen at the end of the run:\n{last}");

    // Down to 80x24 the panels stay.
    tmux.tmux(&["resize-window", "-t", "crto", "-x", "80", "-y", "24"]);
    let small = tmux.wait_for("the UI redrawn at 80x24", |s| {
        let lines: Vec<&str> = s.lines().collect();
        // Redrawn, not clipped: the header's corner is in column 80.
        lines.len() <= 24
            && lines
                .first()
                .is_some_and(|l| l.chars().count() == 80 && l.ends_with('┐'))
            && lines.iter().any(|l| l.contains("q quit"))
    });
    for panel in [
        "outcome completed",
        "Steps",
        "goal_dist_last",
        "success_any",
        "LLM exchanges",
        "q quit",
    ] {
        assert!(small.contains(panel), "no {panel:?} at 80x24:\n{small}");
    }
    println!("the screen at 80x24:\n{small}");

    tmux.tmux(&["send-keys", "-t", "crto", "q"]);
    assert_eq!(wait_for_exit(out.path(), &tmux), "EXIT=0");
    assert_restored(&tmux);
    let screen = tmux.wait_for("the summary line", |s| s.contains("completed after 3/3"));
    assert!(
        !screen.contains("goal_dist_last"),
        "UI left on screen:\n{screen}"
    );

    let dir = run_dir(out.path());
    assert_eq!(summary(&dir)["outcome"], "completed");
    assert_eq!(last_event_type(&dir), "run_finished");
    let rows = std::fs::read_to_string(dir.join("iterations.csv")).unwrap();
    assert_eq!(rows.lines().count(), 5, "a header and rows 0 to 3:\n{rows}");

    // `crto view` shows the finished run from its events.jsonl.
    std::fs::remove_file(out.path().join("exit")).unwrap();
    let viewer = Tmux::start(
        "view",
        &format!(
            "'{}' view '{}'; echo EXIT=$? > '{}/exit'; sleep 120",
            env!("CARGO_BIN_EXE_crto"),
            dir.display(),
            out.path().display()
        ),
    );
    let screen = viewer.wait_for("the viewer", |s| {
        s.contains("crto view") && s.contains("outcome completed") && s.contains("Iterations 3/3")
    });
    assert!(screen.contains("q close"), "{screen}");
    viewer.tmux(&["send-keys", "-t", "crto", "q"]);
    assert_eq!(wait_for_exit(out.path(), &viewer), "EXIT=0");
    assert_restored(&viewer);
}

#[test]
fn q_mid_run_stops_it_interrupted_with_130() {
    let out = tempfile::tempdir().unwrap();
    let tmux = Tmux::start("stop", &run_command(out.path(), 50));

    tmux.wait_for("the first iteration", |s| s.contains("iteration 1 of 50"));
    tmux.tmux(&["send-keys", "-t", "crto", "q"]);
    assert_eq!(wait_for_exit(out.path(), &tmux), "EXIT=130");
    assert_restored(&tmux);

    let dir = run_dir(out.path());
    let summary = summary(&dir);
    assert_eq!(summary["outcome"], "interrupted");
    assert!(summary["iterations_completed"].as_u64().unwrap() < 50);
    assert_eq!(last_event_type(&dir), "run_finished");
}

#[test]
fn sigterm_under_the_ui_stops_the_run_and_leaves_with_143() {
    let out = tempfile::tempdir().unwrap();
    let tmux = Tmux::start("term", &run_command(out.path(), 50));

    tmux.wait_for("the first iteration", |s| s.contains("iteration 1 of 50"));
    // As a scheduler would: SIGTERM to the crto process, nobody at the keys.
    let pid = tmux.tmux(&["display-message", "-p", "-t", "crto", "#{pane_pid}"]);
    let shell: u32 = pid.trim().parse().unwrap();
    let children = Command::new("pgrep")
        .args(["-P", &shell.to_string()])
        .output()
        .unwrap();
    let crto_pid = String::from_utf8_lossy(&children.stdout)
        .lines()
        .next()
        .expect("crto runs under the pane's shell")
        .trim()
        .to_owned();
    assert!(
        Command::new("kill")
            .args(["-TERM", &crto_pid])
            .status()
            .unwrap()
            .success()
    );
    assert_eq!(wait_for_exit(out.path(), &tmux), "EXIT=143");
    assert_restored(&tmux);
    let dir = run_dir(out.path());
    assert_eq!(summary(&dir)["outcome"], "interrupted");
    assert_eq!(last_event_type(&dir), "run_finished");
}

#[test]
fn a_closed_terminal_stops_the_run_cleanly_and_leaves_no_process() {
    let out = tempfile::tempdir().unwrap();
    let tmux = Tmux::start("hangup", &run_command(out.path(), 50));
    tmux.wait_for("the first iteration", |s| s.contains("iteration 1 of 50"));
    // The terminal goes away (the window closed, the ssh link dropped):
    // the kernel sends the run SIGHUP and its writes fail from then on.
    tmux.tmux(&["kill-server"]);
    let dir = run_dir(out.path());
    let start = Instant::now();
    let out_arg = out.path().display().to_string();
    loop {
        let alive = Command::new("pgrep")
            .args(["-f", &out_arg])
            .output()
            .unwrap();
        if alive.stdout.is_empty() {
            break;
        }
        assert!(
            start.elapsed() < WAIT,
            "crto still runs after its terminal closed"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(summary(&dir)["outcome"], "interrupted");
    assert_eq!(last_event_type(&dir), "run_finished");
    let log = std::fs::read_to_string(dir.join("crto.log")).unwrap();
    assert!(log.contains("SIGHUP: stopping"), "{log}");
}

/// The "LLM call 3.2s" field of the header, in tenths of a second.
fn llm_call_tenths(screen: &str) -> Option<u64> {
    field_tenths(screen, "LLM call ")
}

/// A header field such as "elapsed 3.2s", in tenths of a second.
fn field_tenths(screen: &str, label: &str) -> Option<u64> {
    let at = screen.find(label)? + label.len();
    let text: String = screen[at..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    let seconds: f64 = text.parse().ok()?;
    Some((seconds * 10.0).round() as u64)
}

#[test]
fn the_header_ticks_while_a_slow_llm_request_is_in_flight() {
    // A local server that takes 6 s to answer each request.
    let mut slow = server::ok("[0.10, 0.20, 0.00, 0.00]");
    slow.delay = Duration::from_secs(6);
    let llm = server::Server::start(vec![slow]);
    let out = tempfile::tempdir().unwrap();
    let command = format!(
        "cd '{}' && '{}' run workflows/button-press-crto.toml --set 'llm.base_url=\"{}\"' \
         --set llm.steps=1 --set lqr.iterations=1 --set task.horizon=30 --out '{}'; \
         echo EXIT=$? > '{}/exit'; sleep 120",
        root().display(),
        env!("CARGO_BIN_EXE_crto"),
        llm.base_url(),
        out.path().display(),
        out.path().display(),
    );
    let tmux = Tmux::start("slow-llm", &command);
    let first = tmux.wait_for("the running LLM call's time", |s| {
        llm_call_tenths(s).is_some()
    });
    let a = llm_call_tenths(&first).unwrap();
    let elapsed = field_tenths(&first, "elapsed ").expect("the header shows the elapsed time");
    let later = tmux.wait_for("the call's time to move on", |s| {
        llm_call_tenths(s).is_some_and(|b| b >= a + 10)
    });
    let elapsed_later = field_tenths(&later, "elapsed ").unwrap();
    assert!(
        elapsed_later >= elapsed + 10,
        "{elapsed} then {elapsed_later}:\n{later}"
    );
    assert_eq!(llm.requests().len(), 1, "still the first request");
    tmux.wait_for("the LLM phase to end", |s| !s.contains("LLM call"));
    tmux.tmux(&["send-keys", "-t", "crto", "q"]);
    let exit = wait_for_exit(out.path(), &tmux);
    assert!(exit == "EXIT=0" || exit == "EXIT=130", "{exit}");
}
