//! The shipped scenes, prompts and workflows, embedded in the binary so an
//! installed `crto` (`cargo install --path .`) works from any directory:
//! `crto init` writes them out as a project folder, and the commands that
//! take a scenes folder fall back to the embedded scenes when there is none.

use std::path::{Path, PathBuf};

use include_dir::{Dir, include_dir};

static SCENES: Dir<'_> = include_dir!("$CARGO_MANIFEST_DIR/scenes");
static PROMPTS: Dir<'_> = include_dir!("$CARGO_MANIFEST_DIR/prompts");
static WORKFLOWS: Dir<'_> = include_dir!("$CARGO_MANIFEST_DIR/workflows");

/// The shipped workflow file `name` (e.g. `button-press-crto.toml`).
pub fn workflow(name: &str) -> Option<&'static str> {
    WORKFLOWS.get_file(name).and_then(|f| f.contents_utf8())
}

/// Writes the shipped scenes into `dir/scenes` and the prompts into
/// `dir/prompts`.
pub fn write_scenes_and_prompts(dir: &Path) -> std::io::Result<()> {
    for (sub, assets) in [("scenes", &SCENES), ("prompts", &PROMPTS)] {
        let root = dir.join(sub);
        std::fs::create_dir_all(&root)?;
        assets.extract(&root)?;
    }
    Ok(())
}

/// A folder holding the shipped scenes: `preferred` when it exists, else
/// the embedded scenes written once into a cache folder of this version.
pub fn scenes_dir(preferred: &Path) -> std::io::Result<PathBuf> {
    if preferred.is_dir() {
        return Ok(preferred.to_path_buf());
    }
    let cache = std::env::temp_dir().join(format!("crto-{}-scenes", env!("CARGO_PKG_VERSION")));
    if !cache.join("sawyer.xml").is_file() {
        // Written beside, then renamed: a concurrent crto sees all or none.
        let partial = cache.with_extension(format!("partial-{}", std::process::id()));
        std::fs::create_dir_all(&partial)?;
        SCENES.extract(&partial)?;
        if std::fs::rename(&partial, &cache).is_err() {
            let _ = std::fs::remove_dir_all(&partial);
        }
    }
    Ok(cache)
}
