//! [`ServerError`], what stops a server, and the JSON errors its routes answer with.

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

/// What can stop a server from starting or running.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServerError {
    /// The address could not be bound (in use, not this machine's, no permission).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: std::net::SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// A setting the server cannot run with.
    #[error("{0}")]
    Config(String),
    /// The server failed while running (the runtime, accepting connections, signals).
    #[error("serving: {0}")]
    Io(#[from] std::io::Error),
}

impl ServerError {
    /// Whether the error is the caller's setup (an address in use, a bad setting): the CLI
    /// exits 2 for these.
    pub fn is_usage(&self) -> bool {
        matches!(self, ServerError::Bind { .. } | ServerError::Config(_))
    }
}

/// An error answer: a status and `{"error": message}`.
#[derive(Debug)]
pub(crate) struct ApiError {
    pub(crate) status: StatusCode,
    pub(crate) message: String,
}

impl ApiError {
    pub(crate) fn new(status: StatusCode, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            message: message.into(),
        }
    }

    pub(crate) fn bad_request(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, message)
    }

    pub(crate) fn internal(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, message)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::json!({ "error": self.message });
        (self.status, axum::Json(body)).into_response()
    }
}
