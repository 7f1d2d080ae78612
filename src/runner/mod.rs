//! Runs a workflow: the phases of a method, the event stream, the run
//! directory. The runner alone writes artifacts; reporters only consume
//! events.

pub mod artifacts;
pub mod control;
pub mod emitter;
pub mod events;
pub mod lgc_phase;
pub mod llm_phase;
pub mod plan;
pub mod rollout;
pub mod run;
pub mod task_cost;

pub use artifacts::{ArtifactError, RunDir};
pub use control::Control;
pub use emitter::Emitter;
pub use events::{
    CollectSink, EventSink, IterationMetrics, NoSink, ParseResult, Phase, RunEvent, RunEventKind,
    RunOutcome, RunSummary,
};
pub use rollout::{Policy, Rollout, Sampler, State, noise_seed, state_of};
pub use run::{RunFailure, RunOptions, run_workflow};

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
