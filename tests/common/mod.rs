//! What the integration tests that drive the `crto` binary share.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

/// The `crto` binary, run from the repository root (where the shipped
/// workflows' relative paths start), without the caller's `CRTO_*`
/// variables: workflows read them, and a test must not depend on the shell
/// it runs in.
pub fn crto() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_crto"));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    for (key, _) in std::env::vars() {
        if key.starts_with("CRTO_") {
            cmd.env_remove(key);
        }
    }
    cmd
}

/// Runs `cmd` and returns its output; fails the test, with the command and
/// its stderr, unless it exits 0.
pub fn assert_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The single run directory a run wrote under `out` (`out/<name>/<run>`).
pub fn only_run_dir(out: &Path) -> PathBuf {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .flat_map(|task| std::fs::read_dir(task.unwrap().path()).unwrap())
        .map(|d| d.unwrap().path())
        .collect();
    assert_eq!(
        dirs.len(),
        1,
        "one run directory under {}: {dirs:?}",
        out.display()
    );
    dirs.pop().unwrap()
}

/// Starts `crto ARGS --headless --json --out OUT` and returns once row
/// `iteration` is written (stderr is piped, for the caller to read).
pub fn run_until_iteration(args: &[&str], out: &Path, iteration: u64) -> Child {
    let mut child = crto()
        .args(args)
        .args(["--headless", "--json"])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    for line in BufReader::new(stdout).lines() {
        let event: serde_json::Value = serde_json::from_str(&line.unwrap()).unwrap();
        if event["event"]["type"] == "iteration_finished"
            && event["event"]["iteration"] == iteration
        {
            return child;
        }
    }
    let status = child.wait().unwrap();
    panic!("the run ended ({status}) before row {iteration}");
}

/// `crto run --headless --resume DIR`, after `sets` (`--set k=v` pairs).
pub fn resume(dir: &Path, sets: &[&str]) -> Output {
    let mut cmd = crto();
    cmd.args(["run", "--headless"]);
    for set in sets {
        cmd.args(["--set", set]);
    }
    cmd.arg("--resume").arg(dir).output().unwrap()
}

/// The lines of a sweep's `index.jsonl`.
pub fn sweep_index(out: &Path) -> Vec<crto::sweep::IndexLine> {
    std::fs::read_to_string(out.join("index.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

/// The run directory of a button-press LGC run under a sweep's run folder.
pub fn sweep_run_dir(folder: &Path) -> PathBuf {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(folder.join("button-press-lgc"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs.pop().unwrap()
}

/// Meta-World 3.1.1's assets folder (`.venv/metaworld-assets`), installed
/// by `scripts/metaworld.sh` once per test binary (pip --no-deps, from PyPI).
pub fn metaworld_assets() -> &'static Path {
    static ASSETS: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    ASSETS.get_or_init(|| {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
        let out = Command::new("bash")
            .arg(repo.join("scripts/metaworld.sh"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "scripts/metaworld.sh failed (it needs python3-venv and PyPI):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        repo.join(String::from_utf8_lossy(&out.stdout).trim())
    })
}

/// A short LGC run for the checkpoint tests: 40 steps, 3 updates of 3 rollouts.
pub const SHORT_RUN: [&str; 6] = [
    "--set",
    "task.horizon=40",
    "--set",
    "lqr.iterations=3",
    "--set",
    "lqr.samples=3",
];

/// The shipped scenes copied into `dir`, with `edit` applied to `file`'s text.
pub fn edited_scenes(dir: &Path, file: &str, edit: impl Fn(&str) -> String) {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for entry in std::fs::read_dir(&scenes).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "xml") {
            let text = std::fs::read_to_string(&path).unwrap();
            let name = path.file_name().unwrap().to_str().unwrap();
            let text = if name == file { edit(&text) } else { text };
            std::fs::write(dir.join(name), text).unwrap();
        }
    }
}
