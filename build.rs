//! Generates the MuJoCo bindings from the installed headers (Debian's
//! `libmujoco-dev`, MuJoCo 2.2.2) and links `libmujoco`.
//!
//! The headers' directory defaults to `/usr/include`; set `MUJOCO_INCLUDE_DIR`
//! (the folder that holds `mujoco/mujoco.h`) and `MUJOCO_LIB_DIR` for another
//! installation.
//!
//! It also embeds the git commit the binary was built from
//! (`BUILD_GIT_COMMIT`, "unknown" outside a git checkout) for each run's
//! `run.json`.

use std::env;
use std::path::PathBuf;
use std::process::Command;

/// `git rev-parse HEAD`, with `-dirty` when tracked files differ from it.
fn git_commit() -> String {
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
    };
    match git(&["rev-parse", "HEAD"]) {
        Some(commit) if !commit.is_empty() => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{commit}-dirty")
            } else {
                commit
            }
        }
        _ => "unknown".to_owned(),
    }
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    // A new commit, a checkout, or an edit to the sources changes the
    // commit (or its -dirty mark).
    for path in [".git/HEAD", ".git/index", "src"] {
        if std::path::Path::new(path).exists() {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    println!("cargo:rustc-env=BUILD_GIT_COMMIT={}", git_commit());
    println!("cargo:rerun-if-env-changed=MUJOCO_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=MUJOCO_LIB_DIR");

    let include = env::var("MUJOCO_INCLUDE_DIR").unwrap_or_else(|_| "/usr/include".to_owned());
    let header = PathBuf::from(&include).join("mujoco/mujoco.h");
    if !header.exists() {
        panic!(
            "MuJoCo headers not found at {}: install them with `apt-get install -y libmujoco-dev` \
             (Debian 12), or set MUJOCO_INCLUDE_DIR to the folder holding mujoco/mujoco.h",
            header.display()
        );
    }
    println!("cargo:rerun-if-changed={}", header.display());
    if let Ok(dir) = env::var("MUJOCO_LIB_DIR") {
        println!("cargo:rustc-link-search=native={dir}");
    }
    println!("cargo:rustc-link-lib=dylib=mujoco");

    let bindings = bindgen::Builder::default()
        .header(header.to_string_lossy())
        .clang_arg(format!("-I{include}"))
        // Only what crto uses: keeps the generated file (and its layout
        // tests) small.
        .allowlist_function("mj_(loadXML|copyModel|makeData|deleteData|deleteModel|resetData|step|forward|name2id|id2name|version|versionString)")
        // The renderer (sim::render): scene, camera and OpenGL context.
        .allowlist_function("mjv_(defaultCamera|defaultOption|defaultPerturb|defaultScene|makeScene|freeScene|updateScene)")
        .allowlist_function("mjr_(defaultContext|makeContext|freeContext|setBuffer|render|readPixels|overlay)")
        .allowlist_var("mju_user_(error|warning)")
        .allowlist_type("mjModel|mjData|mjtObj|mjtWarning|mjtGeom|mjtNum|mjtEq|mjtTrn")
        .allowlist_type("mjvScene|mjvCamera|mjvOption|mjvPerturb|mjvGLCamera|mjrContext|mjrRect")
        .allowlist_type("mjtCatBit|mjtFramebuffer|mjtFont|mjtFontScale|mjtGridPos|mjtCamera")
        .allowlist_var("mjNEQDATA|mjNWARNING|mjVERSION_HEADER")
        .rustified_enum("mjtObj_|mjtWarning_|mjtGeom_|mjtEq_|mjtTrn_")
        .constified_enum("mjtCatBit_|mjtFramebuffer_|mjtFont_|mjtFontScale_|mjtGridPos_|mjtCamera_")
        .derive_default(false)
        .layout_tests(true)
        .generate()
        .expect("bindgen failed on mujoco.h");
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("mujoco.rs");
    bindings
        .write_to_file(&out)
        .expect("writing the MuJoCo bindings");
}
