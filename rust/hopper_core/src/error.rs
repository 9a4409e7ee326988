//! Errors of the core. Each names what was wrong so that the bindings can pass it on verbatim.

use std::fmt;

/// What went wrong, with enough context for the user to fix it.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A model parameter is non-finite or outside its physical range.
    InvalidParameter { name: &'static str, value: f64, reason: &'static str },
    /// A simulation setting (step size, penetration bound, ...) is invalid.
    InvalidConfig { name: &'static str, reason: String },
    /// An input value (torque, state component) is NaN or infinite.
    NonFinite { what: &'static str, index: usize, component: Option<usize> },
    /// An array has the wrong length.
    Shape { what: &'static str, expected: usize, got: usize },
    /// A system index is out of range.
    Index { index: usize, len: usize },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidParameter { name, value, reason } => {
                write!(f, "invalid parameter `{name}` = {value}: {reason}")
            }
            Error::InvalidConfig { name, reason } => write!(f, "invalid `{name}`: {reason}"),
            Error::NonFinite { what, index, component: Some(c) } => {
                write!(f, "{what} of system {index} is not finite (component {c})")
            }
            Error::NonFinite { what, index, component: None } => {
                write!(f, "{what} of system {index} is not finite")
            }
            Error::Shape { what, expected, got } => {
                write!(f, "{what}: expected {expected} values, got {got}")
            }
            Error::Index { index, len } => {
                write!(f, "system index {index} out of range for a batch of {len}")
            }
        }
    }
}

impl std::error::Error for Error {}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, Error>;
