//! The model compiled into the binary: the bundle in `models/default/` (the authors' English
//! model, imported; see its MODEL_CARD.md). No files beside the binary are needed.

use anyhow::{Context, Result};
use gesture_core::Bundle;

macro_rules! model_file {
    ($name:literal) => {
        (
            $name,
            include_bytes!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../models/default/",
                $name
            )) as &[u8],
        )
    };
}

static FILES: &[(&str, &[u8])] = &[
    model_file!("bundle.json"),
    model_file!("speech_encoder.onnx"),
    model_file!("motion_decoder.onnx"),
];

/// Loads the built-in model.
pub fn load() -> Result<Bundle> {
    Bundle::from_embedded(FILES).context("the built-in model is damaged (a build problem)")
}
