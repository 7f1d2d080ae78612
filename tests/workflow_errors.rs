//! The workflow module end to end: every bad input gives its exact message
//! and exit code 2; layers override in order; relative paths resolve against
//! the file that sets them; `to_toml` round-trips; every shipped workflow
//! loads and validates. Each test runs in a `figment::Jail` (its own
//! directory and environment).

use std::path::{Path, PathBuf};

use crto::workflow::{
    self, GoalAxis, Memory, Method, Origin, Overrides, SceneInspector, TaskKind, Workflow,
    WorkflowError,
};
use figment::Jail;

/// A scene inspector that reports fixed names, whatever the scene.
struct FakeScene {
    sites: Vec<String>,
    bodies: Vec<String>,
    joints: Vec<String>,
}

impl FakeScene {
    fn new(sites: &[&str], bodies: &[&str], joints: &[&str]) -> FakeScene {
        let own = |v: &[&str]| v.iter().map(|s| s.to_string()).collect();
        FakeScene {
            sites: own(sites),
            bodies: own(bodies),
            joints: own(joints),
        }
    }

    /// Every site the shipped kinds need.
    fn shipped() -> FakeScene {
        let mut sites: Vec<&str> = Vec::new();
        for kind in [
            TaskKind::ButtonPress,
            TaskKind::DrawerClose,
            TaskKind::WindowClose,
        ] {
            for site in kind.required_sites() {
                if !sites.contains(site) {
                    sites.push(site);
                }
            }
        }
        FakeScene::new(&sites, &[], &[])
    }
}

impl SceneInspector for FakeScene {
    fn sites(&self, _: &Path) -> Result<Vec<String>, String> {
        Ok(self.sites.clone())
    }
    fn bodies(&self, _: &Path) -> Result<Vec<String>, String> {
        Ok(self.bodies.clone())
    }
    fn joints(&self, _: &Path) -> Result<Vec<String>, String> {
        Ok(self.joints.clone())
    }
}

fn button_scene() -> FakeScene {
    FakeScene::new(&["leftEndEffector", "buttonStart", "hole"], &[], &[])
}

fn sets(sets: &[&str]) -> Overrides {
    Overrides {
        sets: sets.iter().map(|s| s.to_string()).collect(),
    }
}

/// A valid LGC workflow on button-press; tests append to it.
const LGC: &str = r#"name = "t"
method = "lgc"

[task]
kind = "button-press"
scene = "scene.xml"
"#;

/// A valid custom-task workflow.
const CUSTOM: &str = r#"name = "c"
method = "lgc"

[task]
kind = "custom"
scene = "scene.xml"
tcp_sites = ["rightEndEffector", "leftEndEffector"]
object_site = "handle"
goal_site = "goal"
goal_axis = "y"
success_threshold = 0.06
hand_init = [0.0, 0.6, 0.2]
fixture_body = "drawer"
object_low = [-0.1, 0.9, 0.04]
object_high = [0.1, 0.9, 0.04]
object_joint = "goal_slidey"
object_joint_init = -0.2
"#;

fn custom_scene() -> FakeScene {
    FakeScene::new(
        &["rightEndEffector", "leftEndEffector", "handle", "goal"],
        &["world", "drawer"],
        &["goal_slidey"],
    )
}

/// Writes `w.toml` and an empty `scene.xml` in the jail, then loads and
/// validates `w.toml`.
fn check_with(
    jail: &mut Jail,
    text: &str,
    overrides: &Overrides,
    scene: &FakeScene,
) -> Result<Workflow, WorkflowError> {
    jail.create_file("w.toml", text).expect("jail file");
    jail.create_file("scene.xml", "").expect("jail file");
    workflow::check(Path::new("w.toml"), overrides, scene)
}

/// The message of the error `text` gives (with the jail's directory as
/// `<dir>`), asserting exit code 2.
fn error_with(jail: &mut Jail, text: &str, overrides: &Overrides, scene: &FakeScene) -> String {
    let error =
        check_with(jail, text, overrides, scene).expect_err("the workflow must be rejected");
    assert_eq!(error.exit_code(), 2, "{error}");
    let dir = jail.directory().display().to_string();
    error.to_string().replace(&dir, "<dir>")
}

fn error(jail: &mut Jail, text: &str) -> String {
    error_with(jail, text, &Overrides::default(), &button_scene())
}

// `Jail::expect_with` takes a closure returning figment's (large) error type.
#[allow(clippy::result_large_err)]
fn jail(f: impl FnOnce(&mut Jail)) {
    Jail::expect_with(|j| {
        f(j);
        Ok(())
    });
}

