//! The built-in defaults have one source: `workflows/base.toml` writes
//! every one of them out and must equal them key by key, and every enum's
//! allowed spellings in error messages are the enum's own.

use std::path::Path;

use crto::lgc::{AfterReplay, Curvature, InitAround, InitKind, PriorKind, RampKind};
use crto::llm::{Constrain, LlmConfig, Numbers, Provider};
use crto::types::{Choice, GoalAxis};
use crto::workflow::{
    self, CostConfig, LqrConfig, Method, Overrides, RunConfig, TaskKind, WorkflowError,
};
use figment::Jail;

/// A config struct as a TOML table.
fn table(value: &impl serde::Serialize) -> toml::Value {
    toml::Value::try_from(value).unwrap()
}

/// The built-in defaults of the tables and top-level keys base.toml holds.
fn defaults() -> toml::Table {
    let mut out = toml::Table::new();
    out.insert("method".into(), Method::default().as_str().into());
    out.insert("seed".into(), toml::Value::Integer(1));
    out.insert("llm".into(), table(&LlmConfig::default()));
    out.insert("cost".into(), table(&CostConfig::default()));
    out.insert("lqr".into(), table(&LqrConfig::default()));
    out.insert("run".into(), table(&RunConfig::default()));
    out
}

#[test]
fn base_toml_is_the_built_in_defaults_key_by_key() {
    // An absolute path: the Jail test beside this one changes the process's
    // working directory while it runs.
    let base = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("workflows/base.toml");
    let text = std::fs::read_to_string(base).unwrap();
    let base: toml::Table = text.parse().unwrap();
    let defaults = defaults();
    let flat = |t: &toml::Table| -> Vec<(String, toml::Value)> {
        let mut out = Vec::new();
        for (key, value) in t {
            match value {
                toml::Value::Table(inner) => {
                    for (k, v) in inner {
                        out.push((format!("{key}.{k}"), v.clone()));
                    }
                }
                v => out.push((key.clone(), v.clone())),
            }
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    };
    let (base, defaults) = (flat(&base), flat(&defaults));
    let keys = |v: &[(String, toml::Value)]| v.iter().map(|(k, _)| k.clone()).collect::<Vec<_>>();
    assert_eq!(keys(&base), keys(&defaults), "base.toml sets other keys");
    for ((key, in_file), (_, built_in)) in base.iter().zip(&defaults) {
        assert_eq!(
            in_file, built_in,
            "base.toml {key} differs from the built-in default"
        );
    }
}

const WORKFLOW: &str =
    "name = \"t\"\nmethod = \"lgc\"\n[task]\nkind = \"button-press\"\nscene = \"s.xml\"\n";

/// Loads a valid workflow with `--set key=value` (a TOML value).
// `Jail::expect_with` takes a closure returning figment's (large) error type.
#[allow(clippy::result_large_err)]
fn load_with(key: &str, value: &str) -> Result<(), WorkflowError> {
    let mut out = Ok(());
    Jail::expect_with(|j| {
        j.create_file("w.toml", WORKFLOW)?;
        let set = Overrides {
            sets: vec![format!("{key}={value}")],
        };
        out = workflow::load(Path::new("w.toml"), &set).map(|_| ());
        Ok(())
    });
    out
}

/// The error of `key = "bogus"`.
fn bad_value(key: &str) -> WorkflowError {
    load_with(key, "\"bogus\"").expect_err(key)
}

/// Every enum-valued key of the schema, with the enum's own spellings.
fn enum_keys() -> Vec<(&'static str, Vec<String>)> {
    vec![
        ("method", Method::spellings()),
        ("task.kind", TaskKind::spellings()),
        ("task.goal_axis", GoalAxis::spellings()),
        ("llm.provider", Provider::spellings()),
        ("llm.constrain", Constrain::spellings()),
        ("llm.numbers", Numbers::spellings()),
        ("cost.ramp", RampKind::spellings()),
        ("cost.curvature", Curvature::spellings()),
        ("lqr.init", InitKind::spellings()),
        ("lqr.prior", PriorKind::spellings()),
        ("lqr.after_replay", AfterReplay::spellings()),
        ("lqr.init_around", InitAround::spellings()),
    ]
}

#[test]
fn an_unknown_value_lists_the_enums_own_spellings() {
    for (key, spellings) in enum_keys() {
        let message = bad_value(key).to_string();
        assert!(
            message.contains(&spellings.join(", ")),
            "{key}: {message}\nexpected the spellings {spellings:?}"
        );
        // Each spelling is accepted (the shipped kinds and `custom` are
        // checked further by validation, not by the schema).
        for spelling in &spellings {
            let loaded = load_with(key, &format!("{spelling:?}"));
            assert!(loaded.is_ok(), "{key} = {spelling:?}: {loaded:?}");
        }
    }
}

#[test]
fn every_string_key_that_rejects_a_bogus_value_is_an_enum_key() {
    // The string-valued keys of the defaults: free strings (names, URLs)
    // take "bogus"; the others are enums and must be listed above.
    let listed: Vec<&str> = enum_keys().iter().map(|(k, _)| *k).collect();
    for (table, value) in defaults() {
        let toml::Value::Table(inner) = value else {
            continue;
        };
        for (key, value) in inner {
            let key = format!("{table}.{key}");
            if !value.is_str() || key == "llm.memory" {
                continue;
            }
            let rejected = load_with(&key, "\"bogus\"").is_err();
            assert_eq!(
                rejected,
                listed.contains(&key.as_str()),
                "{key}: rejects \"bogus\" = {rejected}, listed = {}",
                listed.contains(&key.as_str())
            );
        }
    }
}
