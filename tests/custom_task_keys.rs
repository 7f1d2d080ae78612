//! The custom-task keys that bind scenes crto did not write (Meta-World's
//! own files among them): `arm_joints`, `finger_actuators` / `finger_joints`,
//! `reset_weld`, a fixture that is not a mocap body, `object_body` /
//! `object_offset` and `settle_steps`. Each is checked twice: what the env
//! does with it on a real scene (crto's own, edited the way such files
//! differ), and the exit-2 message when it names what the scene lacks.

use std::path::PathBuf;
use std::sync::Arc;

use crto::runner::plan::task_spec;
use crto::sim::{Env, FRAME_SKIP, HAND_START_TOLERANCE, Model, ObjKind};
use crto::workflow::{self, Overrides};

mod common;
#[path = "common/workflow.rs"]
mod fake;

/// The shipped scenes in a temporary folder, with `edit` applied to `file`,
/// and beside them as `w.toml` crto's drawer-close task spelled out as a
/// custom task (the workflow tests' `CUSTOM`) with `extra` keys in `[task]`.
struct Project {
    dir: tempfile::TempDir,
}

impl Project {
    fn new(file: &str, edit: impl Fn(&str) -> String, extra: &str) -> Project {
        let dir = tempfile::tempdir().unwrap();
        common::edited_scenes(dir.path(), file, edit);
        let text = (fake::CUSTOM.replace("scene = \"scene.xml\"", "scene = \"drawer_close.xml\""))
            .replace("\n[task]\n", &format!("\n[task]\n{extra}"));
        std::fs::write(dir.path().join("w.toml"), text).unwrap();
        Project { dir }
    }

    fn workflow(&self) -> PathBuf {
        self.dir.path().join("w.toml")
    }

    fn env(&self) -> Env {
        let wf = workflow::load(&self.workflow(), &Overrides::default()).unwrap();
        let model = Arc::new(Model::from_xml(&wf.task.scene).unwrap());
        Env::new(model, task_spec(&wf)).unwrap()
    }

    /// `crto check` of the workflow: its exit code and stderr.
    fn check(&self) -> (Option<i32>, String) {
        let out = common::crto()
            .args(["check", self.workflow().to_str().unwrap()])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stderr).into_owned();
        (out.status.code(), text)
    }

    fn refused(&self, needles: &[&str]) {
        let (code, text) = self.check();
        assert_eq!(code, Some(2), "{text}");
        for needle in needles {
            assert!(text.contains(needle), "no {needle:?} in: {text}");
        }
    }
}

