//! The workflow schema: one struct per TOML table, each with its defaults.
//! `[llm]` and `[prompts]` are `llm`'s own types, the enums of `[cost]` and
//! `[lqr]` are `lgc`'s, the shipped tasks are `sim`'s; what is the
//! workflow's own is the whole, `[task]` (with its custom parts), `[cost]`,
//! `[lqr]` and `[run]`.
//!
//! Every struct denies unknown keys; keys are the field names. The types
//! are plain serde: a `Workflow` (de)serializes with any format. Paths are
//! resolved by [`load`](super::load): against the directory of the file
//! that set them, so a loaded `Workflow` never depends on the directory it
//! was loaded from.

use std::fmt;
use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::origin::Origins;
pub use super::task::{CustomTask, TaskConfig, TaskKind};
use crate::lgc::{
    AfterReplay, Curvature, GmmPriorConfig, InitAround, InitKind, LgcConfig, PriorKind, RampKind,
};
use crate::llm::{LlmConfig, PromptsConfig};
use crate::types::choice;

/// A whole workflow, fully resolved: every layer merged, every path absolute.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Workflow {
    /// The run's name; the run directory is `run.out/<name>/...`.
    pub name: String,
    /// The file this one extends, resolved. Not written by [`Workflow::to_toml`],
    /// whose output already holds every inherited value.
    #[serde(default, skip_serializing)]
    pub extends: Option<PathBuf>,
    #[serde(default)]
    pub method: Method,
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub task: TaskConfig,
    #[serde(default)]
    pub prompts: PromptsConfig,
    #[serde(default)]
    pub llm: LlmConfig,
    #[serde(default)]
    pub cost: CostConfig,
    #[serde(default)]
    pub lqr: LqrConfig,
    #[serde(default)]
    pub run: RunConfig,
    /// Where each value came from (file, environment, `--set`); filled by
    /// [`load`](super::load), used to name the source in validation errors.
    #[serde(skip)]
    pub origins: Origins,
}

fn default_seed() -> u64 {
    1
}

impl Workflow {
    /// What is accepted but deserves a word: an old name.
    pub fn warnings(&self) -> Vec<String> {
        let mut warnings = Vec::new();
        if self.llm.provider == crate::llm::Provider::Scripted {
            warnings.push(
                "llm.provider = \"scripted\" is the old name of \"oracle\": the task's scripted \
                 expert, which reads privileged simulator positions (TCP, object, goal) that no \
                 LLM is told; write provider = \"oracle\" (results are the same)"
                    .to_string(),
            );
        }
        warnings
    }

    /// The fully resolved workflow as TOML (for `crto check --print` and the
    /// run directory's `workflow.toml`). Loading the text again gives back an
    /// equal `Workflow`: paths are absolute and `extends` is dropped.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect(
            "a Workflow serializes to TOML: string keys only, no None in arrays, \
             and its paths come from UTF-8 TOML strings joined to UTF-8 directories",
        )
    }

    /// The dotted keys whose values differ between `self` and `other`, in
    /// key order, each with its value in both as TOML text ("(unset)"
    /// where one has none).
    pub fn differences(&self, other: &Workflow) -> Vec<(String, String, String)> {
        let table = |w: &Workflow| -> toml::Table {
            toml::Table::try_from(w).expect("a Workflow serializes to TOML (see to_toml)")
        };
        let (a, b) = (table(self), table(other));
        let values = |t| -> std::collections::BTreeMap<String, String> {
            super::leaves(t)
                .into_iter()
                .map(|(k, v)| (k, v.to_string()))
                .collect()
        };
        let (a, b) = (values(&a), values(&b));
        let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        let text = |v: Option<&String>| v.cloned().unwrap_or_else(|| "(unset)".to_owned());
        keys.into_iter()
            .filter(|k| a.get(*k) != b.get(*k))
            .map(|k| (k.clone(), text(a.get(k)), text(b.get(k))))
            .collect()
    }

    /// Every path a file can set, by key, for resolution while loading.
    pub(crate) fn paths_mut(&mut self) -> Vec<(&'static str, &mut PathBuf)> {
        let mut paths: Vec<(&'static str, &mut PathBuf)> =
            vec![("task.scene", &mut self.task.scene)];
        let p = &mut self.prompts;
        for (key, path) in [
            ("prompts.role", &mut p.role),
            ("prompts.state_space", &mut p.state_space),
            ("prompts.action_space", &mut p.action_space),
            ("prompts.feedback", &mut p.feedback),
            ("prompts.task", &mut p.task),
            ("prompts.demos", &mut p.demos),
            ("llm.replay", &mut self.llm.replay),
            ("extends", &mut self.extends),
        ] {
            if let Some(path) = path {
                paths.push((key, path));
            }
        }
        paths
    }

    /// Whether the method runs the LLM (and so needs prompts and an LLM provider).
    pub fn uses_llm(&self) -> bool {
        self.method.uses_llm()
    }
}

