//! The workflow module's layers and files: layers override in order;
//! relative paths resolve against the file that sets them; `to_toml`
//! round-trips; every shipped workflow loads and validates. Each test runs
//! in a `figment::Jail` (its own directory and environment).

use std::path::{Path, PathBuf};

use crto::workflow::{self, GoalAxis, Memory, Method, Origin, Overrides, Workflow};

#[path = "common/workflow.rs"]
mod common;
use common::*;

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
numbers = "paper"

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
w_collision = 0.0
collision_margin = 0.05

[lqr]
iterations = 10
samples = 5
eval_samples = 0
kl_step = 0.2
min_step_mult = 0.01
max_step_mult = 10.0
init = "lqr"
init_var = 0.5
prior = "gmm"
init_around = "llm"
prior_ratio = 0.0
after_replay = "hold_end"
llm_prior_weight = 0
max_clusters = 20
min_samples_per_cluster = 40
max_samples = 20
strength = 1.0

[run]
out = "runs"
threads = 0
compress_memory = false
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
        for scene in [
            "button_press",
            "drawer_close",
            "window_close",
            "panda_shelf",
        ] {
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