fn unchanged(text: &str) -> String {
    text.to_owned()
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn a_static_fixture_is_placed_at_each_seeds_position_in_the_envs_own_model() {
    let project = Project::new(
        "drawer_close.xml",
        |t| {
            t.replace(
                r#"<body name="drawer" mocap="true""#,
                r#"<body name="drawer""#,
            )
        },
        "",
    );
    let mut env = project.env();
    let body = env.model().require(ObjKind::Body, "drawer").unwrap();
    assert_eq!(
        env.model().body_mocap_id(body),
        None,
        "the edit made it static"
    );
    let mut seen = Vec::new();
    for seed in [1, 2, 3] {
        env.reset(seed);
        let drawn = env.object_position(seed);
        // A child of the world: its frame is where body_pos puts it.
        assert_eq!(env.data().body_xpos(body), drawn, "seed {seed}");
        seen.push(drawn);
    }
    assert!(seen[0] != seen[1] && seen[1] != seen[2], "{seen:?}");
    // The same scene with the mocap fixture gives the same episode.
    let shipped = Project::new("drawer_close.xml", unchanged, "");
    let mut mocap = shipped.env();
    let (a, b) = (env.reset(2), mocap.reset(2));
    assert!(distance(a.object, b.object) < 1e-6, "{a:?} vs {b:?}");
    // A second env of one shared model: the first env's resets do not move
    // its drawer (each env with a static fixture has its own model).
    let wf = workflow::load(&project.workflow(), &Overrides::default()).unwrap();
    let model = Arc::new(Model::from_xml(&wf.task.scene).unwrap());
    let mut first = Env::new(model.clone(), task_spec(&wf)).unwrap();
    let mut second = Env::new(model.clone(), task_spec(&wf)).unwrap();
    second.reset(1);
    first.reset(3);
    assert_eq!(second.data().body_xpos(body), second.object_position(1));
    assert_eq!(model.body_pos(body), [0.0, 0.9, 0.04], "the shared model");
}

#[test]
fn finger_joints_bind_unnamed_actuators_and_name_a_joint_without_one() {
    let unnamed = |t: &str| {
        t.replace(r#"<position name="r_close" "#, "<position ")
            .replace(r#"<position name="l_close" "#, "<position ")
    };
    // The shipped default names r_close: refused, naming it.
    Project::new("sawyer.xml", unnamed, "").refused(&["r_close", "actuator"]);
    let project = Project::new(
        "sawyer.xml",
        unnamed,
        "finger_joints = [\"r_close\", \"l_close\"]\n",
    );
    let (code, text) = project.check();
    assert_eq!(code, Some(0), "{text}");
    let mut env = project.env();
    env.reset(1);
    env.step([0.0, 0.0, 0.0, 0.7]).unwrap();
    let r = env.model().require(ObjKind::Joint, "r_close").unwrap();
    let actuators = env.model().actuators_of_joint(r);
    assert_eq!(actuators.len(), 1);
    let ctrl = env.data().ctrl();
    assert_eq!(ctrl[actuators[0]], 0.7, "right gets u3: {ctrl:?}");
    assert_eq!(
        ctrl.iter().filter(|&&c| c == -0.7).count(),
        1,
        "left gets -u3"
    );
    // A joint no actuator drives.
    let project = Project::new(
        "sawyer.xml",
        unnamed,
        "finger_joints = [\"right_j0\", \"l_close\"]\n",
    );
    project.refused(&["no actuator", "drives joint `right_j0`"]);
}

#[test]
fn reset_weld_holds_the_hand_at_its_target_and_needs_a_weld() {
    let no_relpose = |t: &str| t.replace(r#" relpose="0 0 0 1 0 0 0""#, "");
    // Without the reset the weld keeps qpos0's offset: refused at check,
    // with both fixes named.
    Project::new("sawyer.xml", no_relpose, "").refused(&[
        "m from the task's hand_init",
        "task.reset_weld = true",
        "task.settle_steps",
    ]);
    let project = Project::new("sawyer.xml", no_relpose, "reset_weld = true\n");
    let (code, text) = project.check();
    assert_eq!(code, Some(0), "{text}");
    let mut env = project.env();
    let start = env.reset(1);
    let shipped = Project::new("sawyer.xml", unchanged, "").env().reset(1);
    assert!(
        distance(start.tcp, shipped.tcp) < 1e-6,
        "the reset weld is the shipped relpose: {:?} vs {:?}",
        start.tcp,
        shipped.tcp
    );
    // Only this env's own copy changed: the file's model keeps its offset.
    let file = Model::from_xml(project.dir.path().join("drawer_close.xml")).unwrap();
    let hand = file.require(ObjKind::Body, "mocap").unwrap();
    let (eq, _) = file.welds_of(hand)[0];
    assert_ne!(file.eq_data(eq)[3..6], [0.0, 0.0, 0.0]);
    // No weld on the mocap body at all.
    let no_weld = |t: &str| {
        let start = t.find("<weld name=\"mocap_weld\"").unwrap();
        let end = start + t[start..].find("/>").unwrap() + 2;
        format!("{}{}", &t[..start], &t[end..])
    };
    Project::new("sawyer.xml", no_weld, "reset_weld = true\n")
        .refused(&["resets the hand's weld", "no weld on body `mocap`"]);
}

#[test]
fn arm_joints_set_the_state_order() {
    let reversed = "arm_joints = [\"right_j6\", \"right_j5\", \"right_j4\", \"right_j3\", \
                    \"right_j2\", \"right_j1\", \"right_j0\"]\n";
    let mut default = Project::new("sawyer.xml", unchanged, "").env();
    let mut custom = Project::new("sawyer.xml", unchanged, reversed).env();
    let (a, b) = (default.reset(1), custom.reset(1));
    let mut q = a.qpos;
    q.reverse();
    assert_eq!(q, b.qpos);
    let bad = reversed.replace("right_j6", "right_j7");
    Project::new("sawyer.xml", unchanged, &bad).refused(&["task.arm_joints", "right_j7"]);
}

#[test]
fn object_body_measures_a_body_plus_an_offset() {
    let offset = [0.01, -0.02, 0.03];
    let extra = format!(
        "object_body = \"drawer_box\"\nobject_offset = [{}, {}, {}]\n",
        offset[0], offset[1], offset[2]
    );
    let text = |t: &str| t.to_owned();
    let project = Project::new("drawer_close.xml", text, &extra);
    std::fs::write(
        project.workflow(),
        std::fs::read_to_string(project.workflow())
            .unwrap()
            .replace("object_site = \"handle\"\n", ""),
    )
    .unwrap();
    let mut env = project.env();
    let f = env.reset(1);
    let body = env.model().require(ObjKind::Body, "drawer_box").unwrap();
    let p = env.data().body_xpos(body);
    for i in 0..3 {
        assert!((f.object[i] - (p[i] + offset[i])).abs() < 1e-12, "{f:?}");
    }
    // goalDist is along y, from that point.
    assert!((f.goal_dist - (f.object[1] - f.goal[1]).abs()).abs() < 1e-12);
}

#[test]
fn settle_steps_is_the_resets_length() {
    for steps in [0, 10, 37] {
        let project = Project::new(
            "sawyer.xml",
            unchanged,
            &format!("settle_steps = {steps}\n"),
        );
        let mut env = project.env();
        let start = env.reset(1);
        let dt = env.model().timestep();
        let t = env.data().time();
        assert!(
            (t - (steps * FRAME_SKIP) as f64 * dt).abs() < 1e-12,
            "{steps}: {t}"
        );
        // Zero steps still computes the positions the reset set.
        assert!(start.tcp.iter().any(|&c| c != 0.0), "{steps}: {start:?}");
        let near = distance(start.tcp, [0.0, 0.6, 0.2]) <= HAND_START_TOLERANCE;
        assert_eq!(near, steps > 0, "{steps}: tcp {:?}", start.tcp);
    }
}

// ---- the exit-2 messages of the keys (validation, before the scene loads)

fn custom_scene() -> fake::FakeScene {
    let mut scene = fake::custom_scene();
    scene.bodies.push("drawer_link".into());
    scene.joints.extend(["r_close".into(), "right_j0".into()]);
    scene
}

fn refused(extra: &str, removed: &str, expected: &str) {
    fake::jail(|j| {
        let text = fake::CUSTOM.replace(removed, "") + extra;
        let message = fake::error_with(j, &text, &Overrides::default(), &custom_scene());
        assert_eq!(message, expected);
    });
}

#[test]
fn each_key_names_what_the_scene_lacks() {
    refused(
        "finger_actuators = [\"r_close\", \"left\"]\n",
        "",
        "w.toml: task.finger_actuators: unknown actuator \"left\" in scene <dir>/scene.xml; the scene \
         defines: r_close, l_close; use one of the scene's actuators",
    );
    refused(
        "finger_joints = [\"r_close\", \"l_claw\"]\n",
        "",
        "w.toml: task.finger_joints: unknown joint \"l_claw\" in scene <dir>/scene.xml; the scene \
         defines: goal_slidey, r_close, right_j0; use one of the scene's joints",
    );
    refused(
        "arm_joints = [\"right_j0\", \"j1\", \"j2\", \"j3\", \"j4\", \"j5\", \"j6\"]\n",
        "",
        "w.toml: task.arm_joints: unknown joint \"j1\" in scene <dir>/scene.xml; the scene \
         defines: goal_slidey, r_close, right_j0; use one of the scene's joints",
    );
    refused(
        "object_body = \"drawer_lnk\"\n",
        "object_site = \"handle\"\n",
        "w.toml: task.object_body: unknown body \"drawer_lnk\" in scene <dir>/scene.xml; the scene \
         defines: world, drawer, drawer_link; use one of the scene's bodies",
    );
}

#[test]
fn the_keys_values_are_checked() {
    let message = |extra: &str, removed: &str| {
        let mut out = String::new();
        fake::jail(|j| {
            let text = fake::CUSTOM.replace(removed, "") + extra;
            out = fake::error_with(j, &text, &Overrides::default(), &custom_scene());
        });
        out
    };
    let cases = [
        (
            "arm_joints = [\"right_j0\"]\n",
            "",
            "task.arm_joints: invalid value: expected exactly 7 joint names",
        ),
        (
            "object_body = \"drawer_link\"\n",
            "",
            "task.object_body: key not allowed together with task.object_site",
        ),
        (
            "finger_joints = [\"r_close\", \"r_close\"]\nfinger_actuators = [\"r_close\", \"l_close\"]\n",
            "",
            "task.finger_joints: key not allowed together with task.finger_actuators",
        ),
        (
            "object_offset = [0.0, 0.1, 0.0]\n",
            "",
            "task.object_body: missing required key (required by task.object_offset)",
        ),
        (
            "",
            "object_site = \"handle\"\n",
            "task.object_site: missing required key (required by kind = \"custom\")",
        ),
        (
            "object_body = \"drawer_link\"\nobject_offset = [0.0, nan, 0.0]\n",
            "object_site = \"handle\"\n",
            "task.object_offset: invalid value",
        ),
        (
            "settle_steps = 20000\n",
            "",
            "task.settle_steps: invalid value: expected an integer from 0 to 10000",
        ),
        ("reset_weld = \"yes\"\n", "", "task.reset_weld: wrong type"),
    ];
    for (extra, removed, needle) in cases {
        let text = message(extra, removed);
        assert!(text.contains(needle), "{extra:?}: no {needle:?} in: {text}");
    }
    // The shipped kinds fix these parts.
    fake::jail(|j| {
        let text = format!("{}settle_steps = 50\n", fake::LGC);
        let message = fake::error(j, &text);
        assert!(
            message.contains("task.settle_steps: key not allowed for kind \"button-press\""),
            "{message}"
        );
    });
}
