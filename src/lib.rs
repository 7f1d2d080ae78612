//! crto: Cognitive Reasoning Trajectory Optimization under unknown dynamics.
//!
//! The library holds every part of the tool; `main.rs` only parses arguments
//! and maps errors to exit codes. Dependencies point one way:
//! `sim`, `lgc` know nothing of each other; the CLI composes them.

pub mod cli;
pub mod error;
pub mod lgc;
pub mod llm;
pub mod report;
pub mod runner;
pub mod sim;
pub mod sweep;
pub mod ui;
pub mod workflow;
