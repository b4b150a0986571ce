//! `gesture-cli serve`: the model behind HTTP for apps, engines and web pages
//! (`gesture_server`, the protocol of SPEC §10).

use anyhow::Result;
use clap::Args;
use gesture_core::Generator;
use gesture_server::ServerConfig;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on (127.0.0.1: this machine only; 0.0.0.0: every interface).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Port to listen on (0: a free one, printed at start).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Model bundle directory (default: the model built into the binary).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Require `Authorization: Bearer TOKEN` on every request.
    #[arg(long, value_name = "TOKEN")]
    pub token: Option<String>,
    /// Requests served at once; more are answered 503.
    #[arg(long, value_name = "N", default_value_t = ServerConfig::default().max_connections)]
    pub max_connections: usize,
    /// Largest request body, in MiB (413 beyond).
    #[arg(long, value_name = "MB", default_value_t = ServerConfig::default().max_body_bytes >> 20)]
    pub max_body_mb: usize,
    /// Longest audio one stream may send, in seconds.
    #[arg(long, value_name = "S", default_value_t = ServerConfig::default().max_stream_seconds)]
    pub max_stream_seconds: f64,
    /// Seconds a stream may stay silent before it is closed.
    #[arg(long, value_name = "S", default_value_t = ServerConfig::default().idle_timeout.as_secs_f64())]
    pub idle_timeout: f64,
    /// Let web pages from ORIGIN call the server (CORS; off by default).
    #[arg(long, value_name = "ORIGIN")]
    pub cors: Option<String>,
    /// Generations at once, each on its own thread (default: the number of cores); a request
    /// that finds them all busy is answered 429.
    #[arg(long, value_name = "N")]
    pub workers: Option<usize>,
    /// After Ctrl-C or SIGTERM, seconds the requests in flight may take before the server
    /// stops anyway.
    #[arg(long, value_name = "S", default_value_t = ServerConfig::default().shutdown_grace.as_secs_f64())]
    pub shutdown_grace: f64,
    #[command(flatten)]
    pub bundle_limits: crate::limits::BundleLimitArgs,
}

pub fn run(args: ServeArgs) -> Result<()> {
    for (flag, seconds) in [
        ("--idle-timeout", args.idle_timeout),
        ("--shutdown-grace", args.shutdown_grace),
    ] {
        if !(seconds.is_finite() && seconds > 0.0 && seconds < 1e9) {
            return Err(crate::usage::usage(format!(
                "{flag} must be a positive number of seconds, got {seconds}"
            )));
        }
    }
    let mut config = ServerConfig::default();
    config.addr = SocketAddr::new(args.host, args.port);
    config.token = args.token;
    config.max_connections = args.max_connections;
    config.max_body_bytes = args.max_body_mb.saturating_mul(1 << 20);
    config.max_stream_seconds = args.max_stream_seconds;
    config.idle_timeout = Duration::from_secs_f64(args.idle_timeout);
    config.cors = args.cors;
    config.shutdown_grace = Duration::from_secs_f64(args.shutdown_grace);
    if let Some(w) = args.workers {
        config.workers = w;
    }
    let bundle =
        crate::generate_cmd::load_model(args.model.as_deref(), &args.bundle_limits.limits())?;
    let generator = Arc::new(Generator::new(bundle));
    gesture_server::run(generator, config, |addr| {
        eprintln!("gesture-cli serve: listening on http://{addr}")
    })?;
    eprintln!("gesture-cli serve: stopped");
    Ok(())
}
