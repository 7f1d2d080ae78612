//! The LLM phase's building blocks (the paper's LCCT, section IV.B):
//! prompts and messages, the reply parser, the exchange with its repair
//! loop and the chat backends (`openai`, `scripted`, `replay`). The memory
//! D_mem is the runner's: every transition goes to the run's `memory.jsonl`
//! and the optimiser's prior; `llm.memory` sets how much of the exchange
//! the prompt carries (`Conversation`).
//!
//! Knows `sim`'s plain data (`Feedback`, `Action`, `TaskKind`) and the
//! `[llm]`/`[prompts]` config types; knows nothing of the optimiser, the
//! runner or the UI. Transport is async (reqwest + tokio) behind a blocking
//! facade, so the synchronous runner calls it directly.

mod backend;
mod client;
pub mod demos;
mod error;
mod exchange;
pub mod feedback;
pub mod parse;
pub mod prompt;
mod setup;

pub use backend::{ChatBackend, ChatContext, ChatReply, ReplayBackend, ScriptedBackend, Usage};
pub use client::{ACTION_GRAMMAR, ClientConfig, OpenAiClient, Secret, action_json_schema};
pub use error::LlmError;
pub use exchange::{
    ExchangeRecord, LlmSession, ParseResult, StepOutcome, corrective_message, read_records,
};
pub use feedback::{FeedbackBackend, feedback_action};
pub use parse::{ParseIssue, ParseOutcome, parse_reply};
pub use prompt::{Conversation, Message, PromptSections, Role, TaskFacts, render_system};
pub use setup::{backend, session, shipped_prompts};
