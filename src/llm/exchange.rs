//! One step of the LLM phase with the paper's exception handling: send,
//! parse; a non-compliant reply gets a corrective user turn (what was
//! wrong and the exact format) up to `repairs` times, then the fallback
//! (the zero action). Every attempt becomes an [`ExchangeRecord`], a line
//! of `llm.jsonl` and the data of the UI's `LlmReplied` event.

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::LlmError;
use super::backend::{ChatBackend, ChatContext, ServerTimings};
use super::numbers::feedback_message;
use super::parse::{ParseIssue, ParseOutcome, parse_reply};
use super::prompt::{Conversation, Message};
use crate::types::{Action, Feedback};

/// The action applied when every attempt of a step was non-compliant.
pub const FALLBACK_ACTION: Action = [0.0; 4];

/// What became of one attempt.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "result")]
pub enum ParseResult {
    /// First attempt, compliant.
    Ok,
    /// First attempt, compliant once `count` values were clipped to [-1, 1].
    Clipped { count: usize },
    /// A compliant reply after one or more corrective turns (`clipped`
    /// values clipped).
    Repaired { clipped: usize },
    /// Non-compliant, a corrective turn follows.
    Rejected { issue: ParseIssue },
    /// Non-compliant and no repairs left: the zero action is applied.
    Fallback { issue: ParseIssue },
}

/// One attempt, as written to `llm.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExchangeRecord {
    pub step: usize,
    /// 0, then 1..=repairs.
    pub attempt: u32,
    /// The provider that answered (`openai`, `oracle`, `feedback`, `replay`).
    pub provider: String,
    /// sha256 (hex) of the request's messages as JSON.
    pub request_digest: String,
    /// Messages in the request (system and demos included).
    pub messages: usize,
    /// The request's last user message: the step's state turn on attempt
    /// 0, the corrective turn on a repair.
    pub sent: String,
    pub reply: String,
    pub parse: ParseResult,
    /// The action the reply yields (clipped), the fallback on `Fallback`,
    /// none on `Rejected`.
    pub action: Option<Action>,
    pub latency_s: f64,
    pub prompt_tokens: Option<u64>,
    pub cached_tokens: Option<u64>,
    pub completion_tokens: Option<u64>,
    /// Where the server spent the call (llama.cpp's `timings`), when it says.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timings: Option<ServerTimings>,
}

/// A step's result: the action to apply and every attempt.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    pub action: Action,
    /// The last attempt's result (never `Rejected`).
    pub result: ParseResult,
    pub records: Vec<ExchangeRecord>,
}

/// sha256 (hex) of the messages serialised as JSON.
pub fn request_digest(messages: &[Message]) -> String {
    let json = serde_json::to_vec(messages).expect("messages of strings serialise");
    let hash = Sha256::digest(&json);
    hash.iter().map(|b| format!("{b:02x}")).collect()
}

/// The corrective user turn for a non-compliant reply.
pub fn corrective_message(issue: &ParseIssue) -> String {
    format!(
        "Your reply was not in the required format: {issue}. Reply with the action only, \
         exactly in this format and nothing else: action = [0.22, 0.33, 0.56, 0.01]"
    )
}

/// The LLM phase's conversation and its backend.
pub struct LlmSession {
    pub conversation: Conversation,
    backend: Box<dyn ChatBackend>,
    repairs: u32,
}

impl LlmSession {
    pub fn new(
        conversation: Conversation,
        backend: Box<dyn ChatBackend>,
        repairs: u32,
    ) -> LlmSession {
        LlmSession {
            conversation,
            backend,
            repairs,
        }
    }

    pub fn backend_name(&self) -> &'static str {
        self.backend.name()
    }

    /// Asks for the action at `step`, given that step's feedback (the
    /// state before the action). Only transport failures are errors (the
    /// openai client has retried by then); they leave the step's unanswered
    /// turns in the conversation, so the phase should end there.
    pub fn step(&mut self, step: usize, feedback: &Feedback) -> Result<StepOutcome, LlmError> {
        let mut sent = feedback_message(feedback, self.conversation.numbers());
        self.conversation.begin_step(sent.clone());
        let mut records = Vec::new();
        for attempt in 0..=self.repairs {
            let messages = self.conversation.request();
            let digest = request_digest(&messages);
            let ctx = ChatContext {
                step,
                attempt,
                digest: &digest,
            };
            let started = Instant::now();
            let reply = self.backend.complete(&messages, &ctx)?;
            let latency_s = started.elapsed().as_secs_f64();
            self.conversation
                .push(Message::assistant(reply.text.clone()));
            let (parse, action) = match parse_reply(&reply.text) {
                ParseOutcome::Ok(a) if attempt == 0 => (ParseResult::Ok, Some(a)),
                ParseOutcome::Clipped(a, count) if attempt == 0 => {
                    (ParseResult::Clipped { count }, Some(a))
                }
                ParseOutcome::Ok(a) => (ParseResult::Repaired { clipped: 0 }, Some(a)),
                ParseOutcome::Clipped(a, clipped) => (ParseResult::Repaired { clipped }, Some(a)),
                ParseOutcome::Issue(issue) if attempt < self.repairs => {
                    (ParseResult::Rejected { issue }, None)
                }
                ParseOutcome::Issue(issue) => {
                    (ParseResult::Fallback { issue }, Some(FALLBACK_ACTION))
                }
            };
            records.push(ExchangeRecord {
                step,
                attempt,
                provider: self.backend.name().into(),
                request_digest: digest,
                messages: messages.len(),
                sent: sent.clone(),
                reply: reply.text,
                parse: parse.clone(),
                action,
                latency_s,
                prompt_tokens: reply.usage.prompt_tokens,
                cached_tokens: reply.usage.cached_tokens,
                completion_tokens: reply.usage.completion_tokens,
                timings: reply.timings,
            });
            match (&parse, action) {
                (ParseResult::Rejected { issue }, _) => {
                    sent = corrective_message(issue);
                    self.conversation.push(Message::user(sent.clone()));
                }
                (_, Some(action)) => {
                    return Ok(StepOutcome {
                        action,
                        result: parse,
                        records,
                    });
                }
                (_, None) => unreachable!("only Rejected carries no action"),
            }
        }
        unreachable!("the last attempt is accepted or falls back")
    }
}

