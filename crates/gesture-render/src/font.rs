//! The one font text is drawn in: a TrueType file read at run time (`GESTURE_FONT`, else DejaVu
//! Sans / Liberation Sans from the usual system paths), registered as plotters' "sans-serif".

use crate::error::RenderError;
use plotters::style::FontStyle;
use std::sync::OnceLock;

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
];

/// Registers a system font as plotters' "sans-serif" once per process; without one, the files
/// tried ([`RenderError::NoFont`]).
pub(crate) fn register() -> Result<(), RenderError> {
    static FONT: OnceLock<Result<(), Vec<String>>> = OnceLock::new();
    FONT.get_or_init(|| {
        let mut candidates: Vec<String> = std::env::var("GESTURE_FONT").into_iter().collect();
        candidates.extend(FONT_PATHS.iter().map(|s| s.to_string()));
        for c in &candidates {
            if let Ok(bytes) = std::fs::read(c) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(candidates)
    })
    .clone()
    .map_err(|tried| RenderError::NoFont { tried })
}