#[test]
fn workflow_types_cross_threads() {
    fn send_sync<T: Send + Sync + 'static>() {}
    send_sync::<Workflow>();
    send_sync::<WorkflowError>();
}

// ---- bad input: exact messages ------------------------------------------

#[test]
fn unknown_key_suggests_the_close_one() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}\n[lqr]\niteratons = 3\n")),
            "w.toml: lqr.iteratons: unknown key (did you mean `iterations`?); allowed keys in [lqr]: \
             iterations, samples, kl_step, min_step_mult, max_step_mult, init, init_var, prior, \
             prior_ratio, after_replay, max_clusters, min_samples_per_cluster, max_samples, strength; rename or remove it"
        );
    });
}

#[test]
fn unknown_key_far_from_any_has_no_suggestion() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}\n[run]\nbanana = 3\n")),
            "w.toml: run.banana: unknown key; allowed keys in [run]: out, threads; rename or remove it"
        );
    });
}

#[test]
fn unknown_top_level_table() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}\n[lqrr]\niterations = 3\n")),
            "w.toml: lqrr: unknown key (did you mean `lqr`?); allowed keys at the top level: \
             name, extends, method, seed, task, prompts, llm, cost, lqr, run; rename or remove it"
        );
    });
}

#[test]
fn unknown_key_from_the_environment_names_the_variable() {
    jail(|j| {
        j.set_env("CRTO_LQR__ITERATONS", "3");
        assert_eq!(
            error(j, LGC),
            "w.toml: lqr.iteratons (from environment variable CRTO_LQR__ITERATONS): unknown key \
             (did you mean `iterations`?); allowed keys in [lqr]: iterations, samples, kl_step, \
             min_step_mult, max_step_mult, init, init_var, prior, prior_ratio, after_replay, max_clusters, \
             min_samples_per_cluster, max_samples, strength; rename or remove it"
        );
    });
}

#[test]
fn unknown_key_in_an_extended_file_names_that_file() {
    jail(|j| {
        j.create_file("base.toml", "[cost]\nw_gaol = 1.0\n")
            .unwrap();
        assert_eq!(
            error(j, &format!("extends = \"base.toml\"\n{LGC}")),
            "base.toml: cost.w_gaol: unknown key (did you mean `w_goal`?); allowed keys in [cost]: \
             w_u, w_reach, w_goal, l1, l2, alpha, ramp, final_weight, curvature; rename or remove it"
        );
    });
}

#[test]
fn wrong_type() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}\n[lqr]\niterations = \"ten\"\n")),
            "w.toml: lqr.iterations: wrong type: expected an integer, found a string \"ten\"; \
             write lqr.iterations as an integer"
        );
        assert_eq!(
            error(j, &format!("{LGC}\n[llm]\nstop = 3\n")),
            "w.toml: llm.stop: wrong type: expected an array, found the integer 3; write llm.stop as an array"
        );
        assert_eq!(
            error(j, &format!("{LGC}\n[lqr]\nprior = 3\n")),
            "w.toml: lqr.prior: wrong type: expected a string (one of: none, gmm), found the integer 3; \
             write lqr.prior as a string (one of: none, gmm)"
        );
        assert_eq!(
            error_with(j, LGC, &sets(&["lqr.iterations=1.5"]), &button_scene()),
            "w.toml: lqr.iterations (from --set lqr.iterations=1.5): wrong type: expected an integer, \
             found the number 1.5; write lqr.iterations as an integer"
        );
    });
}

#[test]
fn wrong_type_for_a_path_or_a_table() {
    jail(|j| {
        assert_eq!(
            error(j, &LGC.replace("\"scene.xml\"", "3")),
            "w.toml: task.scene: wrong type: expected a path (a string), found the integer 3; \
             write task.scene as a path (a string)"
        );
        assert_eq!(
            error_with(
                j,
                &CUSTOM.replace("[0.0, 0.6, 0.2]", "[0.0, 0.6]"),
                &Overrides::default(),
                &custom_scene()
            ),
            "w.toml: task.hand_init: wrong type: expected an array of length 3, found an array of length 2; \
             write task.hand_init as an array of length 3"
        );
        assert_eq!(
            error_with(j, LGC, &sets(&["task=3"]), &button_scene()),
            "w.toml: task (from --set task=3): wrong type: expected a table, found the integer 3; \
             write task as a table"
        );
        assert_eq!(
            error(j, &format!("extends = 3\n{LGC}")),
            "w.toml: extends: wrong type: expected a string (the path of another workflow file), found the \
             integer 3; write extends as a string (the path of another workflow file)"
        );
    });
}

