//! `generate --preview`: an MP4 (skeleton with the speech) or an HTML viewer written next to each
//! generated output, from the positions in memory and the model's skeleton.

use anyhow::Result;
use clap::ValueEnum;
use gesture_core::Motion;
use gesture_render::{Format, RenderOptions, Scene};
use std::path::{Path, PathBuf};

/// What `--preview` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preview {
    /// `<output>.mp4`: front and side views with the speech (needs ffmpeg).
    Mp4,
    /// `<output>.html`: a self-contained page that plays the skeleton with the speech.
    Html,
}

impl Preview {
    /// Where the preview of `output` goes.
    pub fn path(self, output: &Path) -> PathBuf {
        output.with_extension(match self {
            Preview::Mp4 => "mp4",
            Preview::Html => "html",
        })
    }
}

/// Writes the preview of generated `motion` (in cm, as bundles hold positions) for `output`.
pub fn write(
    kind: Preview,
    motion: &Motion,
    audio: Option<&Path>,
    output: &Path,
    force: bool,
) -> Result<()> {
    let label = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let scene = Scene::of(motion.clone().with_name(label))?;
    let path = kind.path(output);
    match kind {
        Preview::Mp4 => {
            let options = RenderOptions {
                format: Format::Mp4,
                view: (320, 320),
                sheet_frames: 1,
                audio: audio.map(Path::to_path_buf),
            };
            crate::render_cmd::write(&scene, &options, &path, force)
        }
        Preview::Html => crate::view_cmd::write(&scene, audio, &path, force),
    }
}
