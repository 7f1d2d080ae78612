//! crto: Cognitive Reasoning Trajectory Optimization under unknown dynamics.
//!
//! The library holds every part of the tool; `main.rs` only parses arguments
//! and maps errors to exit codes. Dependencies point one way, from the
//! leaves up:
//!
//! - `types`: plain data every layer shares (action, feedback, goal axis).
//! - `sim` (MuJoCo, the tasks and their experts), `lgc` (the optimiser) and
//!   `llm` (prompts, parsing, chat backends) are leaves: each knows only
//!   `types`, and each owns its config types and their defaults.
//! - `workflow` composes the leaves' configs into the workflow file.
//! - `runner` runs a workflow and writes the run directory; it alone joins
//!   the leaves (the `oracle` expert as a chat backend, the LLM phase's
//!   samples as the optimiser's prior).
//! - `report`, `ui` and `sweep` read the events and the run directory;
//!   `cli` parses the commands and calls them.
//!
//! All `unsafe` code is in `sim`'s FFI and model files.

#![deny(unsafe_code)]

/// `eprintln!` that never panics: a hung-up terminal (SIGHUP) or a closed
/// pipe must not turn a clean stop into a crash.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

pub mod assets;
pub mod catalog;
pub mod cli;
pub mod error;
pub mod lgc;
pub mod llm;
pub mod log;
pub mod report;
pub mod runner;
pub mod signals;
pub mod sim;
pub mod sweep;
pub mod types;
pub mod ui;
pub mod workflow;
