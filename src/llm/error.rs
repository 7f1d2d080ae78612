//! The one error type of the LLM module. Its texts never hold the API key:
//! the client redacts it from anything a server sends back.

use std::path::PathBuf;

/// What can go wrong in the LLM phase. A non-compliant reply is not an
/// error: it is a [`crate::llm::ParseIssue`], repaired or replaced by the
/// fallback action.
#[derive(Debug, thiserror::Error)]
pub enum LlmError {
    #[error("cannot read prompt file {}: {source}", path.display())]
    PromptRead {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("prompts.{key} is not set; the LLM phase needs all five sections and the demos")]
    PromptMissing { key: &'static str },
    #[error("template {file}{}: {message}", line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Template {
        file: String,
        line: Option<usize>,
        message: String,
    },
    #[error("demonstrations {} line {line}: {message}", path.display())]
    Demos {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("demonstration generation for {task}: {message}")]
    DemoGeneration { task: String, message: String },
    #[error("the LLM endpoint {endpoint} failed after {attempts} attempt(s): {last}; {hint}")]
    GaveUp {
        endpoint: String,
        attempts: u32,
        last: String,
        hint: String,
    },
    /// A stop (Ctrl-C, SIGTERM, SIGHUP) cancelled the request in flight.
    #[error("the request to the LLM endpoint {endpoint} was cancelled by a stop")]
    Cancelled { endpoint: String },
    #[error("the LLM endpoint {endpoint} answered HTTP {status}: {body}; {hint}")]
    Status {
        endpoint: String,
        status: u16,
        body: String,
        hint: String,
    },
    #[error("the LLM endpoint {endpoint} sent an unusable reply: {reason}")]
    BadResponse { endpoint: String, reason: String },
    #[error("cannot start the HTTP client: {0}")]
    ClientSetup(String),
    #[error("llm.provider = \"oracle\" needs a shipped task's expert; task {task} has none")]
    NoExpert { task: String },
    #[error("llm.provider = \"replay\" needs llm.replay, the llm.jsonl of an earlier run")]
    ReplayMissing,
    #[error("replay {}: {message}", path.display())]
    Replay { path: PathBuf, message: String },
    #[error("cannot read {} line {line}: {message}", path.display())]
    Jsonl {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("i/o on {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}
