//! Semantic checks of a loaded workflow: value ranges, keys that the method
//! or task kind requires, referenced files, and the scene's sites, bodies
//! and joints (read through a [`SceneInspector`]; this module never opens
//! MuJoCo itself). A shipped task's required sites are its `sim` task
//! spec's; a custom task's are the ones its `[task]` names.

use std::path::Path;

use super::error::WorkflowError;
use super::explain::add_fix;
use super::load::{Overrides, load};
use super::origin::Origins;
use super::schema::{TaskKind, Workflow};
use crate::llm::Provider;

/// What validation needs to know about a scene. The MuJoCo-backed
/// implementation is `runner::plan::MujocoInspector`; tests use a fake.
pub trait SceneInspector {
    /// The names of the scene's sites, or why the scene cannot be read.
    fn sites(&self, scene: &Path) -> Result<Vec<String>, String>;
    /// The names of the scene's bodies.
    fn bodies(&self, scene: &Path) -> Result<Vec<String>, String>;
    /// The names of the scene's joints.
    fn joints(&self, scene: &Path) -> Result<Vec<String>, String>;
    /// The names of the scene's actuators (unnamed ones are not listed).
    fn actuators(&self, scene: &Path) -> Result<Vec<String>, String>;
}

/// `crto check`: [`load`] then [`validate`].
pub fn check(
    path: &Path,
    overrides: &Overrides,
    inspector: &dyn SceneInspector,
) -> Result<Workflow, WorkflowError> {
    let workflow = load(path, overrides)?;
    validate(&workflow, inspector)?;
    Ok(workflow)
}

/// Checks, in this order, values and required keys, then that referenced
/// files exist, then the scene. Returns the first problem.
///
/// Each part (name, task, LLM, cost, LQR, run, files) is checked even when
/// an earlier one failed, so one `crto check` reports a problem in each;
/// the scene is read only when the task and files are sound.
pub fn validate(workflow: &Workflow, inspector: &dyn SceneInspector) -> Result<(), WorkflowError> {
    let c = Checker {
        origins: &workflow.origins,
    };
    let w = workflow;
    let mut parts = vec![c.name(w), c.task(w)];
    if w.uses_llm() {
        parts.push(c.llm(w));
    }
    parts.extend([c.cost(w), c.lqr(w), c.run(w), c.files(w)]);
    let mut errors: Vec<WorkflowError> = parts.into_iter().filter_map(Result::err).collect();
    if errors.is_empty() {
        c.scene(w, inspector)?;
    }
    match errors.len() {
        0 => Ok(()),
        1 => Err(errors.remove(0)),
        _ => Err(WorkflowError::Several(errors)),
    }
}

/// The longest episode (`task.horizon`, `llm.steps`): Meta-World's are 500.
const MAX_HORIZON: usize = 10_000;

/// The longest workflow `name` (a folder name; file systems allow 255).
const MAX_NAME: usize = 200;

/// The largest `lqr.init_var`: the initial controller's action variance,
/// in units of the action scale (1 is a full-range step).
const MAX_INIT_VAR: f64 = 1e4;

/// The most worker threads `run.threads` may ask for.
const MAX_THREADS: usize = 1024;

mod task;

struct Checker<'a> {
    origins: &'a Origins,
}