#[test]
fn negative_integer_for_an_unsigned_key() {
    jail(|j| {
        assert_eq!(
            error(j, &LGC.replace("method", "seed = -1\nmethod")),
            "w.toml: seed: invalid value: expected a non-negative integer, found the integer -1; \
             set seed to a non-negative integer"
        );
    });
}

#[test]
fn missing_required_keys() {
    jail(|j| {
        assert_eq!(
            error(j, &LGC.replace("scene = \"scene.xml\"\n", "")),
            "w.toml: task.scene: missing required key; expected the path of an MJCF scene file; \
             add scene = \"../scenes/button_press.xml\" under [task]"
        );
        assert_eq!(
            error(j, "name = \"t\"\n"),
            "w.toml: task: missing required key; expected a [task] table with kind and scene; \
             add a table [task] with kind = \"button-press\" and scene = \"../scenes/button_press.xml\""
        );
        assert_eq!(
            error(j, &LGC.replace("name = \"t\"\n", "")),
            "w.toml: name: missing required key; expected a string naming the workflow; \
             add name = \"my-workflow\" at the top of the file"
        );
    });
}

#[test]
fn missing_keys_required_by_the_method_or_kind() {
    jail(|j| {
        assert_eq!(
            error(j, &LGC.replace("lgc", "crto")),
            "w.toml: prompts.role: missing required key (required by method = \"crto\"); \
             expected the path of a prompt file; add role = \"../prompts/button-press/role.md\" under [prompts]"
        );
        assert_eq!(
            error_with(
                j,
                &CUSTOM.replace("goal_axis = \"y\"\n", ""),
                &Overrides::default(),
                &custom_scene()
            ),
            "w.toml: task.goal_axis: missing required key (required by kind = \"custom\"); \
             expected one of: x, y, z, all; add goal_axis = \"y\" under [task]"
        );
        assert_eq!(
            error_with(j, LGC, &sets(&["method=lcct"]), &button_scene()),
            "w.toml: prompts.role: missing required key (required by method = \"lcct\"); \
             expected the path of a prompt file; add role = \"../prompts/button-press/role.md\" under [prompts]"
        );
    });
}

#[test]
fn custom_keys_are_rejected_for_shipped_kinds() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}object_site = \"x\"\n")),
            "w.toml: task.object_site: key not allowed for kind \"button-press\"; the shipped tasks fix \
             their sites, threshold and ranges; remove the key, or use kind = \"custom\""
        );
    });
}

#[test]
fn unknown_enum_value_lists_the_allowed_values() {
    jail(|j| {
        assert_eq!(
            error(j, &LGC.replace("\"lgc\"", "\"lqg\"")),
            "w.toml: method: unknown value \"lqg\"; allowed: crto, lgc, lcct; use one of the allowed values"
        );
        assert_eq!(
            error(j, &LGC.replace("button-press", "buton-press")),
            "w.toml: task.kind: unknown value \"buton-press\" (did you mean `button-press`?); \
             allowed: button-press, drawer-close, window-close, custom; use one of the allowed values"
        );
        assert_eq!(
            error_with(j, LGC, &sets(&["llm.constrain=json"]), &button_scene()),
            "w.toml: llm.constrain (from --set llm.constrain=json): unknown value \"json\"; \
             allowed: grammar, json_schema, none; use one of the allowed values"
        );
        assert_eq!(
            error(j, &format!("{LGC}\n[llm]\nmemory = \"last:0\"\n")),
            "w.toml: llm.memory: invalid value: expected \"all\" or \"last:N\" with N >= 1, found a string \
             \"last:0\"; set llm.memory to \"all\" or \"last:N\" with N >= 1"
        );
    });
}

#[test]
fn missing_scene_file_names_the_path_as_written_and_resolved() {
    jail(|j| {
        assert_eq!(
            error(j, &LGC.replace("scene.xml", "../scenes/none.xml")),
            format!(
                "w.toml: task.scene: file not found: \"../scenes/none.xml\" (resolved to {}); create the \
                 file or fix the path (a relative path is relative to the file that sets it)",
                j.directory()
                    .parent()
                    .unwrap()
                    .join("scenes/none.xml")
                    .display()
            )
        );
    });
}

