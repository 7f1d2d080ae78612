//! Bad scenes give errors that name the file and what is wrong.

use std::sync::Arc;

use crto::sim::{Env, Model, SimError, TaskKind};

#[test]
fn a_missing_scene_file_names_the_path() {
    let err = Model::from_xml("scenes/no_such_scene.xml").unwrap_err();
    assert!(matches!(err, SimError::SceneNotFound { .. }));
    assert_eq!(
        err.to_string(),
        "scene file scenes/no_such_scene.xml not found"
    );
    let err = crto::error::Error::from(err);
    assert_eq!(err.exit_code(), 2);
}

#[test]
fn a_broken_scene_carries_mujocos_message_with_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.xml");
    std::fs::write(
        &path,
        "<mujoco>\n  <worldbody>\n    <geom type=\"sphere\" size=\"0.1\" bogus=\"1\"/>\n  </worldbody>\n</mujoco>\n",
    )
    .unwrap();
    let err = Model::from_xml(&path).unwrap_err();
    let SimError::SceneCompile { message, .. } = &err else {
        panic!("expected a compile error, got {err}");
    };
    assert!(message.contains("bogus"), "{message}");
    assert!(message.contains("line 3"), "{message}");
    assert!(
        err.to_string()
            .starts_with(&format!("scene {} does not compile: ", path.display()))
    );
}

#[test]
fn a_scene_without_the_tasks_sites_lists_the_sites_it_has() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bare.xml");
    // Everything the env needs but the button's sites.
    let scenes = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes");
    std::fs::copy(
        format!("{scenes}/sawyer.xml"),
        dir.path().join("sawyer.xml"),
    )
    .unwrap();
    std::fs::write(
        &path,
        "<mujoco>\n  <include file=\"sawyer.xml\"/>\n  <worldbody>\n    \
             <body name=\"box\" mocap=\"true\"><site name=\"lid\"/></body>\n  </worldbody>\n</mujoco>\n",
    )
    .unwrap();
    let model = Arc::new(Model::from_xml(&path).unwrap());
    let err = Env::new(model, TaskKind::ButtonPress.spec())
        .err()
        .expect("sites are missing");
    let SimError::MissingName {
        kind,
        name,
        available,
        ..
    } = &err
    else {
        panic!("expected a missing-site error, got {err}");
    };
    assert_eq!((*kind, name.as_str()), ("site", "buttonStart"));
    assert!(available.contains(&"lid".to_owned()), "{available:?}");
    assert!(
        available.contains(&"leftEndEffector".to_owned()),
        "{available:?}"
    );
    let text = err.to_string();
    assert!(
        text.starts_with(&format!(
            "scene {} has no site named `buttonStart`; it defines: ",
            path.display()
        )),
        "{text}"
    );
    assert!(text.contains("lid"), "{text}");
}
