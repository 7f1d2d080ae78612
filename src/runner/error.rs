//! What stops a run, and how a run that stopped reports it.

use super::artifacts::ArtifactError;
use super::events::RunSummary;

/// What stops a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error("the optimiser failed: {0}")]
    Lgc(#[from] crate::lgc::LgcError),
    #[error(transparent)]
    Artifact(#[from] ArtifactError),
    #[error("the LLM phase failed: {0}")]
    Llm(#[from] crate::llm::LlmError),
}

/// Why a run did not produce a summary of a finished run.
#[derive(Debug, thiserror::Error)]
pub enum RunFailure {
    /// Before the run directory existed.
    #[error(transparent)]
    Setup(#[from] RunError),
    /// During the run; the summary on disk says `failed`.
    #[error("{error}")]
    Failed {
        error: RunError,
        summary: Box<RunSummary>,
    },
}
