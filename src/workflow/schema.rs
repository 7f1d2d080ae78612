//! The workflow schema: one struct per TOML table, each with its defaults.
//!
//! Every struct denies unknown keys; keys are the field names. The types
//! are plain serde: a `Workflow` (de)serializes with any format. Paths are
//! resolved by [`load`](super::load): against the directory of the file
//! that set them, so a loaded `Workflow` never depends on the directory it
//! was loaded from.

use std::fmt;
use std::num::NonZeroUsize;
use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::origin::Origins;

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
    /// The fully resolved workflow as TOML (for `crto check --print` and the
    /// run directory's `workflow.toml`). Loading the text again gives back an
    /// equal `Workflow`: paths are absolute and `extends` is dropped.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect(
            "a Workflow serializes to TOML: string keys only, no None in arrays, \
             and its paths come from UTF-8 TOML strings joined to UTF-8 directories",
        )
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
        self.method != Method::Lgc
    }
}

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

impl Method {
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

/// Which task the scene implements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    ButtonPress,
    DrawerClose,
    WindowClose,
    /// Any MJCF whose hand is welded to a mocap body; the workflow names its parts.
    Custom,
}

impl TaskKind {
    /// The sites a scene must define for this kind; empty for `Custom`, whose
    /// sites the workflow names.
    pub fn required_sites(self) -> &'static [&'static str] {
        match self {
            TaskKind::ButtonPress => &["leftEndEffector", "buttonStart", "hole"],
            TaskKind::DrawerClose => &["rightEndEffector", "leftEndEffector", "handle", "goal"],
            TaskKind::WindowClose => &[
                "rightEndEffector",
                "leftEndEffector",
                "handleCloseStart",
                "goal",
            ],
            TaskKind::Custom => &[],
        }
    }

    /// The spelling used in workflow files.
    pub fn as_str(self) -> &'static str {
        match self {
            TaskKind::ButtonPress => "button-press",
            TaskKind::DrawerClose => "drawer-close",
            TaskKind::WindowClose => "window-close",
            TaskKind::Custom => "custom",
        }
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `[task]`: the scene and, for `kind = "custom"`, its parts.
///
/// The `Option` keys are for `kind = "custom"` only: required there (except
/// `object_joint` and `object_joint_init`) and rejected for the shipped kinds,
/// whose parts are fixed in `sim`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    pub kind: TaskKind,
    /// The MJCF scene; absolute after loading.
    pub scene: PathBuf,
    /// T: steps per episode, >= 1.
    #[serde(default = "default_horizon")]
    pub horizon: usize,
    /// The tool centre point is the mean of these sites.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcp_sites: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_site: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_site: Option<String>,
    /// The axis goalDist is measured along, or `all` for the 3-D distance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_axis: Option<GoalAxis>,
    /// Success when goalDist < this (m), > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_threshold: Option<f64>,
    /// Hand start position (m, world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_init: Option<[f64; 3]>,
    /// The mocap body placed at the drawn object position.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture_body: Option<String>,
    /// The object position is drawn uniformly in [object_low, object_high].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_low: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_high: Option<[f64; 3]>,
    /// A joint set to `object_joint_init` at reset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_joint: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_joint_init: Option<f64>,
}

fn default_horizon() -> usize {
    200
}

/// The parts of a custom task, all present (see [`TaskConfig::custom`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CustomTask {
    pub tcp_sites: Vec<String>,
    pub object_site: String,
    pub goal_site: String,
    pub goal_axis: GoalAxis,
    pub success_threshold: f64,
    pub hand_init: [f64; 3],
    pub fixture_body: String,
    pub object_low: [f64; 3],
    pub object_high: [f64; 3],
    /// The joint and its value at reset.
    pub object_joint: Option<(String, f64)>,
}

impl TaskConfig {
    /// The custom task's parts, when `kind = "custom"` and every required key
    /// is set (always so after [`validate`](super::validate) succeeded).
    pub fn custom(&self) -> Option<CustomTask> {
        if self.kind != TaskKind::Custom {
            return None;
        }
        Some(CustomTask {
            tcp_sites: self.tcp_sites.clone()?,
            object_site: self.object_site.clone()?,
            goal_site: self.goal_site.clone()?,
            goal_axis: self.goal_axis?,
            success_threshold: self.success_threshold?,
            hand_init: self.hand_init?,
            fixture_body: self.fixture_body.clone()?,
            object_low: self.object_low?,
            object_high: self.object_high?,
            object_joint: self
                .object_joint
                .clone()
                .map(|j| (j, self.object_joint_init.unwrap_or(0.0))),
        })
    }
}

