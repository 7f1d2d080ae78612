//! The numbers a run produces, pinned: short runs of the three shipped LGC
//! workflows and of one CRTO workflow (with the scripted expert as its LLM)
//! must write byte-identical `iterations.csv` and `controller.json`, whose
//! sha256 digests are committed here. A change to the code that is meant to
//! keep behaviour (a move, a split, a new seam) must leave them as they are;
//! a change that is meant to change the numbers updates them in the same
//! commit, saying why.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

mod common;
use common::crto;

/// (workflow, extra `--set`s, sha256 of iterations.csv, sha256 of controller.json).
const PINNED: [(&str, &[&str], &str, &str); 5] = [
    (
        "button-press-lgc",
        &[],
        "da1fab450921a88bb3749d6148dfee0dd44bc4ccc5d3b8708d85d052cdc9dfd7",
        "c3df836f2ef217f83b0fe04b5bbf24da86884f9e3c3b0a75a4ed8a9798656b47",
    ),
    (
        "drawer-close-lgc",
        &[],
        "1d90d6e2d458ec451c1babdba8c9f37a49a227f73973ee1522b2f447f2c6a415",
        "61d900f1e7b53408c4587739d05aa08410e04d2dfc6fa7fc05f8565e7e035763",
    ),
    (
        "window-close-lgc",
        &[],
        "294d6e813c80ff9362645f5539d1af02a507e833bff7fb8bfe21e5e53f29144b",
        "f30111867ba1ab7c3e7c714361740658146f0e6548b6f014a1ca1be4524437ca",
    ),
    (
        "button-press-crto",
        // CRTO as it was before lqr.init_around: GPS's initial controller
        // at the start, every row-0 rollout an exact replay.
        &[
            "llm.provider=\"scripted\"",
            "lqr.init_around=\"start\"",
            "lqr.prior_ratio=1.0",
        ],
        "bdf63a09e40dbeec96fd527deb508e2ec0079a568c202e72af09245e83f5021a",
        "800d553b4bafd295777d2ee9a954ea8c00cf204b6d2b35508804400f05dbda59",
    ),
    (
        "button-press-crto",
        &["llm.provider=\"oracle\""],
        "1db34274d86e62affa185554e7de79ed7ac4faf07ee1a36172e85f2cc0406f71",
        "c4e1cbf4d8ebfadadcc0e22d45d3761ce3ae5b6c47a990e3af9606781ee36440",
    ),
];

fn sha256(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The single run directory a run wrote under `out`.
fn run_dir(out: &Path) -> PathBuf {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .flat_map(|task| std::fs::read_dir(task.unwrap().path()).unwrap())
        .map(|d| d.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "one run directory: {dirs:?}");
    dirs.pop().unwrap()
}

#[test]
fn short_runs_of_the_shipped_workflows_write_the_pinned_bytes() {
    let mut wrong = Vec::new();
    for (name, sets, iterations, controller) in PINNED {
        let out = tempfile::tempdir().unwrap();
        let mut cmd = crto();
        cmd.args(["run", &format!("workflows/{name}.toml"), "--headless"])
            .args(["--set", "lqr.iterations=2"])
            .args(["--set", "task.horizon=60"]);
        for set in sets {
            cmd.args(["--set", set]);
        }
        let status = cmd.arg("--out").arg(out.path()).output().unwrap();
        assert!(
            status.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&status.stderr)
        );
        let dir = run_dir(out.path());
        for (file, pinned) in [
            ("iterations.csv", iterations),
            ("controller.json", controller),
        ] {
            let got = sha256(&dir.join(file));
            if got != pinned {
                wrong.push(format!("{name} {file}: {got} (pinned {pinned})"));
            }
        }
    }
    assert!(wrong.is_empty(), "digests differ:\n{}", wrong.join("\n"));
}
