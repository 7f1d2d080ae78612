//! What the workflow integration tests share: a fake scene inspector, the
//! valid workflows they start from, and loading in a `figment::Jail`.
#![allow(dead_code)]

use std::path::Path;

use crto::workflow::{self, Overrides, SceneInspector, TaskKind, Workflow, WorkflowError};
pub use figment::Jail;

/// A scene inspector that reports fixed names, whatever the scene.
pub struct FakeScene {
    pub sites: Vec<String>,
    pub bodies: Vec<String>,
    pub joints: Vec<String>,
    pub actuators: Vec<String>,
}

impl FakeScene {
    pub fn new(sites: &[&str], bodies: &[&str], joints: &[&str]) -> FakeScene {
        let own = |v: &[&str]| v.iter().map(|s| s.to_string()).collect();
        FakeScene {
            sites: own(sites),
            bodies: own(bodies),
            joints: own(joints),
            actuators: own(&["r_close", "l_close"]),
        }
    }

    /// Every site the shipped kinds need.
    pub fn shipped() -> FakeScene {
        let mut sites: Vec<String> = Vec::new();
        for kind in crto::sim::TaskKind::ALL {
            for site in TaskKind::Shipped(kind).required_sites() {
                if !sites.contains(&site) {
                    sites.push(site);
                }
            }
        }
        FakeScene {
            sites,
            bodies: Vec::new(),
            joints: Vec::new(),
            actuators: Vec::new(),
        }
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
    fn actuators(&self, _: &Path) -> Result<Vec<String>, String> {
        Ok(self.actuators.clone())
    }
}

pub fn button_scene() -> FakeScene {
    FakeScene::new(&["leftEndEffector", "buttonStart", "hole"], &[], &[])
}

pub fn sets(sets: &[&str]) -> Overrides {
    Overrides {
        sets: sets.iter().map(|s| s.to_string()).collect(),
    }
}

/// A valid LGC workflow on button-press; tests append to it.
pub const LGC: &str = r#"name = "t"
method = "lgc"

[task]
kind = "button-press"
scene = "scene.xml"
"#;

/// A valid custom-task workflow.
pub const CUSTOM: &str = r#"name = "c"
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

pub fn custom_scene() -> FakeScene {
    FakeScene::new(
        &["rightEndEffector", "leftEndEffector", "handle", "goal"],
        &["world", "drawer"],
        &["goal_slidey"],
    )
}

/// Writes `w.toml` and an empty `scene.xml` in the jail, then loads and
/// validates `w.toml`.
pub fn check_with(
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
pub fn error_with(jail: &mut Jail, text: &str, overrides: &Overrides, scene: &FakeScene) -> String {
    let error =
        check_with(jail, text, overrides, scene).expect_err("the workflow must be rejected");
    assert_eq!(error.exit_code(), 2, "{error}");
    let dir = jail.directory().display().to_string();
    error.to_string().replace(&dir, "<dir>")
}

pub fn error(jail: &mut Jail, text: &str) -> String {
    error_with(jail, text, &Overrides::default(), &button_scene())
}

// `Jail::expect_with` takes a closure returning figment's (large) error type.
#[allow(clippy::result_large_err)]
pub fn jail(f: impl FnOnce(&mut Jail)) {
    Jail::expect_with(|j| {
        f(j);
        Ok(())
    });
}
