//! Consumers of the run's events that are not the terminal UI.

pub mod headless;

pub use headless::Headless;