/// Which part of the distance goalDist measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GoalAxis {
    X,
    Y,
    Z,
    /// The full 3-D distance.
    All,
}

/// `[prompts]`: the five prompt sections and the demonstrations, each a file
/// (absolute after loading). Required for methods that run the LLM.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PromptsConfig {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub role: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub state_space: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_space: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub feedback: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub task: Option<PathBuf>,
    /// D_dem: (state, feedback, action) steps as JSONL.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub demos: Option<PathBuf>,
}

impl PromptsConfig {
    /// Every prompt key with its value, in file order.
    pub fn entries(&self) -> [(&'static str, Option<&Path>); 6] {
        [
            ("role", self.role.as_deref()),
            ("state_space", self.state_space.as_deref()),
            ("action_space", self.action_space.as_deref()),
            ("feedback", self.feedback.as_deref()),
            ("task", self.task.as_deref()),
            ("demos", self.demos.as_deref()),
        ]
    }
}

/// Where the LLM's answers come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Provider {
    /// Any OpenAI-compatible `/chat/completions` endpoint.
    #[default]
    Openai,
    /// The task's scripted expert; no network.
    Scripted,
    /// Answers from a previous run's `llm.jsonl` (`llm.replay`).
    Replay,
    /// A non-privileged stand-in for a reasoning LLM: it reads only the
    /// messages (`llm::FeedbackBackend`); no network.
    Feedback,
}

/// How much history each LLM call sees: `"all"` or `"last:N"` (N >= 1):
/// at least the last N exchanges, dropped N at a time (so N to 2N - 1) to
/// keep the server's prompt cache valid (see `llm::Conversation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Memory {
    #[default]
    All,
    Last(NonZeroUsize),
}

impl fmt::Display for Memory {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Memory::All => f.write_str("all"),
            Memory::Last(n) => write!(f, "last:{n}"),
        }
    }
}

impl std::str::FromStr for Memory {
    type Err = ();
    fn from_str(s: &str) -> Result<Self, ()> {
        if s == "all" {
            return Ok(Memory::All);
        }
        let n = s.strip_prefix("last:").ok_or(())?;
        n.parse::<NonZeroUsize>().map(Memory::Last).map_err(|_| ())
    }
}

impl Serialize for Memory {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Memory {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(|()| {
            serde::de::Error::invalid_value(
                serde::de::Unexpected::Str(&s),
                &"\"all\" or \"last:N\" with N >= 1",
            )
        })
    }
}

/// Constrained decoding of the LLM's replies (DESIGN.md section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Constrain {
    /// A GBNF grammar (llama.cpp).
    #[default]
    Grammar,
    /// `response_format` with a JSON schema.
    JsonSchema,
    None,
}

/// `[llm]`: the LLM endpoint and the LLM phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LlmConfig {
    pub provider: Provider,
    pub base_url: String,
    pub model: String,
    /// The name of the environment variable holding the API key; the key
    /// itself is never in a workflow.
    pub api_key_env: String,
    pub temperature: f64,
    pub seed: u64,
    pub max_tokens: u32,
    pub stop: Vec<String>,
    pub timeout_s: u64,
    /// Transport retries with backoff.
    pub retries: u32,
    /// Corrective re-prompts for a non-compliant reply.
    pub repairs: u32,
    /// H: length of the LLM trajectory, 1..=task.horizon.
    pub steps: usize,
    pub memory: Memory,
    pub constrain: Constrain,
    /// A previous run's `llm.jsonl`; required when `provider = "replay"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replay: Option<PathBuf>,
}

impl Default for LlmConfig {
    fn default() -> Self {
        LlmConfig {
            provider: Provider::Openai,
            base_url: "http://127.0.0.1:8080/v1".into(),
            model: "smollm2-135m-instruct".into(),
            api_key_env: "OPENAI_API_KEY".into(),
            temperature: 0.0,
            seed: 0,
            max_tokens: 48,
            stop: Vec::new(),
            timeout_s: 60,
            retries: 3,
            repairs: 2,
            steps: 20,
            memory: Memory::All,
            constrain: Constrain::Grammar,
            replay: None,
        }
    }
}

/// How the cost weights grow over the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ramp {
    #[default]
    Constant,
    Linear,
    Quadratic,
    FinalOnly,
}

