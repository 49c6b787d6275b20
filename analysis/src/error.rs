//! The crate error type.

use std::path::PathBuf;

/// Everything that can go wrong in `exisph-analysis`.
///
/// No function of this crate panics on bad input; it returns one of these instead.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AnalysisError {
    /// Reading or writing a file (or creating its directory) failed.
    #[error("I/O error on `{}`: {source}", path.display())]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// Two inputs that must have the same length do not.
    #[error("length mismatch: {what} has {found} entries, expected {expected}")]
    LengthMismatch {
        /// Which input has the wrong length.
        what: String,
        /// The length it should have.
        expected: usize,
        /// The length it has.
        found: usize,
    },

    /// An input that must not be empty is empty.
    #[error("empty input: {0}")]
    Empty(String),

    /// Not enough points for the requested operation (e.g. a least-squares fit).
    #[error("too few points for {what}: need at least {needed}, got {got}")]
    TooFewPoints {
        /// The operation.
        what: String,
        /// The minimum number of points.
        needed: usize,
        /// The number supplied.
        got: usize,
    },

    /// A value that must be strictly positive (it goes on a log axis or into a logarithm) is not.
    #[error("non-positive value {value:e} at index {index} of {what}: a logarithm needs values > 0")]
    NonPositive {
        /// Which input.
        what: String,
        /// The position of the offending value.
        index: usize,
        /// The offending value.
        value: f64,
    },

    /// A NaN or infinite value where a finite number is required.
    #[error("non-finite value {value} at index {index} of {what}")]
    NonFinite {
        /// Which input.
        what: String,
        /// The position of the offending value.
        index: usize,
        /// The offending value.
        value: f64,
    },

    /// A relative norm was requested but the reference (exact) field has zero norm.
    #[error("relative {norm} error undefined: the {norm} norm of the exact field is zero")]
    ZeroReference {
        /// The name of the norm ("L1", "L2", "L∞").
        norm: &'static str,
    },

    /// The data do not determine the requested quantity (e.g. all `dx` equal in an order fit).
    #[error("degenerate data: {0}")]
    Degenerate(String),

    /// Three-grid study whose successive differences change sign: the observed order is undefined.
    #[error(
        "oscillatory convergence: (f3 - f2)/(f2 - f1) = {ratio:.6e} < 0, \
         so no observed order or Richardson extrapolation exists"
    )]
    OscillatoryConvergence {
        /// The ratio of successive differences, (f3 − f2)/(f2 − f1).
        ratio: f64,
    },

    /// Three-grid study whose successive differences do not shrink under refinement.
    #[error(
        "non-convergent sequence: (f3 - f2)/(f2 - f1) = {ratio:.6e} <= 1, the differences do \
         not shrink under refinement (observed order <= 0)"
    )]
    NotConverging {
        /// The ratio of successive differences, (f3 − f2)/(f2 − f1).
        ratio: f64,
    },

    /// Any other invalid argument (described in the message).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),

    /// The plotting backend failed.
    #[error("plotting failed: {0}")]
    Plot(String),
}

/// `Result` with [`AnalysisError`].
pub type Result<T> = std::result::Result<T, AnalysisError>;

impl AnalysisError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        AnalysisError::Io { path: path.into(), source }
    }
}

/// Checks that `found == expected`.
pub(crate) fn check_len(what: &str, expected: usize, found: usize) -> Result<()> {
    if expected == found {
        Ok(())
    } else {
        Err(AnalysisError::LengthMismatch { what: what.to_string(), expected, found })
    }
}

/// Checks that every value is finite.
pub(crate) fn check_finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(AnalysisError::NonFinite { what: what.to_string(), index, value: values[index] }),
    }
}

/// Checks that every value is finite and strictly positive.
pub(crate) fn check_positive(what: &str, values: &[f64]) -> Result<()> {
    check_finite(what, values)?;
    match values.iter().position(|&v| v <= 0.0) {
        None => Ok(()),
        Some(index) => Err(AnalysisError::NonPositive { what: what.to_string(), index, value: values[index] }),
    }
}