#[test]
fn unknown_site_lists_the_scene_sites() {
    jail(|j| {
        let text = CUSTOM.replace("object_site = \"handle\"", "object_site = \"btn_top\"");
        assert_eq!(
            error_with(j, &text, &Overrides::default(), &custom_scene()),
            "w.toml: task.object_site: unknown site \"btn_top\" in scene <dir>/scene.xml; the scene defines: \
             rightEndEffector, leftEndEffector, handle, goal; use one of the scene's sites"
        );
        let text = CUSTOM.replace("fixture_body = \"drawer\"", "fixture_body = \"drawr\"");
        assert_eq!(
            error_with(j, &text, &Overrides::default(), &custom_scene()),
            "w.toml: task.fixture_body: unknown body \"drawr\" in scene <dir>/scene.xml; the scene defines: \
             world, drawer; use one of the scene's bodies"
        );
    });
}

#[test]
fn custom_task_checks() {
    jail(|j| {
        let text = CUSTOM.replace(
            "object_high = [0.1, 0.9, 0.04]",
            "object_high = [0.1, 0.8, 0.04]",
        );
        assert_eq!(
            error_with(j, &text, &Overrides::default(), &custom_scene()),
            "w.toml: task.object_high: invalid value: expected every coordinate >= task.object_low's \
             [-0.1, 0.9, 0.04], found [0.1, 0.8, 0.04]; swap or fix the bounds of the object's range"
        );
        let text = CUSTOM.replace("\"leftEndEffector\"]", "\"hand\"]");
        assert_eq!(
            error_with(j, &text, &Overrides::default(), &custom_scene()),
            "w.toml: task.tcp_sites: unknown site \"hand\" in scene <dir>/scene.xml; the scene defines: \
             rightEndEffector, leftEndEffector, handle, goal; use one of the scene's sites"
        );
        assert_eq!(
            error_with(
                j,
                CUSTOM,
                &sets(&["task.object_joint=slide"]),
                &custom_scene()
            ),
            "w.toml: task.object_joint (from --set task.object_joint=slide): unknown joint \"slide\" in \
             scene <dir>/scene.xml; the scene defines: goal_slidey; use one of the scene's joints"
        );
        assert_eq!(
            error_with(
                j,
                CUSTOM,
                &sets(&["task.success_threshold=0"]),
                &custom_scene()
            ),
            "w.toml: task.success_threshold (from --set task.success_threshold=0): invalid value: expected \
             a number > 0, found 0; set task.success_threshold to a positive number"
        );
    });
}

/// An inspector whose scene cannot be read.
struct BrokenScene;

impl SceneInspector for BrokenScene {
    fn sites(&self, _: &Path) -> Result<Vec<String>, String> {
        Err("XML error: unexpected end of file".into())
    }
    fn bodies(&self, _: &Path) -> Result<Vec<String>, String> {
        Err("unused".into())
    }
    fn joints(&self, _: &Path) -> Result<Vec<String>, String> {
        Err("unused".into())
    }
}

#[test]
fn unreadable_scene() {
    jail(|j| {
        j.create_file("w.toml", LGC).unwrap();
        j.create_file("scene.xml", "").unwrap();
        let error =
            workflow::check(Path::new("w.toml"), &Overrides::default(), &BrokenScene).unwrap_err();
        assert_eq!(error.exit_code(), 2);
        assert_eq!(
            error
                .to_string()
                .replace(&j.directory().display().to_string(), "<dir>"),
            "w.toml: task.scene: cannot read the scene <dir>/scene.xml: XML error: unexpected end of file; \
             check that it is a valid MJCF file"
        );
    });
}

#[test]
fn llm_checks() {
    jail(|j| {
        for p in [
            "role",
            "state_space",
            "action_space",
            "feedback",
            "task",
            "demos",
        ] {
            j.create_file(format!("{p}.md"), "").unwrap();
        }
        let crto = format!(
            "{}\n[prompts]\nrole = \"role.md\"\nstate_space = \"state_space.md\"\n\
             action_space = \"action_space.md\"\nfeedback = \"feedback.md\"\ntask = \"task.md\"\n\
             demos = \"demos.md\"\n",
            LGC.replace("lgc", "crto")
        );
        check_with(j, &crto, &Overrides::default(), &button_scene()).unwrap();
        assert_eq!(
            error_with(j, &crto, &sets(&["llm.provider=replay"]), &button_scene()),
            "w.toml: llm.replay: missing required key (required by llm.provider = \"replay\"); expected the \
             path of a previous run's llm.jsonl; add replay = \"runs/<name>/<run>/llm.jsonl\" under [llm]"
        );
        assert_eq!(
            error_with(
                j,
                &crto,
                &sets(&["llm.provider=replay", "llm.replay=old/llm.jsonl"]),
                &button_scene()
            ),
            "w.toml: llm.replay (from --set llm.replay=old/llm.jsonl): file not found: \"old/llm.jsonl\" \
             (resolved to <dir>/old/llm.jsonl); create the file or fix the path (a relative path from the \
             environment or --set is relative to the current directory)"
        );
        assert_eq!(
            error_with(j, &crto, &sets(&["llm.steps=201"]), &button_scene()),
            "w.toml: llm.steps (from --set llm.steps=201): invalid value: expected an integer <= \
             task.horizon (200), found 201; shorten the LLM phase or lengthen the horizon"
        );
        assert_eq!(
            error_with(
                j,
                &crto.replace("task.md", "none.md"),
                &Overrides::default(),
                &button_scene()
            ),
            "w.toml: prompts.task: file not found: \"none.md\" (resolved to <dir>/none.md); create the \
             file or fix the path (a relative path is relative to the file that sets it)"
        );
    });
}