/// `[cost]`: eq. (11), `l = w_u |u|^2 + w_reach l(d_reach) + w_goal l(d_goal)`
/// with `l(d) = l1 d^2 + l2 log(d^2 + alpha)`.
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
    pub ramp: Ramp,
    /// Multiplier of the state cost at the last step.
    pub final_weight: f64,
    /// The log term's Hessian in the optimiser's quadratic model: `exact`,
    /// or `non_negative` (its concave radial part clamped to zero, a
    /// Gauss-Newton-like model with exact value and gradient).
    pub curvature: Curvature,
}

/// How the distance cost's curvature enters the optimiser's model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Curvature {
    Exact,
    #[default]
    NonNegative,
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
            ramp: Ramp::Constant,
            final_weight: 1.0,
            curvature: Curvature::NonNegative,
        }
    }
}

/// The initial linear-Gaussian controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitKind {
    Pd,
    #[default]
    Lqr,
}

/// What CRTO's replayed rollouts do after the LLM's H steps: the initial
/// controller with its exploration noise, which holds a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterReplay {
    /// Hold where the LLM left the arm (the controller sees the state
    /// shifted back by the LLM's displacement).
    #[default]
    HoldEnd,
    /// Hold the start state, as the initial controller is built (GPS's
    /// `init_lqr`): the arm is pulled back from where the LLM left it.
    HoldStart,
}

/// The dynamics prior.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PriorKind {
    None,
    #[default]
    Gmm,
}

/// `[lqr]`: the LGC loop (GPS-SPEC.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LqrConfig {
    /// LGC iterations, >= 1.
    pub iterations: usize,
    /// N: rollouts per iteration, >= 2.
    pub samples: usize,
    /// Base KL step epsilon, > 0.
    pub kl_step: f64,
    pub min_step_mult: f64,
    pub max_step_mult: f64,
    pub init: InitKind,
    /// Variance of the initial controller, > 0.
    pub init_var: f64,
    pub prior: PriorKind,
    /// Share of the initial rollouts that replay the LLM trajectory, 0..=1.
    pub prior_ratio: f64,
    /// What the replayed rollouts do after the LLM's steps.
    pub after_replay: AfterReplay,
    /// GMM prior: clusters, samples per cluster, samples kept, strength.
    pub max_clusters: usize,
    pub min_samples_per_cluster: usize,
    pub max_samples: usize,
    pub strength: f64,
}

impl Default for LqrConfig {
    fn default() -> Self {
        LqrConfig {
            iterations: 10,
            samples: 5,
            kl_step: 0.2,
            min_step_mult: 0.01,
            max_step_mult: 10.0,
            init: InitKind::Lqr,
            init_var: 0.5,
            prior: PriorKind::Gmm,
            prior_ratio: 1.0,
            after_replay: AfterReplay::HoldEnd,
            max_clusters: 20,
            min_samples_per_cluster: 40,
            max_samples: 20,
            strength: 1.0,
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
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            out: PathBuf::from("runs"),
            threads: 0,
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

    #[test]
    fn memory_parses_all_and_last_n() {
        assert_eq!("all".parse(), Ok(Memory::All));
        assert_eq!(
            "last:3".parse(),
            Ok(Memory::Last(NonZeroUsize::new(3).unwrap()))
        );
        for bad in ["last:0", "last:", "last:-1", "first:2", "ALL", ""] {
            assert_eq!(bad.parse::<Memory>(), Err(()), "{bad}");
        }
        assert_eq!(
            Memory::Last(NonZeroUsize::new(7).unwrap()).to_string(),
            "last:7"
        );
    }

    #[test]
    fn clean_resolves_dots_lexically() {
        assert_eq!(clean(Path::new("/a/b/../c/./d")), PathBuf::from("/a/c/d"));
        assert_eq!(clean(Path::new("a/../../b")), PathBuf::from("../b"));
        assert_eq!(clean(Path::new("/..")), PathBuf::from("/"));
        assert_eq!(clean(Path::new("./")), PathBuf::from("."));
    }

    #[test]
    fn required_sites_are_fixed_per_shipped_kind() {
        assert_eq!(
            TaskKind::ButtonPress.required_sites(),
            ["leftEndEffector", "buttonStart", "hole"]
        );
        assert_eq!(
            TaskKind::DrawerClose.required_sites(),
            ["rightEndEffector", "leftEndEffector", "handle", "goal"]
        );
        assert_eq!(
            TaskKind::WindowClose.required_sites(),
            [
                "rightEndEffector",
                "leftEndEffector",
                "handleCloseStart",
                "goal"
            ]
        );
        assert!(TaskKind::Custom.required_sites().is_empty());
    }
}
