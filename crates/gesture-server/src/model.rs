//! `GET /v1/health` and `GET /v1/model`: that the server is up, and what its model gives.

use crate::{AppState, ServerError};
use axum::extract::State;
use axum::Json;
use gesture_core::{GenerateOptions, Generator, MotionStream, StreamConfig};
use serde_json::{json, Value};
use std::sync::Arc;

/// `{"status": "ok"}`.
pub(crate) async fn health() -> Json<Value> {
    Json(json!({ "status": "ok" }))
}

/// The model's description, made once at start.
pub(crate) async fn model(State(state): State<Arc<AppState>>) -> Json<Value> {
    Json(state.model.clone())
}

/// `{"name", "system", "fps", "sample_rate", "lookahead_s", "joints": [{"name", "parent"}]}`:
/// the sample rate the model was trained at (null when it takes any), and how much speech after a
/// frame a stream waits for before giving it out.
pub(crate) fn describe(generator: &Generator) -> Result<Value, ServerError> {
    let manifest = generator.bundle().manifest();
    let rate = manifest.features.sample_rate;
    let cannot = |e: String| ServerError::Config(format!("the model cannot stream: {e}"));
    // Frames go out post-processed: a centred smoothing waits for half its window more.
    let stream = MotionStream::new(
        generator,
        rate.unwrap_or(16_000),
        StreamConfig::default(),
        &GenerateOptions::default(),
    )
    .map_err(|e| cannot(e.to_string()))?;
    let lookahead = stream.lookahead_s();
    let joints: Vec<Value> = manifest
        .motion
        .joints
        .iter()
        .map(|j| json!({ "name": j.name, "parent": j.parent }))
        .collect();
    Ok(json!({
        "name": manifest.name,
        "system": manifest.system,
        "fps": manifest.fps,
        "sample_rate": rate,
        "lookahead_s": lookahead,
        "joints": joints,
    }))
}