#[test]
fn shipped_kind_needs_its_sites() {
    jail(|j| {
        assert_eq!(
            error_with(
                j,
                LGC,
                &Overrides::default(),
                &FakeScene::new(&["hole", "goal"], &[], &[])
            ),
            "w.toml: task.scene: the scene <dir>/scene.xml lacks the sites leftEndEffector, buttonStart \
             that kind \"button-press\" needs; the scene defines: hole, goal; use a button-press scene, \
             or kind = \"custom\" and name its sites"
        );
    });
}

#[test]
fn iterations_zero_from_each_layer() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}\n[lqr]\niterations = 0\n")),
            "w.toml: lqr.iterations: invalid value: expected an integer >= 1, found 0; set lqr.iterations to 1 or more"
        );
        assert_eq!(
            error_with(j, LGC, &sets(&["lqr.iterations=0"]), &button_scene()),
            "w.toml: lqr.iterations (from --set lqr.iterations=0): invalid value: expected an integer >= 1, \
             found 0; set lqr.iterations to 1 or more"
        );
        j.set_env("CRTO_LQR__ITERATIONS", "0");
        assert_eq!(
            error(j, LGC),
            "w.toml: lqr.iterations (from environment variable CRTO_LQR__ITERATIONS): invalid value: \
             expected an integer >= 1, found 0; set lqr.iterations to 1 or more"
        );
    });
}

#[test]
fn iterations_zero_in_an_extended_file_names_that_file() {
    jail(|j| {
        j.create_dir("common").unwrap();
        j.create_file("common/base.toml", "[lqr]\niterations = 0\n")
            .unwrap();
        assert_eq!(
            error(j, &format!("extends = \"common/base.toml\"\n{LGC}")),
            "common/base.toml: lqr.iterations: invalid value: expected an integer >= 1, found 0; \
             set lqr.iterations to 1 or more"
        );
    });
}

#[test]
fn negative_weight() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}\n[cost]\nw_goal = -1.0\n")),
            "w.toml: cost.w_goal: invalid value: expected a number >= 0, found -1; weights cannot be \
             negative: set cost.w_goal to 0 or more (0 switches the term off)"
        );
    });
}

#[test]
fn other_ranges() {
    jail(|j| {
        let cases = [
            (
                "lqr.samples=1",
                "w.toml: lqr.samples (from --set lqr.samples=1): invalid value: expected an integer >= 2, found 1; set lqr.samples to 2 or more",
            ),
            (
                "lqr.prior_ratio=1.5",
                "w.toml: lqr.prior_ratio (from --set lqr.prior_ratio=1.5): invalid value: expected a number in 0..=1, found 1.5; set lqr.prior_ratio to the share of initial rollouts that replay the LLM trajectory, from 0 to 1",
            ),
            (
                "cost.alpha=0",
                "w.toml: cost.alpha (from --set cost.alpha=0): invalid value: expected a number > 0, found 0; set cost.alpha to a positive number",
            ),
            (
                "task.horizon=0",
                "w.toml: task.horizon (from --set task.horizon=0): invalid value: expected an integer >= 1, found 0; set task.horizon to 1 or more",
            ),
            (
                "lqr.init_var=-0.1",
                "w.toml: lqr.init_var (from --set lqr.init_var=-0.1): invalid value: expected a number > 0, found -0.1; set lqr.init_var to a positive number",
            ),
        ];
        for (set, message) in cases {
            assert_eq!(error_with(j, LGC, &sets(&[set]), &button_scene()), message);
        }
    });
}

