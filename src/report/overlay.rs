//! `crto plot` of several runs: one line per run in every panel, each run
//! in its own colour with a legend entry labelled by [`run_labels`].

use super::count;
use super::figure::{Figure, LegendEntry, Panel, color};
use super::plot::{
    ITERATION_QUANTITIES, ITERATIONS_STEM, STEP_QUANTITIES, STEPS_STEM, StepSource,
    iteration_series, step_source,
};
use super::runs::RunData;
use crate::workflow::Method;

/// The value of a `--label` key in a run whose workflow does not set it.
const UNSET: &str = "(unset)";

/// Whether a run's method has an LLM phase (LCCT and CRTO do, LGC not).
fn has_llm_phase(run: &RunData) -> bool {
    run.method != Method::Lgc.as_str()
}

/// A model name as a legend shows it: its last path part, without a
/// `.gguf` ending ("models/qwen2.5-7b-instruct.gguf" is
/// "qwen2.5-7b-instruct").
pub fn short_model(model: &str) -> &str {
    let last = model.rsplit('/').next().unwrap_or(model);
    last.strip_suffix(".gguf").unwrap_or(last)
}

/// A provider as a legend names it: the oracle says what it knows.
pub fn provider_label(provider: &str) -> String {
    match provider {
        "oracle" | "scripted" => ORACLE_LABEL.to_owned(),
        other => other.to_owned(),
    }
}

/// The oracle provider in legends and tables.
pub const ORACLE_LABEL: &str = "oracle (privileged positions)";

/// The legend labels of several runs, one per run, in order.
///
/// With `keys` (`--label`), each key's value ("model=smollm2-135m-instruct
/// seed=2", the last part of each key); a run without an LLM phase (LGC)
/// shows its method in place of its `llm.*` keys. Without keys: the method
/// where the runs' methods differ; the LLM, which is the model of an
/// `openai` provider and else the provider's name (`oracle`, `replay`:
/// they use no model), or for a run without an LLM phase its method; and
/// `seed=N` where the runs' seeds differ. Labels that still coincide get
/// their run directory's name added.
pub fn run_labels(runs: &[RunData], keys: &[String]) -> Vec<String> {
    let differ = |f: &dyn Fn(&RunData) -> String| {
        runs.iter()
            .map(f)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            > 1
    };
    let methods_differ = differ(&|r| r.method.clone());
    let seeds_differ = differ(&|r| r.seed.to_string());
    let mut labels: Vec<String> = runs
        .iter()
        .map(|run| {
            let mut parts: Vec<String> = Vec::new();
            let mut push = |part: String| {
                if !parts.contains(&part) {
                    parts.push(part);
                }
            };
            if keys.is_empty() {
                if methods_differ {
                    push(run.method.clone());
                }
                if has_llm_phase(run) {
                    let provider = run.key("llm.provider").unwrap_or_else(|| UNSET.to_owned());
                    match (provider.as_str(), run.key("llm.model")) {
                        ("openai", Some(model)) => push(short_model(&model).to_owned()),
                        _ => push(provider_label(&provider)),
                    }
                } else {
                    push(run.method.clone());
                }
                if seeds_differ {
                    push(format!("seed={}", run.seed));
                }
            } else {
                for key in keys {
                    if key.starts_with("llm.") && !has_llm_phase(run) {
                        push(run.method.clone());
                        continue;
                    }
                    let short = key.rsplit('.').next().unwrap_or(key);
                    let value = run.key(key).unwrap_or_else(|| UNSET.to_owned());
                    let value = if key == "llm.model" {
                        short_model(&value).to_owned()
                    } else {
                        value
                    };
                    push(format!("{short}={value}"));
                }
            }
            parts.join(" ")
        })
        .collect();
    let copies = labels.clone();
    for (label, run) in labels.iter_mut().zip(runs) {
        if copies.iter().filter(|l| *l == label).count() > 1 {
            let dir = run.dir.file_name().map_or_else(
                || run.dir.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            label.push_str(&format!(" ({dir})"));
        }
    }
    labels
}

/// The figures of several runs with one line per run, `labels[i]` naming
/// run `i` (whose colour is the `i`-th in both figures): per step when a
/// run has steps, per iteration when a run has iterations.
pub fn overlay_figures(runs: &[RunData], labels: &[String]) -> Vec<(&'static str, Figure)> {
    let mut out = Vec::new();
    if let Some(f) = overlay_steps_figure(runs, labels) {
        out.push((STEPS_STEM, f));
    }
    if let Some(f) = overlay_iterations_figure(runs, labels) {
        out.push((ITERATIONS_STEM, f));
    }
    out
}

/// The runs' tasks, each once, in name order.
fn tasks_of<'a>(runs: impl Iterator<Item = &'a RunData>) -> Vec<&'a str> {
    let mut tasks: Vec<&str> = runs.map(|r| r.task.as_str()).collect();
    tasks.sort_unstable();
    tasks.dedup();
    tasks
}

