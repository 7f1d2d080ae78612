//! The one error type of `lgc`: what went wrong, with the step and sizes known.

use thiserror::Error;

/// Errors raised by the LGC core.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LgcError {
    /// A trajectory, controller or model does not have the expected shape.
    #[error("shape mismatch in {what}: expected {expected}, got {got}")]
    Shape {
        what: &'static str,
        expected: String,
        got: String,
    },
    /// Too few samples for the regression (GPS requires N >= 2).
    #[error("need at least {needed} samples, got {got}")]
    TooFewSamples { needed: usize, got: usize },
    /// A matrix that must be positive definite is not.
    #[error("{what} at step {step} is not positive definite")]
    NotPositiveDefinite { what: &'static str, step: usize },
    /// The backward pass kept failing until eta reached its upper limit.
    #[error("Q_uu stays non-positive-definite up to eta {eta:e} (limit {limit:e})")]
    EtaLimit { eta: f64, limit: f64 },
    /// The fitted dynamics contain NaN or infinite values.
    #[error("fitted dynamics at step {step} are not finite")]
    NonFiniteDynamics { step: usize },
    /// `iterate` cannot run before dynamics exist (e.g. prior requested without data).
    #[error("{0}")]
    State(String),
}