#[test]
fn malformed_set() {
    jail(|j| {
        let cases = [
            (
                "lqr.iterations",
                "malformed --set \"lqr.iterations\": no `=` between key and value; write --set key.path=value, e.g. --set lqr.iterations=5",
            ),
            (
                "=3",
                "malformed --set \"=3\": the key is empty; write --set key.path=value, e.g. --set lqr.iterations=5",
            ),
            (
                "lqr..iterations=3",
                "malformed --set \"lqr..iterations=3\": a part of the key path is empty; write --set key.path=value, e.g. --set lqr.iterations=5",
            ),
            (
                "lqr.it ers=3",
                "malformed --set \"lqr.it ers=3\": the key contains ' '; keys are letters, digits, `_` and `-`; write --set key.path=value, e.g. --set lqr.iterations=5",
            ),
        ];
        for (set, message) in cases {
            assert_eq!(error_with(j, LGC, &sets(&[set]), &button_scene()), message);
        }
    });
}

#[test]
fn malformed_environment_variable() {
    jail(|j| {
        j.set_env("CRTO_LQR____ITERATIONS", "3");
        assert_eq!(
            error(j, LGC),
            "malformed environment variable CRTO_LQR____ITERATIONS: a part of the key path is empty; \
             name it CRTO_<TABLE>__<KEY>, e.g. CRTO_LQR__ITERATIONS=5, or unset it"
        );
    });
}

#[test]
fn extends_cycle() {
    jail(|j| {
        j.create_file("a.toml", "extends = \"b.toml\"\n").unwrap();
        j.create_file("b.toml", "extends = \"w.toml\"\n").unwrap();
        assert_eq!(
            error(j, &format!("extends = \"a.toml\"\n{LGC}")),
            "b.toml: extends: extends cycle: w.toml -> a.toml -> b.toml -> w.toml; remove one of the extends"
        );
    });
}

#[test]
fn extends_missing_file() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("extends = \"nope.toml\"\n{LGC}")),
            "w.toml: extends: file not found: \"nope.toml\" (resolved to <dir>/nope.toml); create the file \
             or fix the path (a relative path is relative to the file that sets it)"
        );
    });
}

#[test]
fn toml_syntax_error() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}horizon = = 3\n")),
            "w.toml: invalid TOML at line 7, column 11: extra `=`, expected nothing; fix the syntax"
        );
    });
}

#[test]
fn missing_workflow_file() {
    jail(|_| {
        let error = workflow::load(Path::new("none.toml"), &Overrides::default()).unwrap_err();
        assert_eq!(error.exit_code(), 2);
        assert!(
            error
                .to_string()
                .starts_with("none.toml: cannot read the workflow file "),
            "{error}"
        );
    });
}

// ---- layering -----------------------------------------------------------

#[test]
fn layers_override_in_order() {
    jail(|j| {
        let scene = button_scene();
        let none = Overrides::default();
        // Built-in defaults.
        let w = check_with(j, LGC, &none, &scene).unwrap();
        assert_eq!((w.lqr.iterations, w.lqr.samples, w.seed), (10, 5, 1));
        assert_eq!(w.origins.origin("lqr.iterations"), Some(&Origin::Default));
        // extends < defaults.
        j.create_file(
            "base.toml",
            "seed = 7\n[lqr]\niterations = 2\nsamples = 3\n",
        )
        .unwrap();
        let with_base = format!("extends = \"base.toml\"\n{LGC}");
        let w = check_with(j, &with_base, &none, &scene).unwrap();
        assert_eq!((w.lqr.iterations, w.lqr.samples, w.seed), (2, 3, 7));
        assert_eq!(
            w.origins.origin("lqr.iterations"),
            Some(&Origin::File("base.toml".into()))
        );
        // The file < extends.
        let text = format!("{with_base}\n[lqr]\niterations = 4\n");
        let w = check_with(j, &text, &none, &scene).unwrap();
        assert_eq!((w.lqr.iterations, w.lqr.samples, w.seed), (4, 3, 7));
        assert_eq!(
            w.origins.origin("lqr.iterations"),
            Some(&Origin::File("w.toml".into()))
        );
        // Environment < the file.
        j.set_env("CRTO_LQR__ITERATIONS", "5");
        let w = check_with(j, &text, &none, &scene).unwrap();
        assert_eq!((w.lqr.iterations, w.lqr.samples, w.seed), (5, 3, 7));
        assert_eq!(
            w.origins.origin("lqr.iterations"),
            Some(&Origin::Env("CRTO_LQR__ITERATIONS".into()))
        );
        // --set < environment; a later --set wins.
        let w = check_with(
            j,
            &text,
            &sets(&["lqr.iterations=9", "lqr.iterations=6"]),
            &scene,
        )
        .unwrap();
        assert_eq!((w.lqr.iterations, w.lqr.samples, w.seed), (6, 3, 7));
        assert_eq!(
            w.origins.origin("lqr.iterations"),
            Some(&Origin::Set("lqr.iterations=6".into()))
        );
    });
}