/// The title of a figure of several runs: how many (and how many of them
/// partial), on which tasks, and what is drawn.
fn overlay_title(drawn: &[&RunData], what: &str) -> String {
    let partial = drawn.iter().filter(|r| r.is_partial()).count();
    let partial = if partial > 0 {
        format!(" ({partial} of them partial)")
    } else {
        String::new()
    };
    format!(
        "crto plot: {}{partial} on {}\n{what}",
        count(drawn.len(), "run"),
        tasks_of(drawn.iter().copied()).join(", ")
    )
}

/// A legend entry for run `i`, "(partial)" added to a run that did not
/// finish.
fn overlay_entry(run: &RunData, label: &str, i: usize) -> LegendEntry {
    LegendEntry {
        label: if run.is_partial() {
            format!("{label} (partial)")
        } else {
            label.to_owned()
        },
        color: color(i),
        dashed: false,
    }
}

/// A panel title: the quantity, and the task when all runs have one.
fn overlay_panel_title(name: &str, tasks: &[&str]) -> String {
    match tasks {
        [task] => format!("{name} on {task}"),
        _ => name.to_owned(),
    }
}

/// Per step, one line per run with steps: its LLM phase, else its last
/// iteration's mean over the rollouts (with a min–max band).
pub fn overlay_steps_figure(runs: &[RunData], labels: &[String]) -> Option<Figure> {
    let drawn: Vec<(usize, &RunData, StepSource)> = runs
        .iter()
        .enumerate()
        .filter_map(|(i, r)| step_source(r).map(|(_, s)| (i, r, s)))
        .collect();
    if drawn.is_empty() {
        return None;
    }
    let tasks = tasks_of(drawn.iter().map(|d| d.1));
    let panels = STEP_QUANTITIES
        .iter()
        .map(|q| Panel {
            title: overlay_panel_title(q.name, &tasks),
            x_label: "step".to_owned(),
            y_label: q.y_label.to_owned(),
            series: drawn.iter().map(|(i, _, s)| s.series(q.of, *i)).collect(),
            y_range: q.y_range,
        })
        .collect();
    let llm = drawn
        .iter()
        .filter(|d| matches!(d.2, StepSource::Llm(_)))
        .count();
    let (what, caption) = if llm == drawn.len() {
        ("per step of the LLM phase of each run".to_owned(), None)
    } else {
        (
            "per step".to_owned(),
            Some(
                "line: the LLM phase; for a run without one, the mean over its last completed iteration's rollouts, band min–max"
                    .to_owned(),
            ),
        )
    };
    let refs: Vec<&RunData> = drawn.iter().map(|d| d.1).collect();
    Some(Figure {
        title: overlay_title(&refs, &what),
        columns: 2,
        panels,
        legend: drawn
            .iter()
            .map(|(i, r, _)| overlay_entry(r, &labels[*i], *i))
            .collect(),
        caption,
    })
}

