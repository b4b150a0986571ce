//! What wraps every route: the request log, CORS, the connection limit and the bearer token,
//! outermost first.

use crate::error::ApiError;
use crate::{AppState, ServerError};
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::middleware::{self, Next};
use axum::response::Response;
use axum::Router;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;
use tower_http::cors::CorsLayer;

/// `routes` with every layer, sharing `state`.
pub(crate) fn wrap(
    routes: Router<Arc<AppState>>,
    state: Arc<AppState>,
) -> Result<Router, ServerError> {
    let mut app = routes
        .layer(middleware::from_fn_with_state(
            Arc::clone(&state),
            authorise,
        ))
        .layer(middleware::from_fn_with_state(
            Arc::clone(&state),
            limit_connections,
        ));
    if let Some(origin) = &state.config.cors {
        let origin = HeaderValue::from_str(origin).map_err(|_| {
            ServerError::Config(format!("CORS origin '{origin}' is not a header value"))
        })?;
        app = app.layer(
            CorsLayer::new()
                .allow_origin(origin)
                .allow_methods([Method::GET, Method::POST])
                .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE]),
        );
    }
    Ok(app
        .layer(middleware::from_fn_with_state(Arc::clone(&state), log))
        .with_state(state))
}

/// 404 as JSON.
pub(crate) async fn not_found() -> ApiError {
    ApiError::new(StatusCode::NOT_FOUND, "no such route")
}

/// The browser client: one page, everything it needs inside.
pub(crate) async fn client() -> axum::response::Html<&'static str> {
    axum::response::Html(include_str!("client.html"))
}

/// 405 as JSON.
pub(crate) async fn method_not_allowed() -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "this route does not take that method",
    )
}

/// With a token set, every request carries `Authorization: Bearer <token>` or gets 401 before
/// any work.
async fn authorise(State(state): State<Arc<AppState>>, request: Request, next: Next) -> Response {
    // The page at `/` holds no data; browsers cannot send a header with a WebSocket, so the
    // token may also come as `access_token=` in the query.
    if let (Some(token), false) = (&state.config.token, request.uri().path() == "/") {
        let header = request
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "));
        // Percent-decoded, as the page sends it (encodeURIComponent).
        let query = axum::extract::Query::<HashMap<String, String>>::try_from_uri(request.uri())
            .ok()
            .and_then(|q| q.0.get("access_token").cloned());
        let ok = [header, query.as_deref()]
            .into_iter()
            .flatten()
            .any(|given| same(given.as_bytes(), token.as_bytes()));
        if !ok {
            let mut response = axum::response::IntoResponse::into_response(ApiError::new(
                StatusCode::UNAUTHORIZED,
                "missing or wrong bearer token (Authorization: Bearer …, or access_token= in the query)",
            ));
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            return response;
        }
    }
    next.run(request).await
}

/// Compares in time that depends on the lengths only, not on where the bytes differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// At most `max_connections` requests at once; the next is answered 503.
async fn limit_connections(
    State(state): State<Arc<AppState>>,
    request: Request,
    next: Next,
) -> Response {
    match Arc::clone(&state.connections).try_acquire_owned() {
        Ok(_permit) => next.run(request).await,
        Err(_) => axum::response::IntoResponse::into_response(ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            format!(
                "the server is full: {} requests at once",
                state.config.max_connections
            ),
        )),
    }
}

/// One JSON line a request on stderr (method, path, status, milliseconds), and its count in
/// the metrics.
async fn log(State(state): State<Arc<AppState>>, request: Request, next: Next) -> Response {
    let start = Instant::now();
    let method = request.method().clone();
    let path = request.uri().path().to_string();
    let response = next.run(request).await;
    let status = response.status().as_u16();
    state
        .metrics
        .request(crate::metrics::route_label(&path), status);
    let line = serde_json::json!({
        "method": method.as_str(),
        "path": path,
        "status": status,
        "ms": (start.elapsed().as_secs_f64() * 1e4).round() / 10.0,
    });
    eprintln!("{line}");
    response
}
