//! What `crto compare` refuses to pool: a group's mean over seeds is only a
//! mean over seeds when its runs differ in nothing else that decides their
//! results.
//!
//! Every leaf key of each run's resolved `workflow.toml` is compared within
//! a group, except
//! - `seed` and `task.configuration` (what the group is a mean over) and `name`;
//! - the keys that say where and how fast a run runs, not what it computes
//!   ([`RESULT_NEUTRAL_KEYS`], the list `crto sweep` keeps for restarts);
//! - the `--by` keys (they split the groups);
//! - for a run without an LLM phase (LGC), every `llm.*` and `prompts.*`
//!   key and the `lqr.*` keys that only say how the LLM's trajectory seeds
//!   the LQR loop ([`CRTO_ONLY_KEYS`]): nothing reads them. An LGC group's
//!   label leaves such `--by` keys out, so one LGC group is the baseline
//!   of every CRTO group split by them.
//!
//! `llm.provider = "scripted"` is the old name of `oracle` and compares as
//! `oracle`.

use std::collections::BTreeMap;

use super::compare::Group;
use super::runs::RunData;
use super::{MixedRuns, ReportError};
use crate::sweep::RESULT_NEUTRAL_KEYS;
use crate::workflow::Method;

/// A key's value in a run whose workflow does not set it.
const UNSET: &str = "(unset)";

/// Keys that never split a group besides [`RESULT_NEUTRAL_KEYS`]: a
/// group's mean is over seeds and, for a task with several fixed
/// start-to-goal problems (panda-shelf), over its configurations.
const IDENTITY_KEYS: [&str; 3] = ["seed", "name", "task.configuration"];

/// Sections that only the LLM phase reads.
const LLM_SECTIONS: [&str; 2] = ["llm.", "prompts."];

/// The `lqr.*` keys only CRTO reads: how the LLM's trajectory seeds the
/// LQR loop.
const CRTO_ONLY_KEYS: [&str; 4] = [
    "lqr.init_around",
    "lqr.prior_ratio",
    "lqr.llm_prior_weight",
    "lqr.after_replay",
];

/// Whether a run of `method` reads `key` at all: LGC, which has no LLM
/// phase, reads no `llm.*`, `prompts.*` or [`CRTO_ONLY_KEYS`] key.
pub(super) fn read_by(method: &str, key: &str) -> bool {
    method != Method::Lgc.as_str()
        || !(LLM_SECTIONS.iter().any(|s| key.starts_with(s)) || CRTO_ONLY_KEYS.contains(&key))
}

/// Every leaf of `table` as (dotted key, value as text), in key order.
fn flatten(table: &toml::Table) -> BTreeMap<String, String> {
    let mut out: BTreeMap<String, String> = crate::workflow::leaves(table)
        .into_iter()
        .map(|(key, value)| match value {
            toml::Value::String(s) => (key, s.clone()),
            other => (key, other.to_string()),
        })
        .collect();
    if out.get("llm.provider").map(String::as_str) == Some("scripted") {
        out.insert("llm.provider".to_owned(), "oracle".to_owned());
    }
    out
}

/// Whether `key` can change the results of `run` (see the module doc).
fn matters(run: &RunData, key: &str, by: &[String]) -> bool {
    if IDENTITY_KEYS.contains(&key)
        || RESULT_NEUTRAL_KEYS.contains(&key)
        || by.iter().any(|b| b == key)
    {
        return false;
    }
    read_by(&run.method, key)
}

/// The result-affecting keys of a run and their values.
fn settings(run: &RunData, by: &[String]) -> BTreeMap<String, String> {
    flatten(&run.workflow)
        .into_iter()
        .filter(|(k, _)| matters(run, k, by))
        .collect()
}