/// Per iteration, one line per run with iterations.
pub fn overlay_iterations_figure(runs: &[RunData], labels: &[String]) -> Option<Figure> {
    let drawn: Vec<(usize, &RunData)> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| !r.iterations.is_empty())
        .collect();
    if drawn.is_empty() {
        return None;
    }
    let tasks = tasks_of(drawn.iter().map(|d| d.1));
    let panels = ITERATION_QUANTITIES
        .iter()
        .map(|q| Panel {
            title: overlay_panel_title(q.name, &tasks),
            x_label: "iteration".to_owned(),
            y_label: q.y_label.to_owned(),
            series: drawn
                .iter()
                .map(|(i, r)| iteration_series(r, q.of, *i))
                .collect(),
            y_range: q.y_range,
        })
        .collect();
    let refs: Vec<&RunData> = drawn.iter().map(|d| d.1).collect();
    let without = runs.len() - drawn.len();
    let what = if without > 0 {
        format!(
            "per iteration ({} without iterations not drawn)",
            count(without, "run")
        )
    } else {
        "per iteration".to_owned()
    };
    Some(Figure {
        title: overlay_title(&refs, &what),
        columns: 3,
        panels,
        legend: drawn
            .iter()
            .map(|(i, r)| overlay_entry(r, &labels[*i], *i))
            .collect(),
        caption: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn run(dir: &str, method: &str, seed: u64, llm: &str) -> RunData {
        let workflow: toml::Table = format!("method = \"{method}\"\nseed = {seed}\n[llm]\n{llm}\n")
            .parse()
            .unwrap();
        RunData {
            dir: PathBuf::from(dir),
            name: format!("button-press-{method}"),
            method: method.to_owned(),
            task: "button-press".to_owned(),
            seed,
            workflow,
            summary: None,
            iterations: Vec::new(),
            iterations_planned: 0,
            llm_steps: Vec::new(),
            last_iteration: None,
            skipped_lines: 0,
        }
    }

    const OPENAI: &str = "provider = \"openai\"\nmodel = \"models/Qwen2.5-7B-Instruct.gguf\"";
    const SMOL: &str = "provider = \"openai\"\nmodel = \"smollm2-135m-instruct\"";
    const ORACLE: &str = "provider = \"oracle\"\nmodel = \"smollm2-135m-instruct\"";

    #[test]
    fn default_labels_name_the_llm_and_what_differs() {
        // The paper's Fig. 3: LCCT, one seed, different models.
        let runs = [
            run("a", "lcct", 1, OPENAI),
            run("b", "lcct", 1, SMOL),
            run("c", "lcct", 1, ORACLE),
        ];
        assert_eq!(
            run_labels(&runs, &[]),
            ["Qwen2.5-7B-Instruct", "smollm2-135m-instruct", ORACLE_LABEL]
        );
        // Methods and seeds that differ are named; LGC is its method.
        let runs = [
            run("a", "crto", 1, SMOL),
            run("b", "lgc", 2, SMOL),
            run("c", "lcct", 1, SMOL),
        ];
        assert_eq!(
            run_labels(&runs, &[]),
            [
                "crto smollm2-135m-instruct seed=1",
                "lgc seed=2",
                "lcct smollm2-135m-instruct seed=1"
            ]
        );
    }

    #[test]
    fn labels_from_keys_and_labels_that_coincide() {
        let runs = [
            run("runs/x/t1-s1", "lcct", 1, OPENAI),
            run("runs/x/t2-s1", "lcct", 1, OPENAI),
            run("runs/y/t3-s3", "lgc", 3, OPENAI),
        ];
        let keys = ["llm.model".to_owned(), "llm.nope".to_owned()];
        assert_eq!(
            run_labels(&runs, &keys),
            [
                "model=Qwen2.5-7B-Instruct nope=(unset) (t1-s1)",
                "model=Qwen2.5-7B-Instruct nope=(unset) (t2-s1)",
                "lgc"
            ]
        );
    }
}