/// Reads an `llm.jsonl`; blank lines are skipped, errors name the line.
pub fn read_records(path: &Path) -> Result<Vec<ExchangeRecord>, LlmError> {
    let text = std::fs::read_to_string(path).map_err(|source| LlmError::Io {
        path: path.to_owned(),
        source,
    })?;
    text.lines()
        .enumerate()
        .filter(|(_, line)| !line.trim().is_empty())
        .map(|(i, line)| {
            serde_json::from_str(line).map_err(|e| LlmError::Jsonl {
                path: path.to_owned(),
                line: i + 1,
                message: e.to_string(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::backend::{ChatReply, ReplayBackend, Usage};
    use crate::llm::{Memory, Numbers};
    use std::sync::{Arc, Mutex};

    /// Answers from a list and keeps every request it was sent.
    struct Canned {
        replies: Vec<&'static str>,
        seen: Arc<Mutex<Vec<Vec<Message>>>>,
    }

    impl ChatBackend for Canned {
        fn name(&self) -> &'static str {
            "canned"
        }
        fn complete(
            &mut self,
            messages: &[Message],
            _ctx: &ChatContext<'_>,
        ) -> Result<ChatReply, LlmError> {
            self.seen.lock().unwrap().push(messages.to_vec());
            let text = self.replies.remove(0).to_owned();
            Ok(ChatReply {
                text,
                usage: Usage {
                    prompt_tokens: Some(10),
                    cached_tokens: Some(4),
                    completion_tokens: Some(3),
                },
                timings: None,
            })
        }
    }

    fn feedback(step: usize) -> Feedback {
        Feedback {
            step,
            qpos: [0.1 * step as f64; 7],
            qvel: [0.0; 7],
            reward: -0.1,
            reach_dist: 0.2,
            goal_dist: 0.1,
            success: false,
            tcp: [0.0, 0.6, 0.2],
            object: [0.0, 0.85, 0.1],
            goal: [0.0, 0.9, 0.1],
            hand_target: [0.0, 0.6, 0.2],
            clearance: None,
        }
    }

    fn session(backend: Box<dyn ChatBackend>, repairs: u32) -> LlmSession {
        LlmSession::new(
            Conversation::new("system".into(), &[], Memory::All, Numbers::Paper),
            backend,
            repairs,
        )
    }

    #[test]
    fn ok_clipped_repaired_and_fallback() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let replies = vec![
            "action = [0.1, 0.2, 0.3, -1.0]",  // step 0: ok
            "action = [2.0, 0.2, -3, -1.0]",   // step 1: clipped twice
            "I think we should move forward.", // step 2: no action...
            "action = [0.1, 0.2]",             // ...wrong arity...
            "action = [0.5, 0.5, 0.5, 0.5]",   // ...repaired
            "action = [NaN, 0, 0, 0]",         // step 3: three failures, fallback
            "action = [0,1, 0,2, 0,3, 0,4]",
            "sure!",
        ];
        let mut s = session(
            Box::new(Canned {
                replies,
                seen: seen.clone(),
            }),
            2,
        );
        let o = s.step(0, &feedback(0)).unwrap();
        assert_eq!(
            (o.action, &o.result, o.records.len()),
            ([0.1, 0.2, 0.3, -1.0], &ParseResult::Ok, 1)
        );
        let o = s.step(1, &feedback(1)).unwrap();
        assert_eq!(
            (o.action, &o.result),
            ([1.0, 0.2, -1.0, -1.0], &ParseResult::Clipped { count: 2 })
        );
        let o = s.step(2, &feedback(2)).unwrap();
        assert_eq!(o.action, [0.5; 4]);
        let results: Vec<_> = o.records.iter().map(|r| r.parse.clone()).collect();
        assert_eq!(
            results,
            [
                ParseResult::Rejected {
                    issue: ParseIssue::NoAction
                },
                ParseResult::Rejected {
                    issue: ParseIssue::WrongArity(2)
                },
                ParseResult::Repaired { clipped: 0 },
            ]
        );
        assert_eq!(
            o.records[0].sent,
            feedback_message(&feedback(2), Numbers::Paper)
        );
        assert_eq!(o.records[1].sent, corrective_message(&ParseIssue::NoAction));
        assert!(
            o.records[1]
                .sent
                .contains("action = [0.22, 0.33, 0.56, 0.01]")
        );
        assert_eq!(
            o.records.iter().map(|r| r.attempt).collect::<Vec<_>>(),
            [0, 1, 2]
        );
        assert_eq!(o.records[0].action, None);
        let o = s.step(3, &feedback(3)).unwrap();
        assert_eq!(o.action, FALLBACK_ACTION);
        assert_eq!(
            o.result,
            ParseResult::Fallback {
                issue: ParseIssue::NoAction
            }
        );
        assert_eq!(
            o.records[0].parse,
            ParseResult::Rejected {
                issue: ParseIssue::NotFinite(0)
            }
        );
        assert_eq!(
            o.records[1].parse,
            ParseResult::Rejected {
                issue: ParseIssue::DecimalComma
            }
        );
        assert_eq!(o.records[2].action, Some(FALLBACK_ACTION));
        let r = &o.records[2];
        assert_eq!(
            (
                r.prompt_tokens,
                r.cached_tokens,
                r.completion_tokens,
                r.provider.as_str()
            ),
            (Some(10), Some(4), Some(3), "canned")
        );

        // Append-only: each request extends the one before (8 requests).
        let seen = seen.lock().unwrap();
        assert_eq!(seen.len(), 8);
        for pair in seen.windows(2) {
            assert!(pair[1].len() > pair[0].len() && pair[1][..pair[0].len()] == pair[0][..]);
        }
        // The digest is of the messages sent.
        assert_eq!(o.records[0].request_digest, request_digest(&seen[5]));
        assert_eq!(o.records[0].request_digest.len(), 64);
        assert_eq!(o.records[0].messages, seen[5].len());
    }

    #[test]
    fn zero_repairs_falls_back_at_once() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let mut s = session(
            Box::new(Canned {
                replies: vec!["no"],
                seen,
            }),
            0,
        );
        let o = s.step(0, &feedback(0)).unwrap();
        assert_eq!(
            o.result,
            ParseResult::Fallback {
                issue: ParseIssue::NoAction
            }
        );
        assert_eq!(o.records.len(), 1);
    }

    #[test]
    fn replay_reproduces_a_recorded_exchange_exactly() {
        let replies = vec![
            "action = [0.1, 0.2, 0.3, 0.4]",
            "hmm",
            "action = [1.5, 0, 0, 0]",
            "action = [0, 0, 0, 0]",
        ];
        let mut s = session(
            Box::new(Canned {
                replies,
                seen: Arc::new(Mutex::new(Vec::new())),
            }),
            1,
        );
        let mut recorded = Vec::new();
        let mut actions = Vec::new();
        for t in 0..3 {
            let o = s.step(t, &feedback(t)).unwrap();
            actions.push(o.action);
            recorded.extend(o.records);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("llm.jsonl");
        let lines: Vec<String> = recorded
            .iter()
            .map(|r| serde_json::to_string(r).unwrap())
            .collect();
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        let mut replay = session(Box::new(ReplayBackend::open(&path).unwrap()), 1);
        let mut again = Vec::new();
        for (t, action) in actions.iter().enumerate() {
            let o = replay.step(t, &feedback(t)).unwrap();
            assert_eq!(&o.action, action);
            again.extend(o.records);
        }
        assert_eq!(again.len(), recorded.len());
        for (a, b) in again.iter().zip(&recorded) {
            let strip = |r: &ExchangeRecord| ExchangeRecord {
                latency_s: 0.0,
                provider: String::new(),
                ..r.clone()
            };
            assert_eq!(strip(a), strip(b));
        }
        assert_eq!(
            replay.conversation.transcript(),
            s.conversation.transcript()
        );
        // One more step: the transcript has run out.
        let err = replay.step(3, &feedback(3)).unwrap_err().to_string();
        assert_eq!(
            err,
            format!(
                "replay {}: the transcript ran out: it has 4 replies, the run asks for another at step 3 attempt 0",
                path.display()
            )
        );
    }

    #[test]
    fn replay_detects_divergence() {
        let replies = vec!["action = [0.1, 0.2, 0.3, 0.4]"];
        let mut s = session(
            Box::new(Canned {
                replies,
                seen: Arc::new(Mutex::new(Vec::new())),
            }),
            1,
        );
        let recorded = s.step(0, &feedback(0)).unwrap().records;
        let mut replay = session(
            Box::new(ReplayBackend::from_records(
                Path::new("llm.jsonl"),
                recorded,
            )),
            1,
        );
        let err = replay.step(0, &feedback(5)).unwrap_err().to_string();
        assert!(
            err.starts_with(
                "replay llm.jsonl: the run diverged at step 0 attempt 0: its request differs"
            ),
            "{err}"
        );
    }
}
