//! A scene drawn as skeletons into one of the three formats: what to draw ([`RenderOptions`]),
//! checked once, then a [`Drawing`] that writes it.

use crate::error::{RenderError, Warning};
use crate::raster::Renderer;
use crate::scene::Scene;
use crate::{gif, sheet, video};
use std::io::{BufWriter, Write};
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

/// Widths and heights one view may have, in pixels.
pub const VIEW_SIZES: RangeInclusive<u32> = 16..=4096;

/// What a drawing is written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// H.264 video through ffmpeg (see [`check_ffmpeg`](crate::check_ffmpeg)), with the audio.
    Mp4,
    /// Animated GIF.
    Gif,
    /// PNG contact sheet: frames evenly spread over the time shown, one row each.
    Png,
}

impl Format {
    /// The format of `path` by its extension (`.mp4`, `.gif`, `.png`, in any case), else
    /// [`RenderError::UnsupportedOutput`].
    pub fn of(path: &Path) -> Result<Format, RenderError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("mp4") => Ok(Format::Mp4),
            Some("gif") => Ok(Format::Gif),
            Some("png") => Ok(Format::Png),
            _ => Err(RenderError::UnsupportedOutput {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// How a scene is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// The output format (default [`Format::Mp4`]).
    pub format: Format,
    /// Size of one view in pixels, (width, height), each in [`VIEW_SIZES`] and even for MP4;
    /// each motion has a front and a side view (default 320×320).
    pub view: (u32, u32),
    /// Rows of a PNG contact sheet, at least 1 (default 6).
    pub sheet_frames: usize,
    /// Speech muxed into an MP4, from the scene's `start` seconds in; other formats have no
    /// sound (default `None`).
    pub audio: Option<PathBuf>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            format: Format::Mp4,
            view: (320, 320),
            sheet_frames: 6,
            audio: None,
        }
    }
}

impl RenderOptions {
    /// Checks the options against the ranges their fields give, before anything is loaded.
    pub fn check(&self) -> Result<(), RenderError> {
        let (width, height) = self.view;
        if !VIEW_SIZES.contains(&width) || !VIEW_SIZES.contains(&height) {
            return Err(RenderError::BadViewSize { width, height });
        }
        if self.sheet_frames == 0 {
            return Err(RenderError::NoSheetFrames);
        }
        if self.format == Format::Mp4 && (!width.is_multiple_of(2) || !height.is_multiple_of(2)) {
            return Err(RenderError::OddViewSize { width, height });
        }
        Ok(())
    }
}

/// A scene ready to be written: options checked, cameras fitted to the motions, the font
/// looked up.
#[derive(Debug)]
pub struct Drawing<'a> {
    renderer: Renderer<'a>,
    scene: &'a Scene,
    options: RenderOptions,
}

impl<'a> Drawing<'a> {
    /// Prepares `scene` for drawing with `options`. Without a font, frames are drawn without
    /// labels and `warn` hears of it ([`Warning::NoLabels`]). A GIF takes at most 50 fps.
    pub fn new(
        scene: &'a Scene,
        options: &RenderOptions,
        mut warn: impl FnMut(Warning),
    ) -> Result<Drawing<'a>, RenderError> {
        options.check()?;
        let text = match crate::font::register() {
            Ok(()) => true,
            Err(e) => {
                warn(Warning::NoLabels(e));
                false
            }
        };
        if options.format == Format::Gif && scene.fps > 50.0 {
            return Err(RenderError::GifFrameRate { fps: scene.fps });
        }
        Ok(Drawing {
            renderer: Renderer::new(scene, options.view, text),
            scene,
            options: options.clone(),
        })
    }

    /// Draws `avatar` (the scene's one motion retargeted onto a skinned glTF rig) instead of
    /// the skeletons: a front and a side view, skinned on the CPU and rasterised with a
    /// z-buffer (base colours, Lambert shading; textures are not drawn).
    pub fn with_avatar(mut self, avatar: &'a gesture_core::rig::Avatar) -> Drawing<'a> {
        self.renderer.avatar = Some(avatar);
        self
    }

    /// The format the options ask for.
    pub fn format(&self) -> Format {
        self.options.format
    }

    /// Writes every frame as a looping GIF to `w` (whatever the format asked for; a stream is
    /// all a GIF needs).
    pub fn write_gif(&self, w: &mut impl Write) -> Result<(), RenderError> {
        gif::write(&self.renderer, self.scene.frames(), self.scene.fps, w)
    }

    /// Writes the drawing in its format into the file `path`, created or replaced. The encoders
    /// of PNG (by the path's extension, which must be `.png`) and MP4 (ffmpeg) open the file
    /// themselves.
    pub fn write_file(&self, path: &Path) -> Result<(), RenderError> {
        let frames = self.scene.frames();
        match self.options.format {
            Format::Gif => {
                let output = |source| RenderError::Output {
                    path: path.to_path_buf(),
                    source,
                };
                let mut w = BufWriter::new(std::fs::File::create(path).map_err(output)?);
                self.write_gif(&mut w)?;
                w.flush().map_err(output)
            }
            Format::Png => {
                let picks = sheet::sample_frames(frames, self.options.sheet_frames);
                sheet::write(&self.renderer, &picks, path)
            }
            Format::Mp4 => {
                let audio = self.options.audio.as_deref().map(|a| (a, self.scene.start));
                video::write(&self.renderer, frames, self.scene.fps, audio, path)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_come_from_the_extension() {
        assert_eq!(Format::of(Path::new("a/b.MP4")).unwrap(), Format::Mp4);
        assert!(Format::of(Path::new("a.avi")).is_err());
    }

    #[test]
    fn options_are_checked() {
        let mp4 = RenderOptions {
            view: (161, 160),
            ..RenderOptions::default()
        };
        assert!(matches!(mp4.check(), Err(RenderError::OddViewSize { .. })));
        let gif = RenderOptions {
            format: Format::Gif,
            ..mp4.clone()
        };
        assert!(gif.check().is_ok());
        let tiny = RenderOptions {
            view: (8, 8),
            ..gif.clone()
        };
        assert!(matches!(tiny.check(), Err(RenderError::BadViewSize { .. })));
        let rows = RenderOptions {
            sheet_frames: 0,
            ..gif
        };
        assert!(matches!(rows.check(), Err(RenderError::NoSheetFrames)));
    }
}
