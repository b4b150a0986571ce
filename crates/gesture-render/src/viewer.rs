//! The HTML viewer: one self-contained page (no network access) that plays the 3D skeleton in
//! sync with the speech: play/pause, scrub, speed, orbit by dragging. The motion is embedded as
//! compact JSON (integers in 0.1 mm), the audio as a base64 `data:` URI.

use crate::error::RenderError;
use crate::scene::{label, names, Scene};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// The page, with `/*GESTURE_DATA*/` where the JSON goes.
const TEMPLATE: &str = include_str!("viewer.html");
const PLACEHOLDER: &str = "/*GESTURE_DATA*/";

/// Largest audio file embedded (bytes): base64 adds a third, and the browser holds it in memory.
pub const MAX_AUDIO_BYTES: u64 = 64 << 20;

/// A viewer page, built whole in memory.
#[derive(Debug, Clone)]
pub struct Page {
    pub(crate) html: String,
}

impl Page {
    /// The page of `scene`, with the file `audio` embedded (WAV, MP3, Ogg, FLAC or MP4/M4A, at
    /// most [`MAX_AUDIO_BYTES`]; frame 0 plays with the audio at `scene.start` seconds).
    pub fn new(scene: &Scene, audio: Option<&Path>) -> Result<Page, RenderError> {
        let audio = audio.map(data_uri).transpose()?;
        Ok(Page {
            html: page(scene, audio)?,
        })
    }

    /// The HTML text.
    pub fn html(&self) -> &str {
        &self.html
    }

    /// Writes the HTML text to `w`.
    pub fn write_to(&self, w: &mut impl Write) -> std::io::Result<()> {
        w.write_all(self.html.as_bytes())
    }
}

/// The JSON the page reads.
#[derive(Debug, Serialize)]
struct PageData<'a> {
    title: String,
    fps: f64,
    frames: usize,
    /// Seconds into the audio of frame 0.
    start: f64,
    audio: Option<String>,
    motions: Vec<PageMotion<'a>>,
}

#[derive(Debug, Serialize)]
struct PageMotion<'a> {
    label: &'a str,
    names: &'a [String],
    parents: &'a [Option<usize>],
    /// `[frame][joint][xyz]` flattened, in 0.1 mm.
    positions: Vec<i32>,
}

/// The whole HTML text.
fn page(scene: &Scene, audio: Option<String>) -> Result<String, RenderError> {
    let data = PageData {
        title: scene
            .motions
            .iter()
            .map(label)
            .collect::<Vec<_>>()
            .join(" | "),
        fps: scene.fps,
        frames: scene.frames(),
        start: scene.start,
        audio,
        motions: scene
            .motions
            .iter()
            .map(|m| PageMotion {
                label: label(m),
                names: names(m),
                parents: m.parents().unwrap_or_default(),
                positions: m
                    .rows()
                    .iter()
                    .map(|&v| (v as f32 * 100.0).round() as i32)
                    .collect(),
            })
            .collect(),
    };
    fill(TEMPLATE, &data)
}

/// The play, scrub, orbit and clock code both pages share.
const PLAYER: &str = include_str!("player.js");
const PLAYER_PLACEHOLDER: &str = "  /*GESTURE_PLAYER*/\n";

/// `template` with the shared player code and `data` (as JSON) in their places.
pub(crate) fn fill(template: &str, data: &impl serde::Serialize) -> Result<String, RenderError> {
    let json =
        serde_json::to_string(data).map_err(|e| RenderError::PageData { source: e.into() })?;
    // Inside <script> the only sequence that can end it early is "</".
    let json = json.replace("</", "<\\/");
    Ok(template
        .replacen(PLAYER_PLACEHOLDER, PLAYER, 1)
        .replacen(PLACEHOLDER, &json, 1))
}

/// The audio file as a `data:` URI, its type told by its first bytes (else its extension).
pub(crate) fn data_uri(path: &Path) -> Result<String, RenderError> {
    let size = std::fs::metadata(path)
        .map_err(|source| RenderError::AudioMetadata {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    if size > MAX_AUDIO_BYTES {
        return Err(RenderError::AudioTooLarge {
            path: path.to_path_buf(),
            bytes: size,
            max: MAX_AUDIO_BYTES,
        });
    }
    let bytes = std::fs::read(path).map_err(|source| RenderError::AudioRead {
        path: path.to_path_buf(),
        source,
    })?;
    let mime = audio_type(&bytes, path).ok_or_else(|| RenderError::NotAudio {
        path: path.to_path_buf(),
    })?;
    use base64::Engine as _;
    let encoded = base64::engine::general_purpose::STANDARD.encode(&bytes);
    Ok(format!("data:{mime};base64,{encoded}"))
}

fn audio_type(bytes: &[u8], path: &Path) -> Option<&'static str> {
    let head = |magic: &[u8]| bytes.starts_with(magic);
    if head(b"RIFF") && bytes.get(8..12) == Some(b"WAVE") {
        return Some("audio/wav");
    }
    if head(b"OggS") {
        return Some("audio/ogg");
    }
    if head(b"fLaC") {
        return Some("audio/flac");
    }
    if head(b"ID3") || (bytes.len() > 1 && bytes[0] == 0xFF && bytes[1] & 0xE0 == 0xE0) {
        return Some("audio/mpeg");
    }
    if bytes.get(4..8) == Some(b"ftyp") {
        return Some("audio/mp4");
    }
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "wav" => Some("audio/wav"),
        "mp3" => Some("audio/mpeg"),
        "ogg" | "oga" => Some("audio/ogg"),
        "flac" => Some("audio/flac"),
        "m4a" | "mp4" | "aac" => Some("audio/mp4"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Timing;
    use gesture_core::Motion;
    use ndarray::Array2;

    #[test]
    fn page_embeds_rounded_positions_and_cannot_close_its_script() {
        let motion = Motion::new(Array2::from_elem((2, 3), 12.34567), 20.0)
            .expect("motion")
            .with_name("</script><b>");
        let scene = Scene::new(vec![motion], 20.0, Timing::default()).unwrap();
        let html = page(&scene, None).unwrap();
        assert!(!html.contains(PLACEHOLDER));
        assert!(html.contains("[1235,1235,1235,1235,1235,1235]"));
        assert_eq!(html.matches("</script>").count(), 2, "only the page's own");
        assert!(!html.contains("http://") && !html.contains("https://"));
    }

    #[test]
    fn audio_types_come_from_the_content() {
        let wav = b"RIFF\0\0\0\0WAVEfmt ";
        assert_eq!(audio_type(wav, Path::new("x.bin")), Some("audio/wav"));
        assert_eq!(audio_type(b"ID3\x04", Path::new("x")), Some("audio/mpeg"));
        assert_eq!(audio_type(b"????", Path::new("x.flac")), Some("audio/flac"));
        assert_eq!(audio_type(b"????", Path::new("x.txt")), None);
    }
}
