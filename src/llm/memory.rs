//! D_mem: the transitions (x_t, u_t, x_{t+1}, feedback) of the LLM phase
//! (and later samples), fed to the dynamics fit and persisted as JSONL
//! (`memory.jsonl`, one transition a line, each line written whole and
//! flushed).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::LlmError;
use crate::sim::{Action, Feedback};

/// Where a transition came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// An action the LLM phase applied (possibly the fallback).
    Llm,
    /// A rollout of the optimiser.
    Sample,
}

/// One transition. The full feedback on both sides is kept, so the
/// optimiser can build its own state (joints, hand target, object) and the
/// prompt the LLM's 14-D one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transition {
    pub origin: Origin,
    /// t: the step the action was taken at.
    pub step: usize,
    /// The feedback at x_t.
    pub before: Feedback,
    /// u_t, as applied (clipped; the zero action for a fallback).
    pub action: Action,
    /// The feedback after the step, at x_{t+1}.
    pub after: Feedback,
}

impl Transition {
    /// x_t as the LLM sees it: 7 joint angles then 7 joint velocities.
    pub fn x(&self) -> [f64; 14] {
        self.before.joint_state()
    }
    /// x_{t+1}.
    pub fn x_next(&self) -> [f64; 14] {
        self.after.joint_state()
    }
}

/// D_mem, in the order the transitions happened.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MemoryStore {
    pub transitions: Vec<Transition>,
}

impl MemoryStore {
    pub fn push(&mut self, t: Transition) {
        self.transitions.push(t);
    }

    pub fn len(&self) -> usize {
        self.transitions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.transitions.is_empty()
    }

    /// The transitions of one origin.
    pub fn of(&self, origin: Origin) -> impl Iterator<Item = &Transition> {
        self.transitions.iter().filter(move |t| t.origin == origin)
    }

    /// Writes every transition, one JSON line each.
    pub fn write_jsonl(&self, out: &mut impl Write) -> std::io::Result<()> {
        for t in &self.transitions {
            write_line(out, t)?;
        }
        Ok(())
    }

    /// Reads a `memory.jsonl`; errors name the file and line.
    pub fn read_jsonl(path: &Path) -> Result<MemoryStore, LlmError> {
        Ok(MemoryStore {
            transitions: read_jsonl(path)?,
        })
    }
}

/// Writes one value as a whole JSON line and flushes it (nothing is lost
/// on a kill).
pub fn write_line(out: &mut impl Write, value: &impl Serialize) -> std::io::Result<()> {
    let mut line = serde_json::to_vec(value).map_err(std::io::Error::other)?;
    line.push(b'\n');
    out.write_all(&line)?;
    out.flush()
}

/// Reads a JSONL file of `T`; blank lines are skipped, errors name the line.
pub fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, LlmError> {
    let text = std::fs::read_to_string(path).map_err(|source| LlmError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        out.push(serde_json::from_str(line).map_err(|e| LlmError::Jsonl {
            path: path.to_owned(),
            line: i + 1,
            message: e.to_string(),
        })?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feedback(step: usize, q: f64) -> Feedback {
        Feedback {
            step,
            qpos: [q; 7],
            qvel: [-q; 7],
            reward: -0.1 * q,
            reach_dist: 0.2,
            goal_dist: 0.1,
            success: false,
            tcp: [0.0, 0.6, 0.2],
            object: [0.0, 0.85, 0.1],
            goal: [0.0, 0.9, 0.1],
            hand_target: [0.0, 0.61, 0.2],
        }
    }

    #[test]
    fn jsonl_round_trip_keeps_every_value() {
        let mut m = MemoryStore::default();
        m.push(Transition {
            origin: Origin::Llm,
            step: 0,
            before: feedback(0, 0.1),
            action: [0.1, -0.2, 1.0, -1.0],
            after: feedback(1, 0.123456789012345),
        });
        m.push(Transition {
            origin: Origin::Sample,
            step: 1,
            before: feedback(1, 0.3),
            action: [0.0; 4],
            after: feedback(2, 1.0 / 3.0),
        });
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.jsonl");
        let mut file = std::fs::File::create(&path).unwrap();
        m.write_jsonl(&mut file).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 2);
        let back = MemoryStore::read_jsonl(&path).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.of(Origin::Llm).count(), 1);
        assert_eq!(back.transitions[0].x_next()[0], 0.123456789012345);
        assert_eq!(back.transitions[0].x()[7], -0.1);
    }

    #[test]
    fn a_torn_line_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.jsonl");
        std::fs::write(&path, "{\"origin\":\"llm\"").unwrap();
        let err = MemoryStore::read_jsonl(&path).unwrap_err().to_string();
        assert!(
            err.starts_with(&format!("cannot read {} line 1: ", path.display())),
            "{err}"
        );
    }
}