#[test]
fn set_and_env_values_are_toml_or_bare_strings() {
    jail(|j| {
        j.set_env("CRTO_LLM__BASE_URL", "http://localhost:9/v1");
        let o = sets(&[
            "llm.model=gpt-4o",
            "llm.stop=[\"\\n\", \"end\"]",
            "llm.temperature = 0.5",
            "llm.memory=last:3",
            "lqr={ samples = 8 }",
            "name=\"with space\"",
        ]);
        let w = check_with(j, LGC, &o, &button_scene()).unwrap();
        assert_eq!(w.llm.model, "gpt-4o");
        assert_eq!(w.llm.stop, ["\n", "end"]);
        assert_eq!(w.llm.temperature, 0.5);
        assert_eq!(w.llm.memory, Memory::Last(3.try_into().unwrap()));
        assert_eq!(w.llm.base_url, "http://localhost:9/v1");
        assert_eq!(w.lqr.samples, 8);
        assert_eq!(w.lqr.iterations, 10);
        assert_eq!(w.name, "with space");
    });
}

// ---- relative paths -----------------------------------------------------

#[test]
fn paths_resolve_against_the_file_that_sets_them() {
    jail(|j| {
        let dir = j.directory().to_path_buf();
        for d in ["common", "flows", "scenes", "prompts"] {
            j.create_dir(d).unwrap();
        }
        j.create_file("scenes/s.xml", "").unwrap();
        for p in [
            "role.md",
            "state_space.md",
            "action_space.md",
            "feedback.md",
            "task.md",
            "demos.jsonl",
        ] {
            j.create_file(format!("prompts/{p}"), "").unwrap();
        }
        // The base, in another directory, sets the scene and two prompts.
        j.create_file(
            "common/base.toml",
            "[task]\nkind = \"button-press\"\nscene = \"../scenes/s.xml\"\n\
             [prompts]\nrole = \"../prompts/role.md\"\ndemos = \"../prompts/demos.jsonl\"\n",
        )
        .unwrap();
        j.create_file(
            "flows/f.toml",
            "extends = \"../common/base.toml\"\nname = \"f\"\n[prompts]\n\
             state_space = \"../prompts/state_space.md\"\naction_space = \"../prompts/action_space.md\"\n\
             feedback = \"../prompts/feedback.md\"\ntask = \"../prompts/task.md\"\n",
        )
        .unwrap();
        let w = workflow::check(
            Path::new("flows/f.toml"),
            &Overrides::default(),
            &button_scene(),
        )
        .unwrap();
        assert_eq!(w.method, Method::Crto);
        assert_eq!(w.task.scene, dir.join("scenes/s.xml"));
        assert_eq!(
            w.prompts.role.as_deref(),
            Some(dir.join("prompts/role.md").as_path())
        );
        assert_eq!(
            w.prompts.task.as_deref(),
            Some(dir.join("prompts/task.md").as_path())
        );
        assert_eq!(
            w.extends.as_deref(),
            Some(dir.join("common/base.toml").as_path())
        );
        assert_eq!(
            w.origins.origin("task.scene"),
            Some(&Origin::File("common/base.toml".into()))
        );
        assert_eq!(w.origins.written("task.scene"), Some("../scenes/s.xml"));
        // From --set, a relative path is relative to the current directory.
        let w = workflow::load(
            Path::new("flows/f.toml"),
            &sets(&["task.scene=scenes/s.xml"]),
        )
        .unwrap();
        assert_eq!(w.task.scene, dir.join("scenes/s.xml"));
    });
}

// ---- printing -----------------------------------------------------------

#[test]
fn to_toml_round_trips() {
    jail(|j| {
        let o = sets(&[
            "llm.memory=last:4",
            "cost.ramp=final_only",
            "lqr.prior=none",
        ]);
        let original = check_with(j, CUSTOM, &o, &custom_scene()).unwrap();
        assert_eq!(original.task.goal_axis, Some(GoalAxis::Y));
        let text = original.to_toml();
        assert!(!text.contains("extends"), "{text}");
        j.create_dir("elsewhere").unwrap();
        j.create_file("elsewhere/resolved.toml", &text).unwrap();
        let again = workflow::check(
            Path::new("elsewhere/resolved.toml"),
            &Overrides::default(),
            &custom_scene(),
        )
        .unwrap();
        assert_eq!(again, original);
        assert_eq!(again.to_toml(), text);
        // The types are plain serde: any format reads them back.
        let plain: Workflow = toml::from_str(&text).unwrap();
        assert_eq!(plain, original);
        let json: Workflow =
            serde_json::from_str(&serde_json::to_string(&original).unwrap()).unwrap();
        assert_eq!(json, original);
    });
}