/// Checks that the runs of every group agree on every result-affecting key;
/// the first disagreement is a [`ReportError::Mixed`].
pub fn check_pooled(groups: &[Group], by: &[String]) -> Result<(), ReportError> {
    for g in groups {
        let Some((first, rest)) = g.runs.split_first() else {
            continue;
        };
        let base = settings(first, by);
        for run in rest {
            let other = settings(run, by);
            let mut keys: Vec<&String> = base
                .keys()
                .chain(other.keys())
                .filter(|k| base.get(*k) != other.get(*k))
                .collect();
            keys.sort();
            keys.dedup();
            let Some(key) = keys.first() else {
                continue;
            };
            let value = |m: &BTreeMap<String, String>| {
                m.get(*key).cloned().unwrap_or_else(|| UNSET.to_owned())
            };
            return Err(ReportError::Mixed(Box::new(MixedRuns {
                task: g.task.clone(),
                group: g.key.label(),
                key: (*key).clone(),
                values: [value(&base), value(&other)],
                dirs: [first.dir.clone(), run.dir.clone()],
                others: keys[1..].iter().map(|k| (*k).clone()).collect(),
            })));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;
    use crate::report::compare::group_runs;

    fn run(method: &str, seed: u64, extra: &str) -> RunData {
        let workflow: toml::Table = format!(
            "name = \"r{seed}\"\nmethod = \"{method}\"\nseed = {seed}\n[task]\nkind = \"button-press\"\n[lqr]\nkl_step = 0.2\n[llm]\nprovider = \"oracle\"\ntimeout_s = 60\n[run]\nthreads = 1\n{extra}"
        )
        .parse()
        .unwrap();
        RunData {
            dir: PathBuf::from(format!("runs/{method}/s{seed}")),
            name: format!("r{seed}"),
            method: method.to_owned(),
            task: "button-press".to_owned(),
            seed,
            workflow,
            summary: None,
            iterations: Vec::new(),
            iterations_planned: 2,
            llm_steps: Vec::new(),
            last_iteration: None,
            skipped_lines: 0,
        }
    }

    fn check(runs: &[RunData], by: &[String]) -> Result<(), ReportError> {
        check_pooled(&group_runs(runs, by), by)
    }

    #[test]
    fn runs_that_differ_in_seed_name_and_neutral_keys_pool() {
        let mut b = run("crto", 2, "");
        b.workflow["run"]
            .as_table_mut()
            .unwrap()
            .insert("threads".into(), toml::Value::Integer(8));
        b.workflow["llm"]
            .as_table_mut()
            .unwrap()
            .insert("timeout_s".into(), toml::Value::Integer(5));
        assert!(check(&[run("crto", 1, ""), b], &[]).is_ok());
    }

    #[test]
    fn a_result_affecting_key_refuses_naming_key_values_and_runs_unless_by_names_it() {
        let mut b = run("lgc", 2, "");
        b.workflow["lqr"]
            .as_table_mut()
            .unwrap()
            .insert("kl_step".into(), toml::Value::Float(0.5));
        let runs = [run("lgc", 1, ""), b];
        let e = check(&runs, &[]).unwrap_err();
        let text = e.to_string();
        assert_eq!(e.exit_code(), 2);
        for part in [
            "lqr.kl_step",
            "0.2",
            "0.5",
            "runs/lgc/s1",
            "runs/lgc/s2",
            "--by lqr.kl_step",
        ] {
            assert!(text.contains(part), "{part} not in: {text}");
        }
        assert!(check(&runs, &["lqr.kl_step".to_owned()]).is_ok());
    }

    #[test]
    fn a_key_only_one_run_sets_counts_as_a_difference() {
        let e = check(
            &[run("lgc", 1, ""), run("lgc", 2, "[cost]\nw_reach = 0.1\n")],
            &[],
        )
        .unwrap_err();
        assert!(e.to_string().contains("cost.w_reach"), "{e}");
        assert!(e.to_string().contains(UNSET), "{e}");
    }

    #[test]
    fn llm_keys_split_nothing_without_an_llm_phase_but_refuse_with_one() {
        let mut lgc = run("lgc", 2, "[prompts]\nsystem = \"x\"\n");
        lgc.workflow["llm"]
            .as_table_mut()
            .unwrap()
            .insert("provider".into(), toml::Value::String("openai".into()));
        assert!(check(&[run("lgc", 1, ""), lgc], &[]).is_ok());
        let mut crto = run("crto", 2, "");
        crto.workflow["llm"]
            .as_table_mut()
            .unwrap()
            .insert("temperature".into(), toml::Value::Float(0.7));
        let e = check(&[run("crto", 1, ""), crto], &[]).unwrap_err();
        assert!(e.to_string().contains("llm.temperature"), "{e}");
    }

    #[test]
    fn crto_only_lqr_keys_split_nothing_for_lgc_but_refuse_for_crto() {
        let set_ratio = |method, seed| {
            let mut r = run(method, seed, "");
            r.workflow["lqr"]
                .as_table_mut()
                .unwrap()
                .insert("prior_ratio".into(), toml::Value::Float(1.0));
            r
        };
        assert!(check(&[run("lgc", 1, ""), set_ratio("lgc", 2)], &[]).is_ok());
        let e = check(&[run("crto", 1, ""), set_ratio("crto", 2)], &[]).unwrap_err();
        assert!(e.to_string().contains("lqr.prior_ratio"), "{e}");
        // But every run reads the rest of [lqr].
        assert!(read_by("lgc", "lqr.kl_step") && !read_by("lgc", "lqr.init_around"));
    }

    #[test]
    fn scripted_pools_with_oracle() {
        let mut b = run("crto", 2, "");
        b.workflow["llm"]
            .as_table_mut()
            .unwrap()
            .insert("provider".into(), toml::Value::String("scripted".into()));
        assert!(check(&[run("crto", 1, ""), b], &[]).is_ok());
    }
}
