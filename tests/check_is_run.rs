//! `crto check` finds what `crto run` would stop on: it binds the scene as
//! the run does, builds the LLM phase (prompts rendered, demos read), checks
//! every number's range, and reports a problem in each part in one pass.
//! Each case exits 2 with one short message, and `run` agrees.

use std::path::Path;
use std::process::Output;

mod common;

fn crto(dir: &Path, args: &[&str]) -> Output {
    common::crto().current_dir(dir).args(args).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `check` and `run` of the same workflow both exit 2 with `needle`.
fn both_refuse(dir: &Path, args: &[&str], needle: &str) {
    let check = crto(dir, &[&["check"], args].concat());
    let text = stderr(&check);
    assert_eq!(check.status.code(), Some(2), "check {args:?}: {text}");
    assert!(
        text.contains(needle),
        "check {args:?}: no {needle:?} in: {text}"
    );
    assert!(
        text.len() < 2000,
        "check {args:?}: a {} byte message",
        text.len()
    );
    let out = dir.join("runs");
    let run = crto(
        dir,
        &[&["run", "--headless", "--out", out.to_str().unwrap()], args].concat(),
    );
    let text = stderr(&run);
    assert_eq!(run.status.code(), Some(2), "run {args:?}: {text}");
    assert!(
        text.contains(needle),
        "run {args:?}: no {needle:?} in: {text}"
    );
}

const CUSTOM: &str = r#"name = "w"
method = "lgc"
[task]
kind = "custom"
scene = "noarm.xml"
tcp_sites = ["tcp"]
object_site = "obj"
goal_site = "goal"
goal_axis = "y"
success_threshold = 0.05
hand_init = [0.0, 0.6, 0.2]
fixture_body = "fix"
object_low = [0.0, 0.5, 0.0]
object_high = [0.0, 0.5, 0.0]
"#;

#[test]
fn a_scene_without_the_arm_fails_check_as_it_fails_run() {
    let dir = tempfile::tempdir().unwrap();
    // Every site and body the workflow names is there, but no arm.
    std::fs::write(
        dir.path().join("noarm.xml"),
        r#"<mujoco><worldbody><site name="tcp"/><site name="obj" pos="0 0.5 0"/>
           <site name="goal" pos="0 0.6 0"/><body name="fix" mocap="true"/></worldbody></mujoco>"#,
    )
    .unwrap();
    std::fs::write(dir.path().join("w.toml"), CUSTOM).unwrap();
    both_refuse(dir.path(), &["w.toml"], "has no joint named `right_j0`");
}

#[test]
fn a_broken_prompt_template_fails_check() {
    let dir = tempfile::tempdir().unwrap();
    let role = dir.path().join("role.md");
    std::fs::write(&role, "You move the arm. {{ task.name ").unwrap();
    let set = format!("prompts.role=\"{}\"", role.display());
    let repo = env!("CARGO_MANIFEST_DIR");
    let workflow = format!("{repo}/workflows/button-press-crto.toml");
    let check = crto(dir.path(), &["check", &workflow, "--set", &set]);
    let text = stderr(&check);
    assert_eq!(check.status.code(), Some(2), "{text}");
    assert!(text.contains("role.md"), "{text}");
    // An undefined variable too.
    std::fs::write(&role, "You move the arm towards {{ no_such_fact }}.").unwrap();
    let check = crto(dir.path(), &["check", &workflow, "--set", &set]);
    let text = stderr(&check);
    assert_eq!(check.status.code(), Some(2), "{text}");
    assert!(
        text.contains("no_such_fact") || text.contains("undefined"),
        "{text}"
    );
    // Demos that are not JSON lines.
    let demos = dir.path().join("demos.jsonl");
    std::fs::write(&demos, "{\"not\": \"a demo\"\n").unwrap();
    let set = format!("prompts.demos=\"{}\"", demos.display());
    let check = crto(dir.path(), &["check", &workflow, "--set", &set]);
    let text = stderr(&check);
    assert_eq!(check.status.code(), Some(2), "{text}");
    assert!(text.contains("demos.jsonl line 1"), "{text}");
}

#[test]
fn numbers_out_of_range_are_reported_together_and_briefly() {
    let dir = tempfile::tempdir().unwrap();
    let repo = env!("CARGO_MANIFEST_DIR");
    let workflow = format!("{repo}/workflows/button-press-crto.toml");
    let long_name = format!("name={}", "x".repeat(100_000));
    let out = crto(
        dir.path(),
        &[
            "check",
            &workflow,
            "--set",
            "llm.temperature=7.5",
            "--set",
            "lqr.init_var=1e308",
            "--set",
            &long_name,
        ],
    );
    let text = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{text:.400}");
    assert!(text.contains("3 problems"), "{text:.2000}");
    for needle in [
        "llm.temperature",
        "found 7.5",
        "lqr.init_var",
        "found 1e308",
        "(100005 bytes)",
    ] {
        assert!(text.contains(needle), "no {needle:?} in {text:.2000}");
    }
    assert!(text.len() < 2000, "a {} byte message", text.len());
}

#[test]
fn a_malformed_base_url_and_the_oracle_on_a_custom_task_fail_check() {
    let dir = tempfile::tempdir().unwrap();
    let repo = env!("CARGO_MANIFEST_DIR");
    let workflow = format!("{repo}/workflows/button-press-crto.toml");
    both_refuse(
        dir.path(),
        &[
            &workflow,
            "--set",
            "llm.base_url=\"http://[::1\"",
            "--set",
            "llm.provider=\"openai\"",
        ],
        "llm.base_url",
    );
    // The button scene as a custom task: valid, but it has no expert.
    let prompts = format!("{repo}/prompts");
    std::fs::write(
        dir.path().join("custom.toml"),
        format!(
            r#"name = "c"
method = "crto"
[task]
kind = "custom"
scene = "{repo}/scenes/button_press.xml"
tcp_sites = ["rightEndEffector", "leftEndEffector"]
object_site = "buttonStart"
goal_site = "hole"
goal_axis = "y"
success_threshold = 0.02
hand_init = [0.0, 0.6, 0.2]
fixture_body = "box"
object_low = [0.0, 0.85, 0.05]
object_high = [0.0, 0.85, 0.05]
[prompts]
role = "{prompts}/common/role.md"
state_space = "{prompts}/common/state_space.md"
action_space = "{prompts}/common/action_space.md"
feedback = "{prompts}/common/feedback.md"
task = "{prompts}/button-press/task.md"
demos = "{prompts}/button-press/demos.jsonl"
[llm]
provider = "oracle"
"#
        ),
    )
    .unwrap();
    both_refuse(dir.path(), &["custom.toml"], "llm.provider");
    // With a provider that needs no expert, the same file checks.
    let ok = crto(
        dir.path(),
        &["check", "custom.toml", "--set", "llm.provider=\"feedback\""],
    );
    assert!(ok.status.success(), "{}", stderr(&ok));
}

#[test]
fn an_unknown_crto_variable_says_how_to_unset_it() {
    let dir = tempfile::tempdir().unwrap();
    let repo = env!("CARGO_MANIFEST_DIR");
    let out = common::crto()
        .current_dir(dir.path())
        .args(["check", &format!("{repo}/workflows/button-press-lgc.toml")])
        .env("CRTO_NOT_A_KEY", "1")
        .output()
        .unwrap();
    let text = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("unset CRTO_NOT_A_KEY"), "{text}");
}

