//! The runs `crto plot` and `crto compare` are tested on (made once per
//! test binary, real MuJoCo, short), and helpers to run and read them.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use serde_json::Value;

use super::common::crto;

pub fn output(cmd: &mut Command) -> Output {
    cmd.output().unwrap()
}

pub use super::common::assert_ok;

/// Short runs: 50 steps, two iterations.
pub const SHORT: [&str; 4] = ["--set", "task.horizon=50", "--set", "lqr.iterations=2"];

pub fn run_args(workflow: &str) -> Vec<String> {
    let mut args = vec![
        "run".to_owned(),
        format!("workflows/{workflow}.toml"),
        "--headless".to_owned(),
    ];
    args.extend(SHORT.iter().map(|s| s.to_string()));
    if workflow.ends_with("crto") || workflow.ends_with("lcct") {
        args.extend(["--set".to_owned(), "llm.provider=\"scripted\"".to_owned()]);
    }
    args
}

/// The run directories a run wrote under `out/<name>/`.
pub fn run_dirs(out: &Path, name: &str) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out.join(name))
        .unwrap()
        .map(|d| d.unwrap().path())
        .collect();
    dirs.sort();
    dirs
}

/// The runs every test reads; made once.
pub struct Runs {
    _root: tempfile::TempDir,
    /// Holds every run below.
    pub root: PathBuf,
    /// button-press LGC, seeds 1 and 2, finished.
    pub lgc: Vec<PathBuf>,
    /// button-press LGC seed 3, killed (SIGKILL) after its first iteration.
    pub killed: PathBuf,
    pub crto: PathBuf,
    pub lcct: PathBuf,
}

pub fn runs() -> &'static Runs {
    static RUNS: OnceLock<Runs> = OnceLock::new();
    RUNS.get_or_init(|| {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().to_path_buf();
        for seed in [1, 2] {
            assert_ok(
                crto()
                    .args(run_args("button-press-lgc"))
                    .args(["--set", &format!("seed={seed}")])
                    .arg("--out")
                    .arg(&out),
            );
        }
        for workflow in ["button-press-crto", "button-press-lcct"] {
            assert_ok(crto().args(run_args(workflow)).arg("--out").arg(&out));
        }
        // Killed after iteration 1 of 10: it has no final summary.
        let killed_out = out.join("killed");
        let mut args = run_args("button-press-lgc");
        args.extend(["--set", "lqr.iterations=10", "--set", "seed=3", "--json"].map(String::from));
        let mut child = crto()
            .args(&args)
            .arg("--out")
            .arg(&killed_out)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        for line in BufReader::new(stdout).lines() {
            let event: Value = serde_json::from_str(&line.unwrap()).unwrap();
            if event["event"]["type"] == "iteration_finished" {
                break;
            }
        }
        child.kill().unwrap();
        child.wait().unwrap();
        let killed = run_dirs(&killed_out, "button-press-lgc").pop().unwrap();
        let lgc = run_dirs(&out, "button-press-lgc");
        assert_eq!(lgc.len(), 2, "{lgc:?}");
        Runs {
            lgc,
            killed,
            crto: run_dirs(&out, "button-press-crto").pop().unwrap(),
            lcct: run_dirs(&out, "button-press-lcct").pop().unwrap(),
            root: out,
            _root: root,
        }
    })
}

/// Width and height from a PNG's IHDR chunk.
pub fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A finished run copied with its last lines cut in half, as a kill while
/// writing leaves them.
pub fn truncated_copy(dir: &Path, to: &Path) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
        }
    }
    for file in ["events.jsonl", "iterations.csv"] {
        let text = read(&to.join(file));
        let body = text.trim_end_matches('\n');
        let last = body.rfind('\n').unwrap() + 1;
        let cut = last + (body.len() - last) / 2;
        std::fs::write(to.join(file), &text[..cut]).unwrap();
    }
}

/// The `warning:` lines of a report command's stderr, after checking that
/// the first two name `missing` (as not existing) and `not_a_run`, in that
/// order, as `crto plot` and `crto compare` report bad paths.
pub fn bad_path_warnings<'a>(stderr: &'a str, missing: &Path, not_a_run: &Path) -> Vec<&'a str> {
    let warnings: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .collect();
    assert!(warnings.len() >= 2, "{stderr}");
    assert!(
        warnings[0].contains(&missing.display().to_string())
            && warnings[0].contains("does not exist"),
        "{stderr}"
    );
    assert!(
        warnings[1].contains(&not_a_run.display().to_string()),
        "{stderr}"
    );
    warnings
}
