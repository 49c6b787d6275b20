//! The error of a rejected scene. A leaf module: the configuration ([`crate::config`]) gives
//! it and the time loop ([`crate::world::SimulationError`]) carries it, and neither needs the
//! other for that.

use thiserror::Error;

/// Why a scene was rejected.
#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("malformed scene{}: {message}", location(.path))]
    Parse { path: Option<String>, message: String },
    #[error("scene key `{key}`: {message}")]
    Invalid { key: String, message: String },
}

fn location(path: &Option<String>) -> String {
    path.as_ref().map(|p| format!(" {p}")).unwrap_or_default()
}

/// The error for key `key` with `message`.
pub(crate) fn invalid(key: impl Into<String>, message: impl Into<String>) -> SceneError {
    SceneError::Invalid { key: key.into(), message: message.into() }
}
