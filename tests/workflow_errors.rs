//! The workflow module's bad inputs: every one gives its exact message
//! and exit code 2. Each test runs in a `figment::Jail` (its own directory
//! and environment).

use std::path::Path;

use crto::workflow::{self, Overrides, SceneInspector, Workflow, WorkflowError};

#[path = "common/workflow.rs"]
mod common;
use common::*;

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
             iterations, samples, eval_samples, kl_step, min_step_mult, max_step_mult, init, init_var, prior, \
             init_around, prior_ratio, after_replay, llm_prior_weight, max_clusters, min_samples_per_cluster, max_samples, strength; rename or remove it"
        );
    });
}

#[test]
fn unknown_key_far_from_any_has_no_suggestion() {
    jail(|j| {
        assert_eq!(
            error(j, &format!("{LGC}\n[run]\nbanana = 3\n")),
            "w.toml: run.banana: unknown key; allowed keys in [run]: out, threads, compress_memory; rename or remove it"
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
             (did you mean `iterations`?); allowed keys in [lqr]: iterations, samples, eval_samples, kl_step, \
             min_step_mult, max_step_mult, init, init_var, prior, init_around, prior_ratio, after_replay, llm_prior_weight, max_clusters, \
             min_samples_per_cluster, max_samples, strength; every CRTO_* variable is read as a \
             workflow key (CRTO_LQR__ITERATIONS sets lqr.iterations), so rename it or remove it \
             from the environment: unset CRTO_LQR__ITERATONS"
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
             w_u, w_reach, w_goal, l1, l2, alpha, ramp, final_weight, curvature, w_collision, \
             collision_margin; rename or remove it"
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
             allowed: button-press, drawer-close, window-close, panda-shelf, custom; use one of the allowed values"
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
        // nan and inf are TOML numbers, but never a position.
        let text = CUSTOM.replace(
            "object_low = [-0.1, 0.9, 0.04]",
            "object_low = [-0.1, nan, 0.04]",
        );
        assert_eq!(
            error_with(j, &text, &Overrides::default(), &custom_scene()),
            "w.toml: task.object_low: invalid value: expected a position [x, y, z] in metres, found \
             [-0.1, NaN, 0.04]; give task.object_low three finite numbers, e.g. [0.0, 0.6, 0.2]"
        );
        for set in [
            "task.hand_init=[0.0, inf, 0.2]",
            "task.object_joint_init=nan",
        ] {
            let e = error_with(j, CUSTOM, &sets(&[set]), &custom_scene());
            assert!(
                e.contains("invalid value") && e.contains("finite"),
                "{set}: {e}"
            );
        }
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
    fn actuators(&self, _: &Path) -> Result<Vec<String>, String> {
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
