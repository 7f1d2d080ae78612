//! The repository stands alone: no file in it reads or links a `shared`
//! folder outside the checkout. Everything a build, a test or a run needs
//! (golden vectors, docs) lives inside the repository.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The paths that must not appear, built at run time so that this file does
/// not contain them.
fn needles() -> Vec<String> {
    let shared = "shared";
    vec![
        format!("../{shared}"),
        format!("/{shared}/"),
        format!("/work/{shared}"),
    ]
}

/// Directories that are build output or local state, never part of the tree.
const SKIP_DIRS: [&str; 4] = ["target", "runs", ".git", ".venv"];

/// The files of the checkout: tracked and untracked-but-not-ignored ones as
/// git lists them, or, outside a git checkout, every file under `root`
/// except the skipped directories.
fn tree_files(root: &Path) -> Vec<PathBuf> {
    let git = Command::new("git")
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .current_dir(root)
        .output();
    if let Ok(out) = git
        && out.status.success()
    {
        return out
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| root.join(String::from_utf8_lossy(p).as_ref()))
            .filter(|p| p.is_file())
            .collect();
    }
    let mut files = Vec::new();
    walk(root, &mut files);
    files
}

fn walk(dir: &Path, files: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("read {}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("a directory entry").path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            if !SKIP_DIRS.contains(&name) {
                walk(&path, files);
            }
        } else if path.is_file() {
            files.push(path);
        }
    }
}

/// `file: line N: needle` for every occurrence of a needle in `files`.
fn offences(root: &Path, files: &[PathBuf]) -> Vec<String> {
    let needles = needles();
    let mut found = Vec::new();
    for file in files {
        let bytes = std::fs::read(file).unwrap_or_else(|e| panic!("read {}: {e}", file.display()));
        let text = String::from_utf8_lossy(&bytes);
        for (n, line) in text.lines().enumerate() {
            for needle in &needles {
                if line.contains(needle.as_str()) {
                    let rel = file.strip_prefix(root).unwrap_or(file);
                    found.push(format!("{}: line {}: {needle}", rel.display(), n + 1));
                }
            }
        }
    }
    found
}

#[test]
fn no_file_reads_or_links_a_shared_folder_outside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = tree_files(root);
    assert!(
        files.iter().any(|f| f.ends_with("Cargo.toml")) && files.len() > 50,
        "the tree walk found too few files ({}): is {} the checkout?",
        files.len(),
        root.display()
    );
    let found = offences(root, &files);
    assert!(
        found.is_empty(),
        "the repository must stand alone, but these files refer to a shared folder \
         outside it; move what they need into the repository (tests/data/, docs/):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_check_finds_a_planted_reference_and_skips_build_output() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    std::fs::create_dir_all(root.join("docs")).unwrap();
    std::fs::create_dir_all(root.join("target/debug")).unwrap();
    std::fs::write(root.join("Cargo.toml"), "[package]\n").unwrap();
    let shared = "shared";
    std::fs::write(
        root.join("docs/a.md"),
        format!("fine\nsee [spec](../{shared}/SPEC.md)\n"),
    )
    .unwrap();
    std::fs::write(root.join("docs/b.md"), "nothing here\n").unwrap();
    std::fs::write(
        root.join("target/debug/out.txt"),
        format!("/work/{shared}/x"),
    )
    .unwrap();
    let mut files = Vec::new();
    walk(root, &mut files);
    assert_eq!(files.len(), 3, "{files:?}");
    let found = offences(root, &files);
    assert_eq!(
        found,
        vec![
            format!("docs/a.md: line 2: ../{shared}"),
            format!("docs/a.md: line 2: /{shared}/"),
        ]
    );
}
