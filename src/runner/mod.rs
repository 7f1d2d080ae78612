//! Runs a workflow: the phases of a method, the event stream, the run
//! directory. The runner alone writes artifacts; reporters only consume
//! events.

pub mod artifacts;
pub mod events;
pub mod rollout;

pub use artifacts::{ArtifactError, RunDir};
pub use events::{
    CollectSink, EventSink, IterationMetrics, NoSink, Phase, RunEvent, RunEventKind, RunOutcome,
    RunSummary,
};
pub use rollout::{Policy, Rollout, Sampler, State, noise_seed, state_of};
