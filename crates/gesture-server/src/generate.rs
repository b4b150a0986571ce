//! `POST /v1/generate`: the bytes of an audio file in, the motion file out, as `gesture-cli
//! generate` writes it.
//!
//! The body is written to a temporary file and read in passes exactly as a file on disk is, so
//! the answer is byte for byte the file the CLI writes for the same audio and options.

use crate::error::ApiError;
use crate::AppState;
use axum::body::{Body, Bytes};
use axum::extract::rejection::QueryRejection;
use axum::extract::{Query, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use gesture_core::postprocess::Smoothing;
use gesture_core::{Format, GenerateError, GenerateOptions, Speech};
use gesture_features::AudioLimits;
use serde::Deserialize;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

/// The query of `POST /v1/generate`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GenerateQuery {
    /// bvh (default), npy, csv or json.
    format: Option<String>,
    /// Smoothing, in `--smooth`'s grammar (default: the model's).
    smooth: Option<String>,
    /// true or false (default: the model's).
    hip_center: Option<String>,
    /// The bearer token, for clients that cannot send a header (checked before the route).
    #[serde(rename = "access_token")]
    _access_token: Option<serde::de::IgnoredAny>,
}

impl GenerateQuery {
    fn parse(&self) -> Result<(Format, GenerateOptions), ApiError> {
        let format = match &self.format {
            None => Format::Bvh,
            Some(f) => f
                .parse::<Format>()
                .map_err(|e| ApiError::bad_request(format!("format: {e}")))?,
        };
        let smooth = match &self.smooth {
            None => None,
            Some(s) => Some(
                s.parse::<Smoothing>()
                    .map_err(|e| ApiError::bad_request(format!("smooth: {e}")))?,
            ),
        };
        let hip_center = match self.hip_center.as_deref() {
            None => None,
            Some("true") => Some(true),
            Some("false") => Some(false),
            Some(other) => {
                return Err(ApiError::bad_request(format!(
                    "hip_center: '{other}' is neither true nor false"
                )))
            }
        };
        let options = GenerateOptions {
            hip_center,
            smooth,
            ..GenerateOptions::default()
        };
        Ok((format, options))
    }
}

/// The route.
pub(crate) async fn generate(
    State(state): State<Arc<AppState>>,
    query: Result<Query<GenerateQuery>, QueryRejection>,
    headers: HeaderMap,
    body: Body,
) -> Result<Response, ApiError> {
    let Query(query) = query.map_err(|e| ApiError::bad_request(e.body_text()))?;
    let (format, options) = query.parse()?;
    let body = read_body(&state, &headers, body).await?;
    if body.is_empty() {
        return Err(ApiError::bad_request(
            "the body is empty: send the bytes of an audio file",
        ));
    }
    // A free worker now, or 429: a full server never queues without bound.
    let permit = Arc::clone(&state.workers)
        .try_acquire_owned()
        .map_err(|_| {
            ApiError::new(
                StatusCode::TOO_MANY_REQUESTS,
                format!(
                    "busy: all {} generation workers are in use; try again shortly",
                    state.config.workers
                ),
            )
        })?;
    let work = Arc::clone(&state);
    let bytes = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        generate_file(&work, &body, format, &options)
    })
    .await
    .map_err(|e| ApiError::internal(format!("generation stopped: {e}")))??;
    let mut response = bytes.into_response();
    response.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(content_type(format)),
    );
    Ok(response)
}

/// The whole body, within the size limit (a larger declared length is refused before
/// anything is read) and the idle timeout.
async fn read_body(state: &AppState, headers: &HeaderMap, body: Body) -> Result<Bytes, ApiError> {
    let limit = state.config.max_body_bytes;
    let too_large = || {
        ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "the body is larger than the {} MiB this server takes",
                limit >> 20
            ),
        )
    };
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large());
    }
    let timeout = state.config.idle_timeout;
    match tokio::time::timeout(timeout, axum::body::to_bytes(body, limit)).await {
        Err(_) => Err(ApiError::new(
            StatusCode::REQUEST_TIMEOUT,
            format!("the body did not arrive within {} s", timeout.as_secs_f64()),
        )),
        Ok(Err(e)) if is_length_limit(&e) => Err(too_large()),
        Ok(Err(e)) => Err(ApiError::bad_request(format!("reading the body: {e}"))),
        Ok(Ok(bytes)) => Ok(bytes),
    }
}

/// Whether reading a body stopped at the size limit.
fn is_length_limit(e: &axum::Error) -> bool {
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(s) = source {
        if s.is::<http_body_util::LengthLimitError>() {
            return true;
        }
        source = s.source();
    }
    false
}

/// Generation on a blocking thread: the body as a temporary file, read like any other.
fn generate_file(
    state: &AppState,
    body: &[u8],
    format: Format,
    options: &GenerateOptions,
) -> Result<Vec<u8>, ApiError> {
    let mut file = tempfile::Builder::new()
        .prefix(".gesture-request-")
        .tempfile()
        .map_err(|e| ApiError::internal(format!("a temporary file for the body: {e}")))?;
    file.write_all(body)
        .and_then(|()| file.flush())
        .map_err(|e| ApiError::internal(format!("writing the body to a temporary file: {e}")))?;
    let speech = Speech::File {
        path: file.path(),
        limits: AudioLimits::DEFAULT,
    };
    let motion = state
        .generator
        .generate(speech, options)
        .map_err(|e| generation_error(e, file.path()))?;
    let mut out = Vec::new();
    format
        .write_to(&motion, &mut out)
        .map_err(|e| ApiError::internal(format!("writing {format}: {e}")))?;
    Ok(out)
}

/// Audio that cannot be read is the client's (400), the rest is ours (500); messages speak of
/// the request body, not of the temporary file that held it.
fn generation_error(e: GenerateError, tmp: &Path) -> ApiError {
    let message = e
        .to_string()
        .replace(&tmp.display().to_string(), "the request body");
    match e {
        GenerateError::Features(_) => ApiError::bad_request(message),
        _ => ApiError::internal(message),
    }
}

fn content_type(format: Format) -> &'static str {
    match format {
        Format::Bvh => "text/plain; charset=utf-8",
        Format::Csv => "text/csv; charset=utf-8",
        Format::Json => "application/json",
        Format::Glb => "model/gltf-binary",
        Format::Gltf => "model/gltf+json",
        // A VRMA is a GLB (VRM Animation has no media type of its own).
        Format::Vrma => "model/gltf-binary",
        _ => "application/octet-stream",
    }
}