#[test]
fn to_toml_prints_every_table() {
    jail(|j| {
        let text = check_with(j, LGC, &Overrides::default(), &button_scene())
            .unwrap()
            .to_toml();
        let dir = j.directory().display().to_string();
        let text = text.replace(&dir, "<dir>");
        assert_eq!(
            text,
            r#"name = "t"
method = "lgc"
seed = 1

[task]
kind = "button-press"
scene = "<dir>/scene.xml"
horizon = 200

[prompts]

[llm]
provider = "openai"
base_url = "http://127.0.0.1:8080/v1"
model = "smollm2-135m-instruct"
api_key_env = "OPENAI_API_KEY"
temperature = 0.0
seed = 0
max_tokens = 48
stop = []
timeout_s = 60
retries = 3
repairs = 2
steps = 20
memory = "all"
constrain = "grammar"

[cost]
w_u = 1.0
w_reach = 1.0
w_goal = 1.0
l1 = 1.0
l2 = 1.0
alpha = 0.0001
ramp = "constant"
final_weight = 1.0
curvature = "non_negative"

[lqr]
iterations = 10
samples = 5
kl_step = 0.2
min_step_mult = 0.01
max_step_mult = 10.0
init = "lqr"
init_var = 0.5
prior = "gmm"
prior_ratio = 1.0
after_replay = "hold_end"
max_clusters = 20
min_samples_per_cluster = 40
max_samples = 20
strength = 1.0

[run]
out = "runs"
threads = 0
"#
        );
    });
}

// ---- tasks --------------------------------------------------------------

#[test]
fn custom_task_loads_with_every_part() {
    jail(|j| {
        let w = check_with(j, CUSTOM, &Overrides::default(), &custom_scene()).unwrap();
        let custom = w.task.custom().expect("a complete custom task");
        assert_eq!(custom.tcp_sites, ["rightEndEffector", "leftEndEffector"]);
        assert_eq!(custom.object_low, [-0.1, 0.9, 0.04]);
        assert_eq!(custom.object_joint, Some(("goal_slidey".to_string(), -0.2)));
        assert_eq!(custom.goal_axis, GoalAxis::Y);
    });
}

// ---- shipped workflows --------------------------------------------------

fn shipped_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("workflows")
}

#[test]
fn every_shipped_workflow_checks() {
    jail(|j| {
        j.create_dir("workflows").unwrap();
        j.create_dir("scenes").unwrap();
        for scene in ["button_press", "drawer_close", "window_close"] {
            j.create_file(format!("scenes/{scene}.xml"), "").unwrap();
        }
        // The prompt files the LLM workflows name.
        let prompts = Path::new(env!("CARGO_MANIFEST_DIR")).join("prompts");
        for dir in std::fs::read_dir(&prompts).unwrap() {
            let dir = dir.unwrap().path();
            let rel = dir.strip_prefix(&prompts).unwrap();
            j.create_dir(Path::new("prompts").join(rel)).unwrap();
            for file in std::fs::read_dir(&dir).unwrap() {
                let file = file.unwrap().path();
                let text = std::fs::read_to_string(&file).unwrap();
                j.create_file(
                    Path::new("prompts")
                        .join(rel)
                        .join(file.file_name().unwrap()),
                    &text,
                )
                .unwrap();
            }
        }
        let mut names: Vec<String> = std::fs::read_dir(shipped_dir())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.ends_with(".toml"))
            .collect();
        names.sort();
        for name in &names {
            let text = std::fs::read_to_string(shipped_dir().join(name)).unwrap();
            j.create_file(format!("workflows/{name}"), &text).unwrap();
        }
        let mut checked = 0;
        for name in names.iter().filter(|n| *n != "base.toml") {
            let path = PathBuf::from(format!("workflows/{name}"));
            let w = workflow::check(&path, &Overrides::default(), &FakeScene::shipped())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(format!("{}.toml", w.name), *name);
            assert!(
                w.task.scene.starts_with(j.directory().join("scenes")),
                "{name}"
            );
            checked += 1;
        }
        assert!(checked >= 3, "only {checked} shipped workflows");
        // base.toml is a fragment, not a runnable workflow.
        let error =
            workflow::load(Path::new("workflows/base.toml"), &Overrides::default()).unwrap_err();
        assert_eq!(
            error.to_string(),
            "workflows/base.toml: name: missing required key; expected a string naming the workflow; \
             add name = \"my-workflow\" at the top of the file"
        );
    });
}