impl Checker<'_> {
    fn invalid(&self, key: &str, expected: String, found: String, fix: String) -> WorkflowError {
        WorkflowError::InvalidValue {
            at: self.origins.at(key),
            expected,
            found,
            fix,
        }
    }

    fn missing(
        &self,
        key: &str,
        required_by: String,
        expected: &str,
        example: &str,
    ) -> WorkflowError {
        WorkflowError::MissingKey {
            at: self.origins.at_missing(key),
            expected: expected.to_string(),
            required_by: Some(required_by),
            fix: add_fix(key, example),
        }
    }

    fn at_least(&self, key: &str, value: usize, min: usize) -> Result<(), WorkflowError> {
        if value >= min {
            return Ok(());
        }
        Err(self.invalid(
            key,
            format!("an integer >= {min}"),
            value.to_string(),
            format!("set {key} to {min} or more"),
        ))
    }

    /// `value` in `min..=max` (a few zeros too many must not exhaust memory).
    fn within(&self, key: &str, value: usize, min: usize, max: usize) -> Result<(), WorkflowError> {
        self.at_least(key, value, min)?;
        if value <= max {
            return Ok(());
        }
        Err(self.invalid(
            key,
            format!("an integer from {min} to {max}"),
            value.to_string(),
            format!("set {key} to {max} or less"),
        ))
    }

    fn non_negative(&self, key: &str, value: f64, fix: &str) -> Result<(), WorkflowError> {
        if value >= 0.0 && value.is_finite() {
            return Ok(());
        }
        Err(self.invalid(
            key,
            "a number >= 0".into(),
            value.to_string(),
            fix.to_string(),
        ))
    }

    fn positive(&self, key: &str, value: f64) -> Result<(), WorkflowError> {
        if value > 0.0 && value.is_finite() {
            return Ok(());
        }
        Err(self.invalid(
            key,
            "a number > 0".into(),
            value.to_string(),
            format!("set {key} to a positive number"),
        ))
    }

    fn name(&self, w: &Workflow) -> Result<(), WorkflowError> {
        if w.name.is_empty() || w.name.contains(['/', '\\']) || w.name.len() > MAX_NAME {
            // A long name is shown cut: the message stays one paragraph.
            let shown: String = w.name.chars().take(40).collect();
            let found = match w.name.len() > shown.len() {
                true => format!("{shown:?}... ({} bytes)", w.name.len()),
                false => format!("{shown:?}"),
            };
            return Err(self.invalid(
                "name",
                format!(
                    "a non-empty name without `/` of at most {MAX_NAME} bytes (it names the run directory)"
                ),
                found,
                "set name to a word such as \"button-press-lgc\"".into(),
            ));
        }
        Ok(())
    }

    fn run(&self, w: &Workflow) -> Result<(), WorkflowError> {
        if w.run.threads > MAX_THREADS {
            return Err(self.invalid(
                "run.threads",
                format!("an integer from 0 (every core) to {MAX_THREADS}"),
                w.run.threads.to_string(),
                "set run.threads to 0 to use every core, or to a number of threads".into(),
            ));
        }
        if w.run.out.as_os_str().is_empty() {
            return Err(self.invalid(
                "run.out",
                "a directory path".into(),
                "an empty string".into(),
                "set run.out to a directory such as \"runs\"".into(),
            ));
        }
        Ok(())
    }

    fn llm(&self, w: &Workflow) -> Result<(), WorkflowError> {
        let l = &w.llm;
        let method = format!("method = {:?}", method_name(w));
        for (key, path) in w.prompts.entries() {
            if path.is_none() {
                let example = format!(
                    "{key} = \"../prompts/{}/{key}.{}\"",
                    task_dir(w),
                    if key == "demos" { "jsonl" } else { "md" }
                );
                return Err(self.missing(
                    &format!("prompts.{key}"),
                    method.clone(),
                    "the path of a prompt file",
                    &example,
                ));
            }
        }
        if !(0.0..=2.0).contains(&l.temperature) {
            return Err(self.invalid(
                "llm.temperature",
                "a number from 0 to 2 (the range OpenAI-compatible servers take)".into(),
                l.temperature.to_string(),
                "set llm.temperature to 0 for greedy decoding or a small positive number".into(),
            ));
        }
        self.at_least("llm.max_tokens", l.max_tokens as usize, 1)?;
        self.at_least("llm.timeout_s", l.timeout_s as usize, 1)?;
        self.within("llm.steps", l.steps, 1, MAX_HORIZON)?;
        if w.method == super::Method::Crto && l.steps > w.task.horizon {
            return Err(self.invalid(
                "llm.steps",
                format!("an integer <= task.horizon ({})", w.task.horizon),
                l.steps.to_string(),
                "shorten the LLM phase or lengthen the horizon".into(),
            ));
        }
        match l.provider {
            Provider::Openai => {
                if let Err(problem) = crate::llm::check_base_url(&l.base_url) {
                    return Err(self.invalid(
                        "llm.base_url",
                        format!("an http:// or https:// URL ({problem})"),
                        format!("{:?}", l.base_url),
                        "set llm.base_url to the server's OpenAI-compatible root, e.g. \"http://127.0.0.1:8080/v1\"".into(),
                    ));
                }
                if l.model.is_empty() {
                    return Err(self.invalid(
                        "llm.model",
                        "a model name".into(),
                        "an empty string".into(),
                        "set llm.model to a model the server serves".into(),
                    ));
                }
            }
            Provider::Oracle | Provider::Scripted if w.task.kind == TaskKind::Custom => {
                return Err(WorkflowError::NotAllowed {
                    at: self.origins.at("llm.provider"),
                    reason: "for kind \"custom\"".into(),
                    fix: "the oracle is a shipped task's scripted expert, and a custom task has none; \
                          use provider = \"openai\", \"feedback\" or \"replay\""
                        .into(),
                });
            }
            Provider::Replay if l.replay.is_none() => {
                return Err(self.missing(
                    "llm.replay",
                    "llm.provider = \"replay\"".into(),
                    "the path of a previous run's llm.jsonl",
                    "replay = \"runs/<name>/<run>/llm.jsonl\"",
                ));
            }
            _ => {}
        }
        Ok(())
    }

    fn cost(&self, w: &Workflow) -> Result<(), WorkflowError> {
        let c = &w.cost;
        for (key, value) in [
            ("cost.w_u", c.w_u),
            ("cost.w_reach", c.w_reach),
            ("cost.w_goal", c.w_goal),
            ("cost.l1", c.l1),
            ("cost.l2", c.l2),
            ("cost.w_collision", c.w_collision),
        ] {
            self.non_negative(
                key,
                value,
                &format!(
                    "weights cannot be negative: set {key} to 0 or more (0 switches the term off)"
                ),
            )?;
        }
        self.positive("cost.alpha", c.alpha)?;
        self.positive("cost.collision_margin", c.collision_margin)?;
        self.non_negative(
            "cost.final_weight",
            c.final_weight,
            "set cost.final_weight to 0 or more (1 keeps the last step like the others)",
        )
    }

    fn lqr(&self, w: &Workflow) -> Result<(), WorkflowError> {
        let q = &w.lqr;
        self.within("lqr.iterations", q.iterations, 1, 100_000)?;
        self.within("lqr.samples", q.samples, 2, 10_000)?;
        self.within("lqr.eval_samples", q.eval_samples, 0, 10_000)?;
        self.positive("lqr.kl_step", q.kl_step)?;
        self.positive("lqr.min_step_mult", q.min_step_mult)?;
        self.positive("lqr.max_step_mult", q.max_step_mult)?;
        if q.max_step_mult < q.min_step_mult {
            return Err(self.invalid(
                "lqr.max_step_mult",
                format!("a number >= lqr.min_step_mult ({})", q.min_step_mult),
                q.max_step_mult.to_string(),
                "raise lqr.max_step_mult or lower lqr.min_step_mult".into(),
            ));
        }
        self.positive("lqr.init_var", q.init_var)?;
        if q.init_var > MAX_INIT_VAR {
            return Err(self.invalid(
                "lqr.init_var",
                format!("a number > 0 and at most {MAX_INIT_VAR:e}"),
                format!("{:e}", q.init_var),
                "set lqr.init_var to the initial action variance, e.g. 1.0".into(),
            ));
        }
        if !(0.0..=1.0).contains(&q.prior_ratio) {
            return Err(self.invalid(
                "lqr.prior_ratio",
                "a number in 0..=1".into(),
                q.prior_ratio.to_string(),
                "set lqr.prior_ratio to the share of row 0's rollouts that replay the LLM's actions exactly, from 0 to 1".into(),
            ));
        }
        if q.llm_prior_weight > 1000 {
            return Err(self.invalid(
                "lqr.llm_prior_weight",
                "a whole number from 0 to 1000".into(),
                q.llm_prior_weight.to_string(),
                "set lqr.llm_prior_weight to how many copies of the LLM's transitions the GMM prior keeps (0: none kept)".into(),
            ));
        }
        self.within("lqr.max_clusters", q.max_clusters, 1, 10_000)?;
        self.at_least("lqr.min_samples_per_cluster", q.min_samples_per_cluster, 1)?;
        self.within("lqr.max_samples", q.max_samples, 1, 10_000)?;
        self.positive("lqr.strength", q.strength)
    }

    fn files(&self, w: &Workflow) -> Result<(), WorkflowError> {
        self.file("task.scene", &w.task.scene)?;
        if w.uses_llm() {
            for (key, path) in w.prompts.entries() {
                if let Some(path) = path {
                    self.file(&format!("prompts.{key}"), path)?;
                }
            }
            if w.llm.provider == Provider::Replay
                && let Some(replay) = &w.llm.replay
            {
                self.file("llm.replay", replay)?;
            }
        }
        Ok(())
    }

    fn file(&self, key: &str, path: &Path) -> Result<(), WorkflowError> {
        if path.is_file() {
            return Ok(());
        }
        Err(WorkflowError::MissingFile {
            at: self.origins.at(key),
            written: self
                .origins
                .written(key)
                .map_or_else(|| path.display().to_string(), str::to_string),
            resolved: path.to_path_buf(),
        })
    }
}

fn method_name(w: &Workflow) -> &'static str {
    w.method.as_str()
}

fn task_dir(w: &Workflow) -> &'static str {
    match w.task.kind {
        TaskKind::Custom => "my-task",
        kind => kind.as_str(),
    }
}
