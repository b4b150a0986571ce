//! `gesture-server`: the HTTP server behind `gesture-cli serve`, speaking the protocol of the
//! specification's section 10 for apps, game engines and web pages.
//!
//! - [`ServerConfig`] says where to listen and the limits to keep (body size, connections,
//!   concurrent generations, a bearer token, a CORS origin).
//! - [`router`] gives the routes as an [`axum::Router`] over one shared
//!   [`Generator`]: `GET /v1/health`, `GET /v1/model` and `POST /v1/generate` (an audio file in
//!   any supported format → the motion file `gesture-cli generate` writes for it) and the
//!   WebSocket `GET /v1/stream` (PCM in, frames out as soon as their look-ahead has arrived).
//! - [`run`] binds, serves until Ctrl-C or SIGTERM, then lets the requests in flight finish.
//!
//! Generation never runs on the runtime's threads: each request takes one of
//! [`ServerConfig::workers`] slots on a blocking thread, and a request that finds none free is
//! answered 429 at once rather than queued. Every error is JSON, `{"error": "message"}`.
//!
//! ```no_run
//! use gesture_core::Generator;
//! use gesture_server::{run, ServerConfig};
//! use std::sync::Arc;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let generator = Arc::new(Generator::builtin()?);
//! run(generator, ServerConfig::default(), |addr| eprintln!("listening on http://{addr}"))?;
//! # Ok(()) }
//! ```
#![deny(missing_docs)]

mod config;
mod error;
mod generate;
mod layers;
mod model;
mod stream;

pub use config::ServerConfig;
pub use error::ServerError;

use axum::routing::{get, post};
use axum::Router;
use gesture_core::Generator;
use std::future::Future;
use std::future::IntoFuture;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{Notify, Semaphore};

/// What every route shares.
pub(crate) struct AppState {
    pub(crate) generator: Arc<Generator>,
    pub(crate) config: ServerConfig,
    /// Free generation slots.
    pub(crate) workers: Arc<Semaphore>,
    /// Free connection slots.
    pub(crate) connections: Arc<Semaphore>,
    /// The body of `GET /v1/model`.
    pub(crate) model: serde_json::Value,
}

/// The server's routes on `generator`, with `config`'s limits, token and CORS origin.
pub fn router(generator: Arc<Generator>, config: &ServerConfig) -> Result<Router, ServerError> {
    if config.workers == 0 || config.max_connections == 0 {
        return Err(ServerError::Config(
            "workers and max_connections must be at least 1".into(),
        ));
    }
    if !(config.max_stream_seconds.is_finite() && config.max_stream_seconds > 0.0) {
        return Err(ServerError::Config(format!(
            "the longest stream must be a positive number of seconds, got {}",
            config.max_stream_seconds
        )));
    }
    let model = model::describe(&generator)?;
    let state = Arc::new(AppState {
        generator,
        config: config.clone(),
        workers: Arc::new(Semaphore::new(config.workers)),
        connections: Arc::new(Semaphore::new(config.max_connections)),
        model,
    });
    let routes = Router::new()
        .route("/v1/health", get(model::health))
        .route("/v1/model", get(model::model))
        .route("/v1/generate", post(generate::generate))
        .route("/v1/stream", get(stream::stream))
        .fallback(layers::not_found)
        .method_not_allowed_fallback(layers::method_not_allowed);
    layers::wrap(routes, state)
}

/// Serves `app` on `listener` until `shutdown` completes, then gives the requests in flight up
/// to `grace` to finish (connections still open after that are dropped).
pub async fn serve(
    listener: tokio::net::TcpListener,
    app: Router,
    shutdown: impl Future<Output = ()> + Send + 'static,
    grace: Duration,
) -> Result<(), ServerError> {
    let stop = Arc::new(Notify::new());
    let stopped = Arc::clone(&stop);
    let server = axum::serve(listener, app)
        .with_graceful_shutdown(async move { stopped.notified().await })
        .into_future();
    tokio::pin!(server);
    tokio::select! {
        done = &mut server => return Ok(done?),
        () = shutdown => stop.notify_one(),
    }
    match tokio::time::timeout(grace, server).await {
        Ok(done) => Ok(done?),
        Err(_) => Ok(()),
    }
}

/// Runs a server on `generator` until Ctrl-C or SIGTERM: binds `config.addr`, tells
/// `on_listen` the address it got (port 0 picks one), serves, and returns once the requests in
/// flight have finished (or [`ServerConfig::shutdown_grace`] has passed).
pub fn run(
    generator: Arc<Generator>,
    config: ServerConfig,
    on_listen: impl FnOnce(SocketAddr),
) -> Result<(), ServerError> {
    let app = router(generator, &config)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(config.addr)
            .await
            .map_err(|source| ServerError::Bind {
                addr: config.addr,
                source,
            })?;
        on_listen(listener.local_addr()?);
        serve(listener, app, termination(), config.shutdown_grace).await
    })?;
    // Generations still running past the grace period are not waited for.
    runtime.shutdown_timeout(Duration::from_millis(100));
    Ok(())
}

/// Completes on Ctrl-C (SIGINT) or SIGTERM.
async fn termination() {
    let interrupt = async {
        // Without a handler there is nothing to wait for: serve until killed.
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        _ = interrupt => {},
        _ = terminate => {},
    }
}
