//! `GET /v1/stream`: live PCM in over a WebSocket, frames out as soon as their look-ahead has
//! arrived (SPEC §10), post-processed as `gesture-cli generate --stream` does, so the frames of
//! a stream equal that command's for the same audio fed in the same pieces.
//!
//! Each message's work (features, networks, post-processing) runs on a blocking thread holding
//! one of the server's worker slots; the socket's task only moves bytes.

use crate::error::ApiError;
use crate::AppState;
use axum::extract::rejection::QueryRejection;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::response::Response;
use gesture_core::{GenerateError, GenerateOptions, MotionStream, StreamConfig};
use gesture_features::pcm::{self, PcmEncoding};
use ndarray::Array2;
use serde::Deserialize;
use serde_json::json;
use std::sync::Arc;
use std::time::Instant;
use tokio::sync::OwnedSemaphorePermit;

/// Close codes (RFC 6455).
const POLICY: u16 = 1008;
const TOO_BIG: u16 = 1009;
const INTERNAL: u16 = 1011;

/// When the server stops, how long a stream waits for more of what its client already sent.
const DRAIN: std::time::Duration = std::time::Duration::from_millis(100);

/// How long a closing stream waits for its client's close frame.
const CLOSING: std::time::Duration = std::time::Duration::from_secs(5);

/// The query of `GET /v1/stream`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StreamQuery {
    sample_rate: Option<String>,
    encoding: Option<String>,
    channels: Option<String>,
    /// The bearer token, for clients that cannot send a header (checked before the route).
    #[serde(rename = "access_token")]
    _access_token: Option<serde::de::IgnoredAny>,
}

/// What a stream was opened with.
#[derive(Debug, Clone, Copy)]
struct Input {
    rate: u32,
    encoding: PcmEncoding,
    channels: usize,
}

impl StreamQuery {
    fn parse(&self) -> Result<Input, String> {
        let rate = match &self.sample_rate {
            None => return Err("sample_rate is required (e.g. sample_rate=16000)".into()),
            Some(r) => r
                .parse::<u32>()
                .ok()
                .filter(|r| (1000..=768_000).contains(r))
                .ok_or_else(|| format!("sample_rate '{r}' is not a rate in 1000..=768000 Hz"))?,
        };
        let encoding = match &self.encoding {
            None => PcmEncoding::S16le,
            Some(e) => e.parse()?,
        };
        let channels = match &self.channels {
            None => 1,
            Some(c) => c
                .parse::<usize>()
                .ok()
                .filter(|c| (1..=32).contains(c))
                .ok_or_else(|| format!("channels '{c}' is not a count in 1..=32"))?,
        };
        Ok(Input {
            rate,
            encoding,
            channels,
        })
    }
}

/// The route: upgrades, then runs the stream. Bad parameters are told on the socket (so that
/// browsers, which cannot read an HTTP error, see them).
pub(crate) async fn stream(
    State(state): State<Arc<AppState>>,
    query: Result<Query<StreamQuery>, QueryRejection>,
    upgrade: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let upgrade = upgrade.map_err(|e| ApiError::new(e.status(), e.body_text()))?;
    let input = match query {
        Ok(Query(q)) => q.parse(),
        Err(e) => Err(e.body_text()),
    };
    // The stream holds a connection slot for its whole life.
    let slot = Arc::clone(&state.connections).try_acquire_owned();
    // Messages up to four times the limit are read whole and refused with 1009 and a proper
    // close; beyond that the connection is cut while the message still arrives.
    let hard_limit = state.config.max_body_bytes.saturating_mul(4);
    Ok(upgrade
        .max_message_size(hard_limit)
        .max_frame_size(hard_limit)
        .on_upgrade(move |socket| async move {
            match (slot, input) {
                (Err(_), _) => {
                    let full = format!(
                        "the server is full: {} connections at once",
                        state.config.max_connections
                    );
                    fail(socket, POLICY, &full).await;
                    state.metrics.stream_error(POLICY);
                }
                (_, Err(message)) => {
                    fail(socket, POLICY, &message).await;
                    state.metrics.stream_error(POLICY);
                }
                (Ok(slot), Ok(input)) => logged(socket, state, input, slot).await,
            }
        }))
}

/// Sends `{"type": "error", "message"}` and closes with `code`, which it gives back.
async fn fail(mut socket: WebSocket, code: u16, message: &str) -> Option<u16> {
    let error = json!({ "type": "error", "message": message }).to_string();
    let _ = socket.send(Message::Text(error.into())).await;
    let reason: String = message.chars().take(100).collect();
    let frame = CloseFrame {
        code,
        reason: Utf8Bytes::from(reason),
    };
    close(socket, Some(frame)).await;
    Some(code)
}

