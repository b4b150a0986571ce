//! PNG contact sheet: `count` frames evenly spread over the scene, one row each (top to bottom
//! in time), each row a whole frame (every motion, front and side).

use crate::error::RenderError;
use crate::raster::Renderer;
use plotters::prelude::*;
use std::path::Path;

/// The frames a sheet of `count` rows shows out of `frames`: first and last included, evenly
/// spaced, no repeats.
pub(crate) fn sample_frames(frames: usize, count: usize) -> Vec<usize> {
    let count = count.clamp(1, frames.max(1));
    if count == 1 {
        return vec![0];
    }
    let mut out: Vec<usize> = (0..count)
        .map(|i| ((i * (frames - 1)) as f64 / (count - 1) as f64).round() as usize)
        .collect();
    out.dedup();
    out
}

/// Size of a sheet of `rows` frames.
pub(crate) fn size(renderer: &Renderer, rows: usize) -> (u32, u32) {
    let (w, h) = renderer.frame_size();
    (w, h * rows as u32)
}

/// Draws the sheet of frames `picks` into the PNG `path`.
pub(crate) fn write(renderer: &Renderer, picks: &[usize], path: &Path) -> Result<(), RenderError> {
    let (w, h) = renderer.frame_size();
    let root = BitMapBackend::new(path, size(renderer, picks.len())).into_drawing_area();
    for (row, &k) in picks.iter().enumerate() {
        let area = root
            .clone()
            .shrink((0, (h as usize * row) as i32), (w as i32, h as i32));
        renderer.draw_on(k, &area)?;
    }
    root.present().map_err(|e| RenderError::Sheet {
        reason: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_span_the_scene() {
        assert_eq!(sample_frames(100, 4), vec![0, 33, 66, 99]);
        assert_eq!(sample_frames(3, 8), vec![0, 1, 2]);
        assert_eq!(sample_frames(1, 8), vec![0]);
    }
}
