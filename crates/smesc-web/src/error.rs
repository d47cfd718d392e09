//! The crate's errors: [`WebError`] for starting and running the server, [`ApiError`] for one
//! refused request (an HTTP status, the message the page shows, and the key it is about).

use std::net::SocketAddr;
use std::path::PathBuf;

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::json;
use smesc_sim::ScenarioError;

/// Why the server could not start, or stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WebError {
    /// A [`crate::ServeOptions`] field out of its range; `option` is the field's name
    /// (`max_steps`, `read_timeout`, ...), never a flag: a command line maps it to its own.
    #[error("{option}: {message}")]
    BadOption {
        /// The field of [`crate::ServeOptions`].
        option: &'static str,
        /// What is wrong with it, with the allowed range and the value given.
        message: String,
    },
    /// The view token of [`crate::ServeOptions`] is the access token.
    #[error("view_token: must differ from the access token (token)")]
    SameTokens,
    /// The scenario folder of [`crate::ServeOptions`] is not a folder ([`crate::serve_command`]
    /// refuses it; [`crate::Server::bind`] only warns).
    #[error("scenarios_dir {}: not a folder of scenario files", .0.display())]
    NoScenarioDir(PathBuf),
    /// The archive folder of [`crate::ServeOptions`] cannot be made or is not a folder.
    #[error("archive_dir {}: {reason}", .dir.display())]
    BadArchive {
        /// The folder given.
        dir: PathBuf,
        /// Why it cannot be the archive.
        reason: String,
    },
    /// The listening socket could not be opened (address in use, not this machine's, ...).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The system's reason.
        #[source]
        source: std::io::Error,
    },
    /// The async runtime could not be started.
    #[error("cannot start the async runtime: {0}")]
    Runtime(#[source] std::io::Error),
    /// The system's random source could not give an access token.
    #[error("cannot draw an access token from the system's random source: {0}")]
    Random(String),
    /// The listening socket failed while serving.
    #[error("the server stopped: {0}")]
    Serve(#[source] std::io::Error),
}

impl WebError {
    pub(crate) fn bad_option(option: &'static str, message: impl Into<String>) -> Self {
        Self::BadOption {
            option,
            message: message.into(),
        }
    }

    /// Whether the error is about what the caller gave (an option out of range) rather than
    /// the machine.
    #[must_use]
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            Self::BadOption { .. }
                | Self::SameTokens
                | Self::NoScenarioDir(_)
                | Self::BadArchive { .. }
        )
    }

    /// The [`crate::ServeOptions`] field the error is about, if any.
    #[must_use]
    pub fn option(&self) -> Option<&'static str> {
        match self {
            Self::BadOption { option, .. } => Some(option),
            Self::SameTokens => Some("view_token"),
            Self::NoScenarioDir(_) => Some("scenarios_dir"),
            Self::BadArchive { .. } => Some("archive_dir"),
            _ => None,
        }
    }
}

/// A refusal: the message the page shows, and the scenario key (or form field) it is about.
/// Its body is `{"error": ..., "key": ...}`.
#[derive(Debug)]
pub(crate) struct ApiError {
    pub(crate) status: StatusCode,
    pub(crate) error: String,
    pub(crate) key: Option<String>,
}

impl ApiError {
    pub(crate) fn new(status: StatusCode, error: impl Into<String>, key: Option<&str>) -> Self {
        Self {
            status,
            error: error.into(),
            key: key.map(str::to_string),
        }
    }

    /// 422: the request is well formed but what it asks for is refused.
    pub(crate) fn unprocessable(error: impl Into<String>, key: Option<&str>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, error, key)
    }

    /// 503: the server cannot take the request now; the same request may succeed later.
    pub(crate) fn busy(error: impl Into<String>) -> Self {
        Self::new(StatusCode::SERVICE_UNAVAILABLE, error, None)
    }

    pub(crate) fn internal(error: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, error, None)
    }
}

impl From<ScenarioError> for ApiError {
    fn from(e: ScenarioError) -> Self {
        let key = match &e {
            ScenarioError::Invalid { key, .. } => Some(key.clone()),
            _ => None,
        };
        Self {
            status: StatusCode::UNPROCESSABLE_ENTITY,
            // The same text the command line prints after `error: `.
            error: e.to_string(),
            key,
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (
            self.status,
            Json(json!({ "error": self.error, "key": self.key })),
        )
            .into_response()
    }
}
