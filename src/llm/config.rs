//! `[llm]` and `[prompts]`: the LLM endpoint, the LLM phase and the prompt
//! files, each type with its defaults. The workflow file composes them;
//! this module owns them.

use std::fmt;
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::types::choice;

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

choice! {
    /// Where the LLM's answers come from.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "lowercase")]
    pub enum Provider {
        /// Any OpenAI-compatible `/chat/completions` endpoint.
        #[default]
        Openai,
        /// An oracle, not an LLM: the task's scripted expert, which steers
        /// with privileged simulator positions (TCP, object, goal) that no
        /// LLM is told; no network. A bound for what a perfect reasoner
        /// could give CRTO, never evidence about LLMs.
        Oracle,
        /// The old name of `oracle`; accepted with a warning.
        Scripted,
        /// Answers from a previous run's `llm.jsonl` (`llm.replay`).
        Replay,
        /// A non-privileged stand-in for a reasoning LLM: it reads only the
        /// messages (`llm::FeedbackBackend`); no network.
        Feedback,
        /// A control, not an LLM: the zero action at every step
        /// (`llm::StillBackend`); no network.
        Still,
    }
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

impl Memory {
    /// What `llm.memory` accepts, in the words of error messages.
    pub const EXPECTED: &'static str = "\"all\" or \"last:N\" with N >= 1";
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
            serde::de::Error::invalid_value(serde::de::Unexpected::Str(&s), &Memory::EXPECTED)
        })
    }
}

choice! {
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
}

choice! {
    /// How the numbers of the state turns and the actions are written
    /// (`llm::numbers`). Both carry the same information at the resolution
    /// it matters at; `compact` takes about 20 % fewer tokens a step.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "lowercase")]
    pub enum Numbers {
        /// The paper's look (eqs. 5-6): every number at 3 decimals, `, `
        /// between the items of a list.
        #[default]
        Paper,
        /// Lists without spaces, joint velocities at 2 decimals (0.01
        /// rad/s), successRate as 0 or 1, actions at 2 decimals (0.01 of a
        /// unit, 0.1 mm of the hand's target); angles, distances and the
        /// reward keep 3.
        Compact,
    }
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
    pub numbers: Numbers,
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
            numbers: Numbers::Paper,
            replay: None,
        }
    }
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
}
