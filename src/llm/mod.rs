//! The LLM phase's building blocks (the paper's LCCT, section IV.B):
//! prompts and messages, the reply parser, the exchange with its repair
//! loop, the chat-backend trait and its `openai` and `replay` providers,
//! and `[llm]`/`[prompts]`'s config types. The memory D_mem is the
//! runner's: every transition goes to the run's `memory.jsonl` and the
//! optimiser's prior; `llm.memory` sets how much of the exchange the prompt
//! carries (`Conversation`).
//!
//! A leaf: it knows only the plain data of [`crate::types`] (`Feedback`,
//! `Action`, `GoalAxis`); nothing of the simulator, the workflow file, the
//! optimiser, the runner or the UI. The runner chooses the backend (its
//! `oracle` expert included) and hands it in with the task's facts.
//! Transport is async (reqwest + tokio) behind a blocking facade, so the
//! synchronous runner calls it directly.

mod backend;
mod client;
mod completion;
mod config;
pub mod demos;
mod error;
mod exchange;
pub mod feedback;
pub mod numbers;
pub mod parse;
pub mod prompt;
mod setup;

pub use backend::{
    ChatBackend, ChatContext, ChatReply, ReplayBackend, ServerTimings, StillBackend, Usage,
};
pub use client::{
    Cancel, ClientConfig, MAX_RETRY_WAIT, OpenAiClient, Secret, action_json_schema, check_base_url,
};
pub use config::{Constrain, LlmConfig, Memory, Numbers, PromptsConfig, Provider};
pub use error::LlmError;
pub use exchange::{
    ExchangeRecord, LlmSession, ParseResult, StepOutcome, corrective_message, read_records,
};
pub use feedback::{FeedbackBackend, feedback_action};
pub use parse::{ParseIssue, ParseOutcome, parse_reply};
pub use prompt::{Conversation, Message, PromptSections, Role, TaskFacts, render_system};
pub use setup::{session, shipped_prompts};
