//! Generates the MuJoCo bindings from the installed headers (Debian's
//! `libmujoco-dev`, MuJoCo 2.2.2) and links `libmujoco`.
//!
//! The headers' directory defaults to `/usr/include`; set `MUJOCO_INCLUDE_DIR`
//! (the folder that holds `mujoco/mujoco.h`) and `MUJOCO_LIB_DIR` for another
//! installation.

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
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
        .allowlist_function("mj_(loadXML|makeData|deleteData|deleteModel|resetData|step|forward|name2id|id2name|version|versionString)")
        .allowlist_var("mju_user_(error|warning)")
        .allowlist_type("mjModel|mjData|mjtObj|mjtWarning|mjtNum")
        .allowlist_var("mjNEQDATA|mjNWARNING|mjVERSION_HEADER")
        .rustified_enum("mjtObj_|mjtWarning_")
        .derive_default(false)
        .layout_tests(true)
        .generate()
        .expect("bindgen failed on mujoco.h");
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("mujoco.rs");
    bindings
        .write_to_file(&out)
        .expect("writing the MuJoCo bindings");
}