/// Closes the WebSocket as RFC 6455 asks: the close frame, then what the client still sends
/// up to its own close frame (a few seconds at most). Dropping the connection at once would
/// make the kernel reset it when a message of the client's (a ping, say) is still unread, and
/// a reset throws away the frames and the `end` the client has not read yet.
async fn close(mut socket: WebSocket, frame: Option<CloseFrame>) {
    let _ = tokio::time::timeout(CLOSING, async {
        if socket.send(Message::Close(frame)).await.is_err() {
            return;
        }
        while let Some(Ok(m)) = socket.recv().await {
            if matches!(m, Message::Close(_)) {
                break;
            }
        }
    })
    .await;
}

/// A stream's state between messages: moved onto a blocking thread for each piece of work.
type Work = MotionStream<Arc<gesture_core::Generator>>;

/// How far a stream got.
#[derive(Debug, Default)]
struct Progress {
    /// Mono samples received.
    samples: usize,
    /// Frames sent.
    frames: usize,
}

/// Runs one stream, counted in the metrics and logged as one JSON line when it is over.
async fn logged(socket: WebSocket, state: Arc<AppState>, input: Input, slot: OwnedSemaphorePermit) {
    let _open = state.metrics.stream_opened();
    let started = Instant::now();
    let mut progress = Progress::default();
    let close = run(socket, &state, input, slot, &mut progress).await;
    if let Some(code) = close {
        state.metrics.stream_error(code);
    }
    let line = json!({
        "stream": "/v1/stream",
        "sample_rate": input.rate,
        "channels": input.channels,
        "seconds": progress.samples as f64 / f64::from(input.rate),
        "frames": progress.frames,
        "error_close": close,
        "ms": (started.elapsed().as_secs_f64() * 1e4).round() / 10.0,
    });
    eprintln!("{line}");
}

/// Runs one stream until `end`, an error, the client going away or the idle timeout; gives the
/// close code of an error.
async fn run(
    mut socket: WebSocket,
    state: &AppState,
    input: Input,
    _slot: OwnedSemaphorePermit,
    p: &mut Progress,
) -> Option<u16> {
    let generator = Arc::clone(&state.generator);
    let manifest = generator.bundle().manifest();
    let options = GenerateOptions::default();
    let started = MotionStream::new(
        Arc::clone(&generator),
        input.rate,
        StreamConfig::default(),
        &options,
    );
    let mut work = match started {
        Ok(w) => w,
        Err(e) => return fail(socket, POLICY, &e.to_string()).await,
    };
    let start = json!({
        "type": "start",
        "fps": manifest.fps,
        "joints": manifest.motion.joints.iter().map(|j| &j.name).collect::<Vec<_>>(),
        "parents": manifest.motion.joints.iter().map(|j| j.parent).collect::<Vec<_>>(),
        "lookahead_s": work.lookahead_s(),
    });
    if socket
        .send(Message::Text(start.to_string().into()))
        .await
        .is_err()
    {
        return None;
    }
    let mut stopping = state.stopping.subscribe();
    let mut draining = false;
    let max_samples = (state.config.max_stream_seconds * f64::from(input.rate)) as usize;
    loop {
        // Once the server stops, what the client has already sent is still taken (until
        // nothing more comes for a moment); then the stream ends as if it had sent `end`.
        let received = match draining {
            true => tokio::time::timeout(DRAIN, socket.recv()).await,
            false => {
                tokio::select! {
                    r = tokio::time::timeout(state.config.idle_timeout, socket.recv()) => r,
                    _ = stopping.wait_for(|stop| *stop) => {
                        draining = true;
                        continue;
                    }
                }
            }
        };
        let message = match received {
            Err(_) if draining => return end(socket, state, work, p, Instant::now()).await,
            Err(_) => {
                let idle = format!(
                    "nothing received for {} s",
                    state.config.idle_timeout.as_secs_f64()
                );
                return fail(socket, POLICY, &idle).await;
            }
            Ok(None) => return None,
            Ok(Some(Err(e))) => {
                let too_big =
                    e.to_string().contains("too long") || e.to_string().contains("too big");
                if too_big {
                    return fail(socket, TOO_BIG, &format!("message too large: {e}")).await;
                }
                return None;
            }
            Ok(Some(Ok(m))) => m,
        };
        let arrived = Instant::now();
        let samples = match message {
            Message::Binary(bytes) if bytes.len() > state.config.max_body_bytes => {
                let big = format!(
                    "a message of {} bytes is over the {} bytes this server takes",
                    bytes.len(),
                    state.config.max_body_bytes
                );
                return fail(socket, TOO_BIG, &big).await;
            }
            Message::Binary(bytes) => match pcm::mono(&bytes, input.encoding, input.channels) {
                Ok(s) => s,
                Err(e) => return fail(socket, POLICY, &e.to_string()).await,
            },
            Message::Text(text) => match serde_json::from_str::<serde_json::Value>(&text) {
                Ok(v) if v.get("type").and_then(|t| t.as_str()) == Some("end") => {
                    return end(socket, state, work, p, arrived).await;
                }
                _ => {
                    let bad =
                        "text messages are {\"type\": \"end\"} only; audio goes in binary messages";
                    return fail(socket, POLICY, bad).await;
                }
            },
            Message::Close(_) => return None,
            _ => continue,
        };
        p.samples += samples.len();
        if p.samples > max_samples {
            let long = format!(
                "the stream is longer than the {} s this server takes",
                state.config.max_stream_seconds
            );
            return fail(socket, POLICY, &long).await;
        }
        let (frames, back) = match compute(state, work, Piece::Samples(samples)).await {
            Ok(d) => d,
            Err((code, e)) => return fail(socket, code, &e).await,
        };
        work = match back {
            Some(w) => w,
            None => return None,
        };
        if deliver(&mut socket, state, p, &frames, arrived)
            .await
            .is_err()
        {
            return None;
        }
    }
}