choice! {
    /// The algorithm a run uses.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "lowercase")]
    pub enum Method {
        /// LLM phase, then LGC seeded with its transitions (the paper's method).
        #[default]
        Crto,
        /// LGC alone from the initial controller.
        Lgc,
        /// The LLM controls alone for the whole horizon.
        Lcct,
    }
}

impl Method {
    /// Whether the method has an LLM phase.
    pub fn uses_llm(self) -> bool {
        self != Method::Lgc
    }

    /// The spelling used in workflow files.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Crto => "crto",
            Method::Lgc => "lgc",
            Method::Lcct => "lcct",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `[cost]`: eq. (11), `l = w_u |u|^2 + w_reach l(d_reach) + w_goal l(d_goal)`
/// with `l(d) = l1 d^2 + l2 log(d^2 + alpha)`, plus for a task with
/// obstacles `w_collision Σ_b max(0, collision_margin - sd_b(tcp))^2`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CostConfig {
    pub w_u: f64,
    pub w_reach: f64,
    pub w_goal: f64,
    pub l1: f64,
    pub l2: f64,
    /// > 0: keeps the log term finite at d = 0.
    pub alpha: f64,
    pub ramp: RampKind,
    /// Multiplier of the state cost at the last step.
    pub final_weight: f64,
    /// The log term's Hessian in the optimiser's quadratic model: `exact`,
    /// or `non_negative` (its concave radial part clamped to zero, a
    /// Gauss-Newton-like model with exact value and gradient).
    pub curvature: Curvature,
    /// Weight of the obstacle penalty on the TCP (tasks with obstacles only;
    /// 0 switches it off).
    pub w_collision: f64,
    /// How far from an obstacle the penalty starts (m), > 0.
    pub collision_margin: f64,
}

impl Default for CostConfig {
    fn default() -> Self {
        CostConfig {
            w_u: 1.0,
            w_reach: 1.0,
            w_goal: 1.0,
            l1: 1.0,
            l2: 1.0,
            alpha: 1e-4,
            ramp: RampKind::Constant,
            final_weight: 1.0,
            curvature: Curvature::NonNegative,
            w_collision: 0.0,
            collision_margin: 0.05,
        }
    }
}

/// `[lqr]`: the LGC loop (docs/lgc.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LqrConfig {
    /// LGC iterations, >= 1.
    pub iterations: usize,
    /// N: rollouts per iteration, >= 2.
    pub samples: usize,
    /// Rollouts of the last row, the final controller's evaluation; 0: N.
    pub eval_samples: usize,
    /// Base KL step epsilon, > 0.
    pub kl_step: f64,
    pub min_step_mult: f64,
    pub max_step_mult: f64,
    pub init: InitKind,
    /// Variance of the initial controller, > 0.
    pub init_var: f64,
    pub prior: PriorKind,
    /// CRTO: what the initial controller is built around, the start state
    /// or the LLM phase's trajectory.
    pub init_around: InitAround,
    /// CRTO: share of row 0's rollouts that replay the LLM's actions
    /// exactly (no exploration noise) for its H steps, 0..=1.
    pub prior_ratio: f64,
    /// CRTO: what the exactly replayed rollouts do after the LLM's steps
    /// when the initial controller holds the start (`init_around = "start"`).
    pub after_replay: AfterReplay,
    /// CRTO: copies of the LLM phase's transitions kept in the GMM prior's
    /// data for the whole run; 0: they enter once, as one batch of the
    /// buffer, and leave it like any batch after `max_samples` batches.
    pub llm_prior_weight: usize,
    /// GMM prior: clusters, samples per cluster, samples kept, strength.
    pub max_clusters: usize,
    pub min_samples_per_cluster: usize,
    pub max_samples: usize,
    pub strength: f64,
}

