//! Bad input through the real binary: one clear paragraph on stderr and exit
//! code 2 (the messages themselves are pinned in workflow_errors.rs).

use std::path::Path;
use std::process::Output;

mod common;

fn crto(dir: &Path, args: &[&str]) -> Output {
    common::crto().current_dir(dir).args(args).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).trim_end().to_owned()
}

/// A workflow in a temporary folder that uses the shipped button scene.
fn write_workflow(dir: &Path, body: &str) {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/button_press.xml");
    std::fs::write(
        dir.join("w.toml"),
        format!("name = \"w\"\nmethod = \"lgc\"\n{body}\n").replace("SCENE", scene),
    )
    .unwrap();
}

#[test]
fn config_errors_exit_2_with_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &[&str], &str)] = &[
        (
            "[task]\nkind = \"button-press\"\nscene = \"SCENE\"\n[lqr]\niteratons = 3",
            &[],
            "error: w.toml: lqr.iteratons: unknown key (did you mean `iterations`?)",
        ),
        (
            "[task]\nkind = \"button-press\"\nscene = \"SCENE\"\n[lqr]\niterations = 0",
            &[],
            "error: w.toml: lqr.iterations: invalid value: expected an integer >= 1, found 0",
        ),
        (
            "[task]\nkind = \"button-press\"\nscene = \"missing.xml\"",
            &[],
            "error: w.toml: task.scene: file not found: \"missing.xml\"",
        ),
        (
            "[task]\nkind = \"button-press\"\nscene = \"SCENE\"",
            &["--set", "lqr.iterations"],
            "error: malformed --set \"lqr.iterations\": no `=` between key and value",
        ),
        (
            "[task]\nkind = \"custom\"\nscene = \"SCENE\"\ntcp_sites = [\"leftEndEffector\"]\nobject_site = \"btn_top\"\n\
             goal_site = \"hole\"\ngoal_axis = \"y\"\nsuccess_threshold = 0.02\nhand_init = [0.0, 0.6, 0.2]\n\
             fixture_body = \"box\"\nobject_low = [0.0, 0.85, 0.05]\nobject_high = [0.0, 0.85, 0.05]",
            &[],
            "error: w.toml: task.object_site: unknown site \"btn_top\" in scene",
        ),
    ];
    for (body, extra, expected) in cases {
        write_workflow(dir.path(), body);
        for command in ["check", "run"] {
            let mut args = vec![command, "w.toml"];
            args.extend_from_slice(extra);
            let out = crto(dir.path(), &args);
            let text = stderr(&out);
            assert_eq!(out.status.code(), Some(2), "{command} {body}: {text}");
            assert!(
                text.starts_with(expected),
                "{command}: expected `{expected}`, got `{text}`"
            );
            assert_eq!(text.lines().count(), 1, "one paragraph: {text}");
        }
    }
    // The unknown site's message lists what the scene has.
    let out = crto(dir.path(), &["check", "w.toml"]);
    assert!(stderr(&out).contains("buttonStart"), "{}", stderr(&out));
}

#[test]
fn llm_methods_need_their_prompts() {
    let dir = tempfile::tempdir().unwrap();
    write_workflow(
        dir.path(),
        "[task]\nkind = \"button-press\"\nscene = \"SCENE\"",
    );
    let out = crto(dir.path(), &["run", "w.toml", "--set", "method=\"lcct\""]);
    // lcct needs prompt files: the workflow itself is incomplete first.
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        !dir.path().join("runs").exists(),
        "nothing is written for a refused run"
    );
}

#[test]
fn usage_errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = crto(dir.path(), &["run"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("needs a workflow file"),
        "{}",
        stderr(&out)
    );
    let out = crto(
        dir.path(),
        &["run", "nothing.toml", "--require-success", "2"],
    );
    assert_eq!(out.status.code(), Some(2));
    let out = crto(dir.path(), &["frobnicate"]);
    assert_eq!(out.status.code(), Some(2));
    let out = crto(dir.path(), &["run", "--resume", "no/such/run"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}

#[test]
fn version_names_crto_and_mujoco() {
    let out = crto(Path::new("."), &["--version"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.trim(),
        format!("crto {} (MuJoCo 2.2.2)", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn an_argument_that_is_not_utf8_is_a_usage_error() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let out = common::crto()
        .current_dir(dir.path())
        .args(["check", "w.toml", "--set"])
        .arg(std::ffi::OsStr::from_bytes(b"seed=\xff"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("invalid UTF-8"), "{}", stderr(&out));
}
