//! Runs a workflow: the phases of a method, the event stream, the run
//! directory. The runner alone writes artifacts; reporters only consume
//! events and read finished files through [`artifacts`].
//!
//! Inside, dependencies point one way: `run` plans the method and calls the
//! phases (`llm_phase`, then `lgc_phase`); CRTO's glue between them is in
//! `crto`; what both record is in `record`; the optimiser is behind the
//! `optimizer` seam.

pub mod agent;
pub mod artifacts;
pub mod checkpoint;
pub mod control;
pub mod crto;
pub mod demos;
pub mod emitter;
mod error;
pub mod events;
mod failpoint;
pub mod lgc_phase;
pub mod line_file;
pub mod llm_phase;
mod lock;
pub mod metrics;
pub mod optimizer;
pub mod plan;
pub mod provenance;
pub mod record;
pub mod replay;
pub mod rollout;
pub mod run;
pub mod run_files;
pub mod task_cost;

pub use artifacts::{ArtifactError, RunDir};
pub use control::Control;
pub use emitter::Emitter;
pub use error::{RunError, RunFailure};
pub use events::{
    CollectSink, EventSink, IterationMetrics, NoSink, ParseResult, Phase, RunEvent, RunEventKind,
    RunOutcome, RunSummary,
};
pub use optimizer::{TrajectoryOptimizer, Update};
pub use rollout::{Policy, Rollout, Sampler, State, noise_seed, state_of};
pub use run::{RunOptions, run_workflow};
pub use run_files::RunFiles;
