//! `gesture-server`: the HTTP server behind `gesture-cli serve`, speaking the protocol of the
//! specification's section 10 for apps, game engines and web pages.
//!
//! - [`ServerConfig`] says where to listen and the limits to keep (body size, connections,
//!   concurrent generations, a bearer token, a CORS origin).
//! - [`App`] holds the routes (an [`axum::Router`], [`App::router`]) over one shared
//!   [`Generator`]: `GET /v1/health`, `GET /v1/model` and `POST /v1/generate` (an audio file in
//!   any supported format → the motion file `gesture-cli generate` writes for it) and the
//!   WebSocket `GET /v1/stream` (PCM in, frames out as soon as their look-ahead has arrived);
//!   `GET /metrics` in Prometheus' text format; `GET /` is a browser client (microphone or an
//!   audio file, the skeleton moving as the speech plays), served from the binary.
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
mod metrics;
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
use tokio::sync::{watch, Notify, Semaphore};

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
    /// Set when the server stops: open streams end, sending their remaining frames.
    pub(crate) stopping: watch::Sender<bool>,
    /// What `GET /metrics` reports.
    pub(crate) metrics: Arc<metrics::Metrics>,
}

/// The routes with what they share: give it to [`serve`], or take its [`Router`] to mount the
/// routes in an application of your own.
pub struct App {
    router: Router,
    state: Arc<AppState>,
}

impl App {
    /// The routes on `generator`, with `config`'s limits, token and CORS origin.
    pub fn new(generator: Arc<Generator>, config: &ServerConfig) -> Result<App, ServerError> {
        let state = state(generator, config)?;
        let router = router_on(Arc::clone(&state))?;
        Ok(App { router, state })
    }

    /// The routes, to serve or to nest in another router.
    pub fn router(&self) -> Router {
        self.router.clone()
    }

    /// Ends every open stream as if its client had sent `end` (its remaining frames, then
    /// `{"type": "end"}`), and every stream opened from now on at once.
    pub fn stop_streams(&self) {
        self.state.stopping.send_replace(true);
    }
}

/// The server's routes on `generator`, with `config`'s limits, token and CORS origin
/// ([`App::router`]).
pub fn router(generator: Arc<Generator>, config: &ServerConfig) -> Result<Router, ServerError> {
    Ok(App::new(generator, config)?.router())
}

fn state(generator: Arc<Generator>, config: &ServerConfig) -> Result<Arc<AppState>, ServerError> {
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
    Ok(Arc::new(AppState {
        generator,
        config: config.clone(),
        workers: Arc::new(Semaphore::new(config.workers)),
        connections: Arc::new(Semaphore::new(config.max_connections)),
        model,
        stopping: watch::channel(false).0,
        metrics: Arc::default(),
    }))
}

fn router_on(state: Arc<AppState>) -> Result<Router, ServerError> {
    let routes = Router::new()
        .route("/", get(layers::client))
        .route("/v1/health", get(model::health))
        .route("/v1/model", get(model::model))
        .route("/v1/generate", post(generate::generate))
        .route("/v1/stream", get(stream::stream))
        .route("/metrics", get(metrics::metrics))
        .fallback(layers::not_found)
        .method_not_allowed_fallback(layers::method_not_allowed);
    layers::wrap(routes, state)
}

/// Serves `app` on `listener` until `shutdown` completes; then ends the open streams (each gets
/// its remaining frames and `end`) and gives everything in flight up to `grace` to finish
/// (connections still open after that are dropped).
pub async fn serve(
    listener: tokio::net::TcpListener,
    app: App,
    shutdown: impl Future<Output = ()> + Send + 'static,
    grace: Duration,
) -> Result<(), ServerError> {
    let stop = Arc::new(Notify::new());
    let stopped = Arc::clone(&stop);
    let server = axum::serve(listener, app.router())
        .with_graceful_shutdown(async move { stopped.notified().await })
        .into_future();
    tokio::pin!(server);
    tokio::select! {
        done = &mut server => return Ok(done?),
        () = shutdown => stop.notify_one(),
    }
    app.stop_streams();
    // Streams are upgraded connections, which the HTTP server does not wait for: every
    // request and stream holds a connection slot until it is done.
    let all = u32::try_from(app.state.config.max_connections).unwrap_or(u32::MAX);
    let connections = Arc::clone(&app.state.connections);
    let drained = async move {
        server.await?;
        let _all = connections.acquire_many(all).await;
        Ok::<(), std::io::Error>(())
    };
    match tokio::time::timeout(grace, drained).await {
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
    let app = App::new(generator, &config)?;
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