#[test]
fn unnamed_finger_actuators_fail_check() {
    // (A fixture that is not a mocap body is placed through the model, not
    // refused: tests/custom_task_keys.rs.)
    let repo = env!("CARGO_MANIFEST_DIR");
    let workflow = format!("{repo}/workflows/button-press-lgc.toml");
    let dir = tempfile::tempdir().unwrap();
    common::edited_scenes(dir.path(), "sawyer.xml", |t| {
        t.replace(r#"<position name="r_close" "#, "<position ")
    });
    let scene = format!(
        "task.scene=\"{}\"",
        dir.path().join("button_press.xml").display()
    );
    both_refuse(dir.path(), &[&workflow, "--set", &scene], "r_close");
}

#[test]
fn a_prompt_file_that_is_not_utf8_fails_check() {
    let dir = tempfile::tempdir().unwrap();
    let role = dir.path().join("role.md");
    std::fs::write(&role, b"You move the arm \xff\xfe.").unwrap();
    let repo = env!("CARGO_MANIFEST_DIR");
    let workflow = format!("{repo}/workflows/button-press-crto.toml");
    let set = format!("prompts.role=\"{}\"", role.display());
    let check = crto(dir.path(), &["check", &workflow, "--set", &set]);
    let text = stderr(&check);
    assert_eq!(check.status.code(), Some(2), "{text}");
    assert!(text.contains("role.md"), "{text}");
}
