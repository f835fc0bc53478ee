//! Typed errors of the core. Every variant names what is wrong; the Python binding maps each
//! variant onto one exception class, so no message is ever parsed.

use thiserror::Error;

/// The one error type of `dynavar-core`.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// An argument has a value outside its domain (`name` is the argument's name).
    #[error("{name}={value} {reason}")]
    InvalidArgument {
        name: &'static str,
        value: String,
        reason: String,
    },
    /// The data hold an infinite value (NaN is allowed: it marks a missing sample).
    #[error("data[{index}]={value} is not finite (NaN marks a missing sample; inf is not allowed)")]
    NonFinite { index: usize, value: f64 },
    /// The data are too short for what was asked.
    #[error("{what}: {have} samples given, at least {need} needed")]
    TooShort {
        what: String,
        have: usize,
        need: usize,
    },
    /// No finite sample at all.
    #[error("data holds no finite sample ({len} values, all NaN)")]
    NoFiniteData { len: usize },
    /// The caller asked to stop (progress callback returned false, Ctrl-C).
    #[error("cancelled")]
    Cancelled,
}

impl CoreError {
    pub(crate) fn invalid(name: &'static str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        CoreError::InvalidArgument {
            name,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, CoreError>;