/// The end of the input: the remaining frames, `{"type": "end", "frames": N}`, and the close.
async fn end(
    mut socket: WebSocket,
    state: &AppState,
    work: Work,
    p: &mut Progress,
    arrived: Instant,
) -> Option<u16> {
    let frames = match compute(state, work, Piece::End).await {
        Ok((frames, _)) => frames,
        Err((code, e)) => return fail(socket, code, &e).await,
    };
    if deliver(&mut socket, state, p, &frames, arrived)
        .await
        .is_err()
    {
        return None;
    }
    let end = json!({ "type": "end", "frames": p.frames }).to_string();
    if socket.send(Message::Text(end.into())).await.is_ok() {
        close(socket, None).await;
    }
    None
}

/// What a blocking step takes.
enum Piece {
    Samples(Vec<f32>),
    End,
}

/// One step on a blocking thread with a worker slot (waited for: a stream is never refused
/// mid-way): the frames that became final, and the state back unless the stream ended.
async fn compute(
    state: &AppState,
    mut work: Work,
    piece: Piece,
) -> Result<(Array2<f64>, Option<Work>), (u16, String)> {
    let internal = |e: String| (INTERNAL, e);
    let permit = Arc::clone(&state.workers)
        .acquire_owned()
        .await
        .map_err(|e| internal(e.to_string()))?;
    tokio::task::spawn_blocking(move || {
        let _permit = permit;
        match piece {
            Piece::Samples(samples) => {
                let frames = work.push(&samples).map_err(|e| refusal(&e))?;
                Ok((frames, Some(work)))
            }
            Piece::End => Ok((work.finish().map_err(|e| refusal(&e))?, None)),
        }
    })
    .await
    .map_err(|e| internal(format!("the stream's work stopped: {e}")))?
}

/// The close code and message of a stream's failure: the client's audio (a NaN or infinite
/// sample, too little audio for one frame) is a policy matter, anything else the server's.
fn refusal(e: &GenerateError) -> (u16, String) {
    let code = match e {
        GenerateError::Features(_) => POLICY,
        _ => INTERNAL,
    };
    (code, e.to_string())
}

/// Sends `{"type": "frames", "start": k, "positions": [[…], …]}` when there are frames, and
/// counts them: in the stream's progress, and in the metrics with the time since the audio
/// that completed them `arrived`.
async fn deliver(
    socket: &mut WebSocket,
    state: &AppState,
    p: &mut Progress,
    frames: &Array2<f64>,
    arrived: Instant,
) -> Result<(), axum::Error> {
    if frames.nrows() == 0 {
        return Ok(());
    }
    let positions: Vec<Vec<f64>> = frames.rows().into_iter().map(|r| r.to_vec()).collect();
    let message = json!({ "type": "frames", "start": p.frames, "positions": positions });
    // A client that reads nothing fills the connection's buffers: it is dropped once a send
    // has waited as long as the server waits for a silent client.
    let send = socket.send(Message::Text(message.to_string().into()));
    match tokio::time::timeout(state.config.idle_timeout, send).await {
        Ok(sent) => sent?,
        Err(_) => return Err(axum::Error::new("the client has read nothing for a while")),
    }
    p.frames += frames.nrows();
    state
        .metrics
        .frames(frames.nrows(), arrived.elapsed().as_secs_f64());
    Ok(())
}
