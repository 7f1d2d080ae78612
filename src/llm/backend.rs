//! Where replies come from: one trait, messages in and a reply out. Three
//! providers live here: `openai`, the HTTP client ([`super::OpenAiClient`]),
//! `replay`, which answers from an earlier run's `llm.jsonl`, and `still`,
//! the control that always answers the zero action. Others (the runner's
//! `oracle` expert, `feedback`) implement the same trait elsewhere.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::LlmError;
use super::exchange::ExchangeRecord;
use super::prompt::Message;

/// What a backend knows about the call beyond the messages.
#[derive(Debug, Clone, Copy)]
pub struct ChatContext<'a> {
    pub step: usize,
    /// 0 for the step's first request, then one per repair.
    pub attempt: u32,
    /// sha256 (hex) of the request's messages as JSON.
    pub digest: &'a str,
}

/// Token accounting of one call, as the server reports it (`None` when it
/// does not).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Usage {
    pub prompt_tokens: Option<u64>,
    /// Prompt tokens served from the server's prefix cache.
    pub cached_tokens: Option<u64>,
    pub completion_tokens: Option<u64>,
}

/// Where a call's time went, as llama.cpp's server reports it (its
/// `timings` object; other servers send none).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ServerTimings {
    /// Prompt tokens evaluated (those not served from the prefix cache).
    pub prompt_n: u64,
    pub prompt_ms: f64,
    /// Tokens generated.
    pub predicted_n: u64,
    pub predicted_ms: f64,
    pub predicted_per_token_ms: f64,
    /// With speculative decoding on: tokens drafted, and those of them
    /// the model accepted (each accepted one saves a sequential step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub draft_n: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub draft_n_accepted: Option<u64>,
}

/// One reply.
#[derive(Debug, Clone, PartialEq)]
pub struct ChatReply {
    pub text: String,
    pub usage: Usage,
    pub timings: Option<ServerTimings>,
}

/// Messages in, reply and tokens out. Transport trouble is an `LlmError`
/// (after the backend's own retries); a reply in the wrong format is not.
pub trait ChatBackend: Send {
    /// The provider's name for records and messages.
    fn name(&self) -> &'static str;
    fn complete(
        &mut self,
        messages: &[Message],
        ctx: &ChatContext<'_>,
    ) -> Result<ChatReply, LlmError>;
}

/// The `replay` provider: the replies of an earlier run's records, in
/// order. Each call must match the next record's step, attempt and request
/// digest; otherwise the run has diverged from the recording.
#[derive(Debug, Clone)]
pub struct ReplayBackend {
    path: PathBuf,
    records: Vec<ExchangeRecord>,
    next: usize,
}

impl ReplayBackend {
    pub fn open(path: &Path) -> Result<ReplayBackend, LlmError> {
        Ok(ReplayBackend::from_records(
            path,
            super::read_records(path)?,
        ))
    }

    /// `path` is only named in errors.
    pub fn from_records(path: &Path, records: Vec<ExchangeRecord>) -> ReplayBackend {
        ReplayBackend {
            path: path.to_owned(),
            records,
            next: 0,
        }
    }

    /// Records not yet replayed.
    pub fn remaining(&self) -> usize {
        self.records.len() - self.next
    }
}

/// The `still` provider, a control and not an LLM: it answers
/// `action = [0, 0, 0, 0]` at every step (hold the hand still, fingers as
/// they are), whatever the messages say. CRTO with it measures what the
/// LQR loop gains from an LLM phase that carries no information.
#[derive(Debug, Clone, Copy, Default)]
pub struct StillBackend {
    /// The format of its replies.
    pub numbers: super::Numbers,
}

impl ChatBackend for StillBackend {
    fn name(&self) -> &'static str {
        "still"
    }
    fn complete(
        &mut self,
        _messages: &[Message],
        _ctx: &ChatContext<'_>,
    ) -> Result<ChatReply, LlmError> {
        Ok(ChatReply {
            text: super::numbers::action_message(&[0.0; 4], self.numbers),
            usage: Usage::default(),
            timings: None,
        })
    }
}

impl ChatBackend for ReplayBackend {
    fn name(&self) -> &'static str {
        "replay"
    }
    fn complete(
        &mut self,
        _messages: &[Message],
        ctx: &ChatContext<'_>,
    ) -> Result<ChatReply, LlmError> {
        let fail = |message: String| LlmError::Replay {
            path: self.path.clone(),
            message,
        };
        let Some(rec) = self.records.get(self.next) else {
            return Err(fail(format!(
                "the transcript ran out: it has {} replies, the run asks for another at step {} attempt {}",
                self.records.len(),
                ctx.step,
                ctx.attempt
            )));
        };
        if rec.step != ctx.step || rec.attempt != ctx.attempt {
            return Err(fail(format!(
                "record {} is step {} attempt {}, the run is at step {} attempt {}",
                self.next + 1,
                rec.step,
                rec.attempt,
                ctx.step,
                ctx.attempt
            )));
        }
        if rec.request_digest != ctx.digest {
            return Err(fail(format!(
                "the run diverged at step {} attempt {}: its request differs from the recorded one \
                 (digest {} vs {}); the prompts, demos, memory or environment changed",
                ctx.step,
                ctx.attempt,
                short(ctx.digest),
                short(&rec.request_digest)
            )));
        }
        self.next += 1;
        Ok(ChatReply {
            text: rec.reply.clone(),
            usage: Usage {
                prompt_tokens: rec.prompt_tokens,
                cached_tokens: rec.cached_tokens,
                completion_tokens: rec.completion_tokens,
            },
            // No server worked on a replayed reply.
            timings: None,
        })
    }
}

fn short(digest: &str) -> &str {
    &digest[..digest.len().min(12)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::{ParseOutcome, parse_reply};

    #[test]
    fn still_answers_the_zero_action_whatever_it_is_told() {
        let ctx = ChatContext {
            step: 3,
            attempt: 0,
            digest: "d",
        };
        for messages in [vec![], vec![Message::user("move +x by 1.0".to_owned())]] {
            let reply = StillBackend::default().complete(&messages, &ctx).unwrap();
            assert_eq!(parse_reply(&reply.text), ParseOutcome::Ok([0.0; 4]));
            assert_eq!(reply.usage, Usage::default());
        }
    }
}
