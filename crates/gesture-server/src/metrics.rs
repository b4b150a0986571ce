//! `GET /metrics`: what the server has done, in Prometheus' text format — requests by route
//! and status, open streams, frames sent, how long frames took to compute, stream errors.

use crate::AppState;
use axum::extract::State;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Upper bounds of the frame latency histogram, in seconds.
const BUCKETS: [f64; 10] = [0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0];

/// The counters, shared by every route.
#[derive(Debug, Default)]
pub(crate) struct Metrics {
    /// Requests by (route, status).
    requests: Mutex<BTreeMap<(&'static str, u16), u64>>,
    streams_open: AtomicU64,
    streams_total: AtomicU64,
    frames_sent: AtomicU64,
    /// Frames whose latency fell at or below each bucket's bound (cumulative on output).
    latency: [AtomicU64; BUCKETS.len()],
    latency_count: AtomicU64,
    /// Sum of the latencies, in microseconds.
    latency_sum_us: AtomicU64,
    /// Streams closed with an error, by close code.
    stream_errors: Mutex<BTreeMap<u16, u64>>,
}

impl Metrics {
    /// One request answered.
    pub(crate) fn request(&self, route: &'static str, status: u16) {
        let mut r = self.requests.lock().unwrap_or_else(|p| p.into_inner());
        *r.entry((route, status)).or_insert(0) += 1;
    }

    /// A stream opened; the guard counts it closed when dropped.
    pub(crate) fn stream_opened(self: &Arc<Self>) -> OpenStream {
        self.streams_open.fetch_add(1, Ordering::Relaxed);
        self.streams_total.fetch_add(1, Ordering::Relaxed);
        OpenStream(Arc::clone(self))
    }

    /// `frames` frames sent, each `seconds` after the audio that completed them arrived.
    pub(crate) fn frames(&self, frames: usize, seconds: f64) {
        if frames == 0 {
            return;
        }
        let n = frames as u64;
        self.frames_sent.fetch_add(n, Ordering::Relaxed);
        if let Some(b) = BUCKETS.iter().position(|&b| seconds <= b) {
            self.latency[b].fetch_add(n, Ordering::Relaxed);
        }
        self.latency_count.fetch_add(n, Ordering::Relaxed);
        let us = (seconds * 1e6).round() as u64;
        self.latency_sum_us.fetch_add(us * n, Ordering::Relaxed);
    }

    /// A stream closed with error code `code`.
    pub(crate) fn stream_error(&self, code: u16) {
        let mut e = self.stream_errors.lock().unwrap_or_else(|p| p.into_inner());
        *e.entry(code).or_insert(0) += 1;
    }

    /// The text exposition.
    fn render(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# HELP gesture_requests_total HTTP requests answered, by route and status."
        );
        let _ = writeln!(out, "# TYPE gesture_requests_total counter");
        for ((route, status), n) in self
            .requests
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
        {
            let _ = writeln!(
                out,
                "gesture_requests_total{{route=\"{route}\",status=\"{status}\"}} {n}"
            );
        }
        let gauge = |out: &mut String, name: &str, kind: &str, help: &str, v: u64| {
            let _ = writeln!(out, "# HELP {name} {help}");
            let _ = writeln!(out, "# TYPE {name} {kind}");
            let _ = writeln!(out, "{name} {v}");
        };
        let load = |a: &AtomicU64| a.load(Ordering::Relaxed);
        gauge(
            &mut out,
            "gesture_streams_open",
            "gauge",
            "WebSocket streams open now.",
            load(&self.streams_open),
        );
        gauge(
            &mut out,
            "gesture_streams_total",
            "counter",
            "WebSocket streams opened.",
            load(&self.streams_total),
        );
        gauge(
            &mut out,
            "gesture_frames_sent_total",
            "counter",
            "Motion frames sent on streams.",
            load(&self.frames_sent),
        );
        let name = "gesture_frame_latency_seconds";
        let _ = writeln!(
            out,
            "# HELP {name} From the audio that completes a frame arriving to the frame being sent."
        );
        let _ = writeln!(out, "# TYPE {name} histogram");
        let mut cumulative = 0;
        for (b, bound) in BUCKETS.iter().enumerate() {
            cumulative += load(&self.latency[b]);
            let _ = writeln!(out, "{name}_bucket{{le=\"{bound}\"}} {cumulative}");
        }
        let count = load(&self.latency_count);
        let _ = writeln!(out, "{name}_bucket{{le=\"+Inf\"}} {count}");
        let _ = writeln!(
            out,
            "{name}_sum {}",
            load(&self.latency_sum_us) as f64 / 1e6
        );
        let _ = writeln!(out, "{name}_count {count}");
        let _ = writeln!(
            out,
            "# HELP gesture_stream_errors_total Streams closed with an error, by close code."
        );
        let _ = writeln!(out, "# TYPE gesture_stream_errors_total counter");
        for (code, n) in self
            .stream_errors
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
        {
            let _ = writeln!(out, "gesture_stream_errors_total{{code=\"{code}\"}} {n}");
        }
        out
    }
}

/// Counts a stream closed when dropped.
pub(crate) struct OpenStream(Arc<Metrics>);

impl Drop for OpenStream {
    fn drop(&mut self) {
        self.0.streams_open.fetch_sub(1, Ordering::Relaxed);
    }
}

/// The route of a request path for the counters (unknown paths are one label, so that they
/// cannot grow the table).
pub(crate) fn route_label(path: &str) -> &'static str {
    match path {
        "/v1/health" => "/v1/health",
        "/v1/model" => "/v1/model",
        "/v1/generate" => "/v1/generate",
        "/v1/stream" => "/v1/stream",
        "/metrics" => "/metrics",
        _ => "other",
    }
}

/// The route.
pub(crate) async fn metrics(State(state): State<Arc<AppState>>) -> Response {
    let mut response = state.metrics.render().into_response();
    response.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
    );
    response
}
