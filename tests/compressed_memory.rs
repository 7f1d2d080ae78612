//! `run.compress_memory`: `memory.jsonl.zst` holds the same lines as
//! `memory.jsonl`, crto's readers read both, and a killed compressed run
//! resumes to the bytes of an uninterrupted one.

mod common;

use std::path::Path;

use common::{SHORT_RUN, assert_ok, crto, only_run_dir, resume, run_until_iteration};
use crto::runner::RunFiles;

const WORKFLOW: &str = "workflows/button-press-lgc.toml";

/// Long enough (200 steps a rollout) that a kill after row 1 lands mid-run.
const KILLED_RUN: [&str; 4] = ["--set", "lqr.iterations=3", "--set", "lqr.samples=3"];

fn run_with(out: &Path, compress: bool, sets: &[&str]) -> std::path::PathBuf {
    assert_ok(
        crto()
            .args(["run", WORKFLOW, "--headless", "-q"])
            .args(sets)
            .arg("--set")
            .arg(format!("run.compress_memory={compress}"))
            .arg("--out")
            .arg(out),
    );
    only_run_dir(out)
}

fn run(out: &Path, compress: bool) -> std::path::PathBuf {
    run_with(out, compress, &SHORT_RUN)
}

fn zstd_text(path: &Path) -> Vec<u8> {
    zstd::stream::decode_all(std::fs::File::open(path).unwrap()).unwrap()
}

#[test]
fn both_forms_hold_and_read_back_the_same_transitions() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = run(&tmp.path().join("plain"), false);
    let packed = run(&tmp.path().join("packed"), true);
    assert!(!packed.join("memory.jsonl").exists());
    let text = std::fs::read(plain.join("memory.jsonl")).unwrap();
    let zst = packed.join("memory.jsonl.zst");
    // Any zstd decoder reads the frames as the plain file's bytes.
    assert_eq!(zstd_text(&zst), text);
    let size = std::fs::metadata(&zst).unwrap().len() as f64;
    assert!(
        size < text.len() as f64 / 3.0,
        "{size} of {} bytes",
        text.len()
    );
    // crto's own reader gives the same transitions from both.
    let all = |dir: &Path| RunFiles::new(dir).transitions(|_| true).unwrap();
    let (a, b) = (all(&plain), all(&packed));
    assert_eq!(a.len(), 3 * 4 * 40, "rows 0..=3, 3 rollouts of 40 steps");
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    // The results do not depend on the form.
    for file in ["iterations.csv", "controller.json"] {
        assert_eq!(
            std::fs::read(plain.join(file)).unwrap(),
            std::fs::read(packed.join(file)).unwrap(),
            "{file}"
        );
    }
    // crto render re-simulates from the compressed file.
    let out = assert_ok(
        crto()
            .arg("render")
            .arg(&packed)
            .args(["--size", "160x120"]),
    );
    let said =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(said.contains("final-r0.gif"), "{said}");
}

#[test]
fn a_killed_compressed_run_resumes_to_the_uninterrupted_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = run_with(&tmp.path().join("whole"), true, &KILLED_RUN);
    let out = tmp.path().join("killed");
    let mut args = vec!["run", WORKFLOW];
    args.extend(KILLED_RUN);
    args.extend(["--set", "run.compress_memory=true"]);
    let mut child = run_until_iteration(&args, &out, 1);
    child.kill().unwrap();
    child.wait().unwrap();
    let dir = only_run_dir(&out);
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(summary.contains("\"outcome\": \"running\""), "{summary}");
    let resumed = resume(&dir, &[]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_eq!(
        zstd_text(&dir.join("memory.jsonl.zst")),
        zstd_text(&whole.join("memory.jsonl.zst"))
    );
    for file in ["iterations.csv", "controller.json"] {
        assert_eq!(
            std::fs::read(dir.join(file)).unwrap(),
            std::fs::read(whole.join(file)).unwrap(),
            "{file}"
        );
    }
}
