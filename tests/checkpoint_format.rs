//! The binary checkpoint (`checkpoint/iter-NNNN.ckpt`, `runner::checkpoint`):
//! `--resume` from it gives the uninterrupted run's bytes; a truncated,
//! corrupted, foreign or other-format checkpoint is refused with exit 2
//! and a message naming the file; its layout is pinned.

use std::path::{Path, PathBuf};

use crto::runner::checkpoint::{self, FORMAT};
use crto::runner::lgc_phase::Checkpoint;
use sha2::{Digest, Sha256};

mod common;
use common::crto;

const SHORT: [&str; 6] = common::SHORT_RUN;

/// The sha256 of the optimiser state of the short run's last checkpoint,
/// serialised as the payload is before compression: its layout, not
/// zlib's bytes (the checkpoint's file lengths vary with the event log's
/// timestamps, so they are left out). A change to a checkpointed type
/// changes it: bump `checkpoint::FORMAT` then (old checkpoints are refused
/// instead of misread) and update this pin. A change to the numbers
/// changes it too, with tests/digests.rs's pins.
const PINNED: &str = "492e0759662beced48d0c74fbf37399b740ef95a413ef12269c1d6e11394b4fa";

fn run_dir(out: &Path) -> PathBuf {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out.join("button-press-lgc"))
        .unwrap()
        .map(|d| d.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs.pop().unwrap()
}

fn sha256(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A finished short run, its summary set back to `running` (as a kill
/// leaves it), and the path of its last checkpoint.
fn stopped_run(out: &Path) -> (PathBuf, PathBuf) {
    let run = crto()
        .args(["run", "workflows/button-press-lgc.toml", "--headless"])
        .args(SHORT)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let dir = run_dir(out);
    let summary = dir.join("summary.json");
    let text = std::fs::read_to_string(&summary).unwrap();
    std::fs::write(&summary, text.replace("\"completed\"", "\"running\"")).unwrap();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("checkpoint"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(
        files.len(),
        1,
        "only the last checkpoint is kept: {files:?}"
    );
    let file = files.pop().unwrap();
    assert_eq!(file.extension().unwrap(), "ckpt");
    (dir, file)
}

fn resume(dir: &Path) -> std::process::Output {
    crto()
        .args(["run", "--headless", "--resume"])
        .arg(dir)
        .output()
        .unwrap()
}

#[test]
fn resume_refuses_a_damaged_checkpoint_naming_it_and_resumes_from_a_sound_one() {
    let out = tempfile::tempdir().unwrap();
    let (dir, file) = stopped_run(out.path());
    let whole_rows = std::fs::read(dir.join("iterations.csv")).unwrap();
    let whole_controller = std::fs::read(dir.join("controller.json")).unwrap();
    let sound = std::fs::read(&file).unwrap();
    let mut flipped = sound.clone();
    let middle = flipped.len() / 2;
    flipped[middle] ^= 0x10;
    let mut other_format = sound.clone();
    other_format[8..12].copy_from_slice(&(FORMAT + 1).to_le_bytes());
    let cases: [(&str, Vec<u8>, &str); 4] = [
        (
            "truncated",
            sound[..sound.len() - 100].to_vec(),
            "truncated",
        ),
        ("corrupted", flipped, "checksum does not match"),
        (
            "another format",
            other_format,
            &format!("checkpoint format {}", FORMAT + 1),
        ),
        ("not a checkpoint", b"{}".to_vec(), "not a crto checkpoint"),
    ];
    for (what, bytes, reason) in &cases {
        std::fs::write(&file, bytes).unwrap();
        let run = resume(&dir);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{what}: {stderr}");
        assert!(
            stderr.contains(&file.display().to_string()),
            "{what}: {stderr}"
        );
        assert!(stderr.contains(reason), "{what}: {stderr}");
    }
    std::fs::write(&file, &sound).unwrap();
    let run = resume(&dir);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert_eq!(
        std::fs::read(dir.join("iterations.csv")).unwrap(),
        whole_rows
    );
    assert_eq!(
        std::fs::read(dir.join("controller.json")).unwrap(),
        whole_controller
    );
}

#[test]
fn the_checkpoint_is_compact_and_its_layout_is_pinned() {
    let out = tempfile::tempdir().unwrap();
    let (_, file) = stopped_run(out.path());
    let bytes = std::fs::read(&file).unwrap();
    let state: Checkpoint = checkpoint::decode(&file, &bytes).unwrap();
    let json = serde_json::to_vec(&state).unwrap();
    assert!(
        bytes.len() * 2 < json.len(),
        "{} bytes binary against {} as JSON",
        bytes.len(),
        json.len()
    );
    // The same state encodes to the same bytes.
    assert_eq!(checkpoint::encode(&state), bytes);
    assert_eq!(
        sha256(&postcard::to_stdvec(&state.optimizer).unwrap()),
        PINNED,
        "the checkpoint's bytes changed: if a checkpointed type changed, bump \
         checkpoint::FORMAT; then update PINNED"
    );
}
