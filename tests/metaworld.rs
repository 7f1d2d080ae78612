//! Meta-World 3.1.1's own scene files as custom tasks: `scripts/metaworld.sh`
//! installs the wheel with `pip --no-deps` into the project's venv, and the
//! three workflows in `workflows/metaworld/` run its `sawyer_button_press.xml`,
//! `sawyer_drawer.xml` and `sawyer_window_horizontal.xml` unmodified (their
//! hashes are the wheel's own RECORD). LGC alone must reach success >= 0.8
//! within 10 iterations on each, and the file without `reset_weld` (the
//! failure that used to end with exit 0 and success 0) is refused with exit 2.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

mod common;

const TASKS: [(&str, &str); 3] = [
    ("button-press", "sawyer_button_press.xml"),
    ("drawer-close", "sawyer_drawer.xml"),
    ("window-close", "sawyer_window_horizontal.xml"),
];

fn assets() -> &'static Path {
    common::metaworld_assets()
}

/// base64url without padding, as wheel RECORD files write sha256 digests.
fn record_digest(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    let digest = Sha256::digest(bytes);
    let mut out = String::new();
    for chunk in digest.chunks(3) {
        let n = chunk.iter().fold(0u32, |n, &b| (n << 8) | u32::from(b)) << (8 * (3 - chunk.len()));
        for i in 0..=chunk.len() {
            out.push(ALPHABET[(n >> (18 - 6 * i) & 63) as usize] as char);
        }
    }
    out
}

#[test]
fn the_scene_files_are_the_wheels_own() {
    let assets = assets();
    let site_packages = std::fs::canonicalize(assets).unwrap();
    let site_packages = site_packages.parent().unwrap().parent().unwrap();
    let record = std::fs::read_to_string(site_packages.join("metaworld-3.1.1.dist-info/RECORD"))
        .expect("the wheel's RECORD");
    for (_, file) in TASKS {
        let path = format!("metaworld/assets/sawyer_xyz/{file}");
        let line = record
            .lines()
            .find(|l| l.starts_with(&format!("{path},")))
            .unwrap_or_else(|| panic!("{path} is not in the wheel's RECORD"));
        let text = std::fs::read(assets.join("sawyer_xyz").join(file)).unwrap();
        let digest = format!("sha256={}", record_digest(&text));
        assert_eq!(line.split(',').nth(1), Some(digest.as_str()), "{file}");
    }
}

/// `success_any` of each row of a run's `iterations.csv` (row 0: the
/// initial controller's batch; the last row: the final controller's).
fn success_per_row(run_dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(run_dir.join("iterations.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = header.iter().position(|c| *c == "success_any").unwrap();
    lines
        .map(|l| l.split(',').nth(column).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn lgc_reaches_success_on_each_of_meta_worlds_own_scenes() {
    assets();
    let out = tempfile::tempdir().unwrap();
    let mut report = Vec::new();
    for (task, _) in TASKS {
        let workflow = format!("workflows/metaworld/metaworld-{task}-lgc.toml");
        let run = common::crto()
            .args(["run", &workflow, "--headless", "--out"])
            .arg(out.path())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{workflow}: {stderr}");
        let name = format!("metaworld-{task}-lgc");
        let dirs: Vec<PathBuf> = std::fs::read_dir(out.path().join(&name))
            .unwrap()
            .map(|d| d.unwrap().path())
            .collect();
        assert_eq!(dirs.len(), 1, "{workflow}: {dirs:?}");
        let dir = &dirs[0];
        let rows = success_per_row(dir);
        assert_eq!(rows.len(), 11, "{workflow}: rows 0..=10");
        let best = rows[1..].iter().cloned().fold(0.0, f64::max);
        report.push(format!("{task}: {rows:?}"));
        assert!(
            best >= 0.8,
            "{workflow}: success_any per row {rows:?}, best after an update {best} < 0.8"
        );
    }
    println!("{}", report.join("\n"));
    // crto compare knows a custom task by its scene: three tasks, not one
    // group of unlike runs.
    let compare = common::crto()
        .arg("compare")
        .arg(out.path())
        .arg("--out")
        .arg(out.path().join("compare"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&compare.stdout);
    assert!(
        compare.status.success(),
        "{}",
        String::from_utf8_lossy(&compare.stderr)
    );
    for (_, file) in TASKS {
        let task = format!("| custom: {} | lgc |", file.trim_end_matches(".xml"));
        assert!(stdout.contains(&task), "no {task:?} in:\n{stdout}");
    }
}

#[test]
fn without_reset_weld_the_hand_is_refused_not_run_with_success_zero() {
    assets();
    for (task, _) in TASKS {
        let workflow = format!("workflows/metaworld/metaworld-{task}-lgc.toml");
        let out = tempfile::tempdir().unwrap();
        let run = common::crto()
            .args([
                "run",
                &workflow,
                "--headless",
                "--set",
                "task.reset_weld=false",
            ])
            .arg("--out")
            .arg(out.path())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{workflow}: {stderr}");
        assert!(
            stderr.contains("does not follow its mocap target")
                && stderr.contains("task.reset_weld = true"),
            "{workflow}: {stderr}"
        );
    }
}
