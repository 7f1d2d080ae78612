//! The top-level error: maps every module's error to an exit code and renders
//! it as one paragraph (what went wrong, where, what to do).
//!
//! Exit codes: 2 for usage and configuration errors (bad flags, workflow or
//! scene problems the user fixes by editing a file), 1 for a run that failed.

use std::path::PathBuf;

use crate::runner::{ArtifactError, RunError, RunFailure};
use crate::sim::SimError;
use crate::workflow::WorkflowError;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A bad command line.
    #[error("{0}")]
    Usage(String),
    /// clap's own message: a usage error, or the help and version texts.
    #[error("{0}")]
    Clap(#[from] clap::Error),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Workflow(#[from] WorkflowError),
    #[error(transparent)]
    Run(#[from] RunFailure),
    /// The user (Ctrl-C, `q`) or a signal stopped the run; its directory
    /// holds what was done.
    #[error(
        "interrupted{}: the run directory keeps every completed iteration; continue it with crto run --resume RUN_DIR",
        signal.map(|s| format!(" by {}", crate::signals::signal_name(s))).unwrap_or_default()
    )]
    Interrupted { signal: Option<i32> },
    /// The user stopped a sweep; completed runs are kept, stopped ones resume.
    #[error(
        "interrupted{}: completed runs are kept and stopped ones resume; run the same crto sweep command again to continue",
        signal.map(|s| format!(" by {}", crate::signals::signal_name(s))).unwrap_or_default()
    )]
    SweepInterrupted { signal: Option<i32> },
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    /// A run that started but could not finish.
    #[error("{0}")]
    Failed(String),
}

impl Error {
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Usage(_) => 2,
            Error::Clap(e) => match e.kind() {
                clap::error::ErrorKind::DisplayHelp
                | clap::error::ErrorKind::DisplayVersion
                | clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => 0,
                _ => 2,
            },
            Error::Workflow(e) => e.exit_code(),
            Error::Interrupted { signal: Some(s) }
            | Error::SweepInterrupted { signal: Some(s) } => 128 + s,
            Error::Interrupted { signal: None } | Error::SweepInterrupted { signal: None } => 130,
            Error::Run(RunFailure::Setup(RunError::Sim(e))) => sim_exit_code(e),
            // Before the run: prompts, demos, the replay transcript.
            Error::Run(RunFailure::Setup(RunError::Llm(_))) => 2,
            Error::Run(RunFailure::Setup(RunError::Artifact(
                ArtifactError::NotARun { .. }
                | ArtifactError::NothingToResume { .. }
                | ArtifactError::Checkpoint { .. }
                | ArtifactError::Locked { .. },
            ))) => 2,
            Error::Run(_) => 1,
            Error::Sim(e) => sim_exit_code(e),
            Error::Io { .. } | Error::Failed(_) => 1,
        }
    }

    /// The message with a hint of what to do, as printed by `crto`.
    pub fn render(&self) -> String {
        let hint = match self {
            Error::Sim(SimError::SceneNotFound { .. }) => Some(
                "check the path (relative paths in a workflow are resolved against the file that sets them)",
            ),
            Error::Sim(SimError::SceneCompile { .. }) => {
                Some("fix the MJCF at the line MuJoCo names")
            }
            Error::Sim(SimError::MissingName { .. }) => {
                Some("add the missing element to the scene or name one it has")
            }
            Error::Sim(SimError::Unstable { .. }) => {
                Some("smaller actions or a smaller timestep usually help")
            }
            _ => None,
        };
        if let Error::Clap(e) = self {
            return e.render().to_string().trim_end().to_owned();
        }
        match hint {
            Some(hint) => format!("error: {self}; {hint}"),
            None => format!("error: {self}"),
        }
    }
}

fn sim_exit_code(e: &SimError) -> i32 {
    match e {
        SimError::SceneNotFound { .. }
        | SimError::SceneCompile { .. }
        | SimError::MissingName { .. }
        | SimError::NotMocap { .. }
        | SimError::NoActuatorOnJoint { .. }
        | SimError::NoWeld { .. }
        | SimError::HandNotAtStart { .. }
        | SimError::NoTcpSites { .. }
        | SimError::ArmJoints { .. } => 2,
        SimError::NonFiniteAction { .. }
        | SimError::EpisodeOver { .. }
        | SimError::NotReset
        | SimError::Unstable { .. } => 1,
    }
}