impl Default for LqrConfig {
    /// The loop's own defaults; the optimiser's are `lgc`'s.
    fn default() -> Self {
        let lgc = LgcConfig::default();
        let gmm = GmmPriorConfig::default();
        LqrConfig {
            iterations: 10,
            samples: 5,
            eval_samples: 0,
            kl_step: lgc.kl_step,
            min_step_mult: lgc.min_step_mult,
            max_step_mult: lgc.max_step_mult,
            init: InitKind::default(),
            init_var: 0.5,
            prior: lgc.prior,
            init_around: InitAround::default(),
            prior_ratio: 0.0,
            after_replay: AfterReplay::default(),
            llm_prior_weight: 0,
            max_clusters: gmm.max_clusters,
            min_samples_per_cluster: gmm.min_samples_per_cluster,
            max_samples: gmm.max_samples,
            strength: gmm.strength,
        }
    }
}

impl LqrConfig {
    /// The optimiser's settings: `lgc`'s defaults with this table's keys
    /// (the GMM prior seeded with the run's `seed`).
    pub fn lgc_config(&self, seed: u64) -> LgcConfig {
        LgcConfig {
            kl_step: self.kl_step,
            min_step_mult: self.min_step_mult,
            max_step_mult: self.max_step_mult,
            prior: self.prior,
            gmm: GmmPriorConfig {
                max_clusters: self.max_clusters,
                min_samples_per_cluster: self.min_samples_per_cluster,
                max_samples: self.max_samples,
                strength: self.strength,
                seed,
                ..GmmPriorConfig::default()
            },
            ..LgcConfig::default()
        }
    }
}

/// `[run]`: where runs go and how many threads they use.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Run directory root, relative to the current directory (kept as written).
    pub out: PathBuf,
    /// Worker threads; 0 = all cores.
    pub threads: usize,
    /// Writes `memory.jsonl.zst` (zstd frames) instead of `memory.jsonl`,
    /// a fifth of its size; every reader in crto reads both.
    pub compress_memory: bool,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            out: PathBuf::from("runs"),
            threads: 0,
            compress_memory: false,
        }
    }
}

/// `path` made absolute (against the current directory) and lexically
/// cleaned; the file need not exist.
pub(crate) fn absolute_clean(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    clean(&abs)
}

/// Removes `.` and resolves `..` lexically (`a/b/../c` -> `a/c`).
pub(crate) fn clean(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if matches!(out.components().next_back(), Some(Component::Normal(_))) {
                    out.pop();
                } else if !out.has_root() {
                    out.push("..");
                }
            }
            other => out.push(other),
        }
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim;

    #[test]
    fn clean_resolves_dots_lexically() {
        assert_eq!(clean(Path::new("/a/b/../c/./d")), PathBuf::from("/a/c/d"));
        assert_eq!(clean(Path::new("a/../../b")), PathBuf::from("../b"));
        assert_eq!(clean(Path::new("/..")), PathBuf::from("/"));
        assert_eq!(clean(Path::new("./")), PathBuf::from("."));
    }

    #[test]
    fn required_sites_come_from_the_task_spec() {
        assert_eq!(
            TaskKind::Shipped(sim::TaskKind::ButtonPress).required_sites(),
            ["leftEndEffector", "buttonStart", "hole"]
        );
        assert_eq!(
            TaskKind::Shipped(sim::TaskKind::DrawerClose).required_sites(),
            ["rightEndEffector", "leftEndEffector", "handle", "goal"]
        );
        assert_eq!(
            TaskKind::Shipped(sim::TaskKind::WindowClose).required_sites(),
            [
                "rightEndEffector",
                "leftEndEffector",
                "handleCloseStart",
                "goal"
            ]
        );
        assert!(TaskKind::Custom.required_sites().is_empty());
    }

    #[test]
    fn task_kinds_are_spelled_as_sim_names_them() {
        assert_eq!(
            TaskKind::spellings(),
            [
                "button-press",
                "drawer-close",
                "window-close",
                "panda-shelf",
                "custom"
            ]
        );
        for name in TaskKind::spellings() {
            assert_eq!(TaskKind::from_name(&name).unwrap().as_str(), name);
        }
        assert_eq!(TaskKind::from_name("button_press"), None);
    }
}
