//! Typed errors: what went wrong and where.
//!
//! Following embedded-hal, an [`Error`] has a [`kind()`](Error::kind) returning a
//! `#[non_exhaustive]` [`ErrorKind`] for programs, and a message for people that names the
//! offending file, line, field or parameter.

use alloc::string::String;
use core::fmt;

/// What kind of failure an [`Error`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A file or byte buffer is not in the format it claims (bad header, bad number, truncated).
    Format,
    /// A file format feature that is valid but not supported.
    Unsupported,
    /// A parameter is out of its valid range (negative sigma, zero samples, ...).
    InvalidParameter,
    /// An input that must not be empty is empty (a cloud with no finite point, a mesh with no face).
    Empty,
    /// A non-finite number (NaN or infinity) where a finite one is required.
    NonFinite,
    /// A rotation that is not a rotation (non-unit quaternion, non-orthonormal matrix).
    NotARotation,
    /// A numerical routine did not converge.
    NoConvergence,
    /// Work was cancelled through a [`Progress`](crate::progress::Progress) observer.
    Cancelled,
    /// Data written by an incompatible version.
    Version,
    /// Inputs that do not fit together (matrix not square, lengths differ, ...).
    Mismatch,
    /// I/O failure (only produced by std front ends).
    Io,
}

impl ErrorKind {
    /// A short lowercase name, stable for machine consumption.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorKind::Format => "format",
            ErrorKind::Unsupported => "unsupported",
            ErrorKind::InvalidParameter => "invalid parameter",
            ErrorKind::Empty => "empty input",
            ErrorKind::NonFinite => "non-finite value",
            ErrorKind::NotARotation => "not a rotation",
            ErrorKind::NoConvergence => "no convergence",
            ErrorKind::Cancelled => "cancelled",
            ErrorKind::Version => "version mismatch",
            ErrorKind::Mismatch => "mismatch",
            ErrorKind::Io => "i/o",
        }
    }
}

/// The error type of the whole core.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

/// `Result` with the core's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;

impl Error {
    /// A new error of `kind` with a message saying what and where.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Error {
            kind,
            message: message.into(),
        }
    }
    /// What kind of failure this is.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }
    /// The human-readable message (without the kind).
    pub fn message(&self) -> &str {
        &self.message
    }
    /// Prefix the message with a location (a file name, a field), keeping the kind.
    pub fn context(mut self, what: impl fmt::Display) -> Self {
        self.message = alloc::format!("{what}: {}", self.message);
        self
    }

    /// Shorthand for [`ErrorKind::Format`].
    pub fn format(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Format, message)
    }
    /// Shorthand for [`ErrorKind::InvalidParameter`].
    pub fn param(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::InvalidParameter, message)
    }
    /// The error returned when a [`Progress`](crate::progress::Progress) asks to stop.
    pub fn cancelled() -> Self {
        Self::new(ErrorKind::Cancelled, "cancelled by the caller")
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.kind.as_str(), self.message)
    }
}

impl core::error::Error for Error {}

/// Check that a parameter is finite and strictly positive.
pub(crate) fn positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::param(alloc::format!(
            "{name} must be finite and > 0, got {v}"
        )))
    }
}
