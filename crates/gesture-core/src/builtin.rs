//! The model compiled into the library: the bundle in `models/default/` (the authors' English
//! Aud2Repr2Pose model, imported; see its MODEL_CARD.md). Cargo feature `builtin-model`.

use crate::bundle::{Bundle, BundleError};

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

/// Loads the built-in model (validated like any bundle; an error means a damaged build).
pub(crate) fn bundle() -> Result<Bundle, BundleError> {
    Bundle::from_embedded(FILES)
}

impl Bundle {
    /// The model built into the library (cargo feature `builtin-model`, on by default).
    pub fn builtin() -> Result<Bundle, BundleError> {
        bundle()
    }
}
