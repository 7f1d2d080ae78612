//! D_dem: a few demonstration steps per task (the paper: 20-30 steps, not
//! optimal), shown to the LLM as user/assistant turns, and their JSONL
//! file format. The shipped files `prompts/<task>/demos.jsonl` are made by
//! the runner (`runner::demos`, the scripted expert plus noise on the
//! shipped scene).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::LlmError;
use super::config::Numbers;
use super::numbers::state_message;
use crate::types::{Action, Clearance};

/// One demonstration step: what the LLM would have been sent (the state
/// before the action and its feedback) and the action taken. Values are
/// rounded to 6 decimals, so the files are stable text.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoStep {
    pub step: usize,
    /// x_t: 7 joint angles then 7 joint velocities.
    pub state: [f64; 14],
    pub reward: f64,
    pub goal_dist: f64,
    pub reach_dist: f64,
    pub success: bool,
    /// The arm's contact with the obstacles, for a task that has them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clearance: Option<Clearance>,
    /// u_t, in [-1, 1].
    pub action: Action,
}

impl DemoStep {
    /// The user turn of this step, in the format of every step.
    pub fn user_message(&self, numbers: Numbers) -> String {
        state_message(
            &self.state,
            self.reward,
            self.goal_dist,
            self.reach_dist,
            self.success,
            self.clearance.as_ref(),
            numbers,
        )
    }
}

/// The JSONL text of `steps`, one step a line.
pub fn to_jsonl(steps: &[DemoStep]) -> String {
    let mut out = String::new();
    for s in steps {
        out.push_str(&serde_json::to_string(s).expect("a DemoStep of finite numbers serialises"));
        out.push('\n');
    }
    out
}

/// Reads a demos file; errors name the file and line.
pub fn load(path: &Path) -> Result<Vec<DemoStep>, LlmError> {
    let text = std::fs::read_to_string(path).map_err(|source| LlmError::PromptRead {
        path: path.to_owned(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let step = serde_json::from_str(line).map_err(|e| LlmError::Demos {
            path: path.to_owned(),
            line: i + 1,
            message: e.to_string(),
        })?;
        out.push(step);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_line_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("demos.jsonl");
        std::fs::write(&path, "\n{\"step\": 0}\n").unwrap();
        let err = load(&path).unwrap_err().to_string();
        assert!(err.contains("demos.jsonl line 2: missing field"), "{err}");
    }
}
