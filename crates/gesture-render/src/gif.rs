//! Animated GIF output (no ffmpeg needed): frames mapped onto the 6×6×6 RGB colour cube, which
//! holds the drawing's colours exactly; frame delays in centiseconds rounded so that the total
//! stays on the motion's clock.

use crate::error::RenderError;
use crate::raster::Renderer;
use std::io::Write;

/// The 216-colour cube as a GIF palette (index `36·r + 6·g + b`, levels 0, 51, …, 255).
fn palette() -> Vec<u8> {
    let mut p = Vec::with_capacity(216 * 3);
    for r in 0..6u8 {
        for g in 0..6u8 {
            for b in 0..6u8 {
                p.extend([r * 51, g * 51, b * 51]);
            }
        }
    }
    p
}

/// Palette index of the nearest cube colour of each RGB pixel.
fn indices(rgb: &[u8], out: &mut Vec<u8>) {
    out.clear();
    let level = |v: u8| (u16::from(v) * 5 + 127) / 255;
    out.extend(
        rgb.chunks_exact(3)
            .map(|p| (36 * level(p[0]) + 6 * level(p[1]) + level(p[2])) as u8),
    );
}

/// Delay of frame `k` in centiseconds, so that frame `k` starts at `round(100·k/fps)`.
pub(crate) fn delay_cs(k: usize, fps: f64) -> u16 {
    let at = |k: usize| (100.0 * k as f64 / fps).round() as i64;
    (at(k + 1) - at(k)).clamp(1, i64::from(u16::MAX)) as u16
}

/// Writes every frame of `renderer` as a looping GIF to `w`.
pub(crate) fn write(
    renderer: &Renderer,
    frames: usize,
    fps: f64,
    w: &mut impl Write,
) -> Result<(), RenderError> {
    let (width, height) = renderer.frame_size();
    let side =
        |n: u32, side| u16::try_from(n).map_err(|source| RenderError::GifTooLarge { side, source });
    let (gw, gh) = (side(width, "wide")?, side(height, "high")?);
    let start = |e: gif::EncodingError| RenderError::GifStart { source: e.into() };
    let mut enc = gif::Encoder::new(w, gw, gh, &palette()).map_err(start)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(start)?;
    let mut rgb = vec![0u8; (width * height * 3) as usize];
    let mut idx = Vec::with_capacity((width * height) as usize);
    for k in 0..frames {
        renderer.draw_into(k, &mut rgb)?;
        indices(&rgb, &mut idx);
        let frame = gif::Frame {
            width: gw,
            height: gh,
            delay: delay_cs(k, fps),
            buffer: std::borrow::Cow::Borrowed(&idx),
            ..gif::Frame::default()
        };
        enc.write_frame(&frame).map_err(|e| RenderError::GifFrame {
            frame: k,
            source: e.into(),
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_keep_the_clock() {
        let total: u32 = (0..30).map(|k| u32::from(delay_cs(k, 30.0))).sum();
        assert_eq!(total, 100);
        assert!((0..30).all(|k| (3..=4).contains(&delay_cs(k, 30.0))));
        assert_eq!(delay_cs(0, 20.0), 5);
    }

    #[test]
    fn cube_colours_map_to_themselves() {
        let pal = palette();
        let mut out = Vec::new();
        indices(&pal, &mut out);
        assert_eq!(out, (0..216).map(|i| i as u8).collect::<Vec<_>>());
    }
}
