//! [`ServerConfig`]: where the server listens and the limits it keeps.

use std::net::SocketAddr;
use std::time::Duration;

/// How a server runs. Every limit is enforced per request or stream, so that one client cannot
/// take what the others need.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ServerConfig {
    /// Address to listen on (default `127.0.0.1:8080`; port 0 picks a free one).
    pub addr: SocketAddr,
    /// Bearer token every request must carry (`Authorization: Bearer …`), when set (default
    /// none).
    pub token: Option<String>,
    /// Requests and streams served at once; more are answered 503 (default 64).
    pub max_connections: usize,
    /// Largest request body, in bytes (default 64 MiB).
    pub max_body_bytes: usize,
    /// Longest audio one stream may send, in seconds (default 3600).
    pub max_stream_seconds: f64,
    /// A stream that sends nothing for this long is closed, and a request body that takes
    /// longer than this to arrive is answered 408 (default 30 s).
    pub idle_timeout: Duration,
    /// The origin allowed to call from a browser page (CORS), when set (default none).
    pub cors: Option<String>,
    /// Generations run at once, each on a thread of its own (default: the number of cores); a
    /// request that finds them all busy is answered 429.
    pub workers: usize,
    /// After Ctrl-C or SIGTERM, how long the requests in flight may take to finish before the
    /// server stops anyway (default 30 s).
    pub shutdown_grace: Duration,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            token: None,
            max_connections: 64,
            max_body_bytes: 64 << 20,
            max_stream_seconds: 3600.0,
            idle_timeout: Duration::from_secs(30),
            cors: None,
            workers: std::thread::available_parallelism().map_or(2, |n| n.get()),
            shutdown_grace: Duration::from_secs(30),
        }
    }
}
