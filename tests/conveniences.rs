//! The small commands users expect: `crto list`, `crto completions`, and
//! `--require-success`'s exit code for scripts and CI.

mod common;

use common::{assert_ok, crto};

fn stdout_of(args: &[&str]) -> String {
    let out = crto().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn list_names_every_task_method_and_provider_with_what_it_is() {
    let tasks = stdout_of(&["list", "tasks"]);
    for kind in crto::sim::TaskKind::ALL {
        let line = tasks
            .lines()
            .find(|l| l.starts_with(kind.name()))
            .unwrap_or_else(|| panic!("no {kind} in:\n{tasks}"));
        let spec = kind.spec();
        assert!(
            line.contains(&format!("horizon {}", spec.horizon)),
            "{line}"
        );
        assert!(
            line.contains(&format!("<= {} m", spec.success_threshold)),
            "{line}"
        );
        let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(kind.scene_file());
        assert!(scene.is_file(), "{line} names a scene that is not there");
    }
    assert!(tasks.lines().any(|l| l.starts_with("custom ")), "{tasks}");
    let methods = stdout_of(&["list", "methods"]);
    assert_eq!(
        methods
            .lines()
            .map(|l| l.split_whitespace().next().unwrap())
            .collect::<Vec<_>>(),
        ["crto", "lgc", "lcct"]
    );
    let providers = stdout_of(&["list", "providers"]);
    let oracle = providers.lines().find(|l| l.starts_with("oracle")).unwrap();
    assert!(
        oracle.contains("not an LLM") && oracle.contains("privileged"),
        "{oracle}"
    );
    for name in ["openai", "feedback", "still", "replay"] {
        assert!(
            providers.lines().any(|l| l.starts_with(name)),
            "no {name} in:\n{providers}"
        );
    }
    // Every listed provider is one a workflow accepts.
    for line in providers.lines() {
        let name = line.split_whitespace().next().unwrap();
        let check = crto()
            .args(["check", "workflows/button-press-crto.toml", "--set"])
            .arg(format!("llm.provider=\"{name}\""))
            .args(["--set", "llm.replay=\"workflows/base.toml\""])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&check.stderr);
        assert!(!stderr.contains("unknown value"), "{name}: {stderr}");
    }
}

#[test]
fn completions_are_generated_for_bash_zsh_and_fish() {
    for shell in ["bash", "zsh", "fish"] {
        let script = stdout_of(&["completions", shell]);
        for word in ["crto", "sweep", "compare", "resume", "require-success"] {
            assert!(script.contains(word), "{shell}: no {word:?}");
        }
    }
}

#[test]
fn require_success_exits_1_when_the_final_controller_falls_short() {
    let out = tempfile::tempdir().unwrap();
    // 20 steps are too short for the button: the final success is low.
    let run = crto()
        .args(["run", "workflows/button-press-lgc.toml", "--headless"])
        .args(["--set", "task.horizon=20", "--set", "lqr.iterations=1"])
        .args(["--require-success", "0.9", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    let dir = common::only_run_dir(out.path());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let rate = summary["final_success_any"].as_f64().unwrap();
    assert!(rate < 0.9, "{summary}");
    assert_eq!(summary["outcome"], "completed", "the run itself completed");
    assert!(
        stderr.contains(&format!(
            "the final controller's success_any {rate:.2} is below --require-success 0.9"
        )),
        "{stderr}"
    );
    // The same run with a bar it clears exits 0.
    let out = tempfile::tempdir().unwrap();
    assert_ok(
        crto()
            .args(["run", "workflows/button-press-lgc.toml", "--headless"])
            .args(["--set", "task.horizon=20", "--set", "lqr.iterations=1"])
            .args(["--require-success", "0", "--out"])
            .arg(out.path()),
    );
}
