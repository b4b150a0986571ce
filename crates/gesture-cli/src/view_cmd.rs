//! `gesture-cli view`: one self-contained HTML page (no network access) that plays the 3D
//! skeleton in sync with the speech: play/pause, scrub, speed, orbit by dragging. The motion is
//! embedded as compact JSON (integers in 0.1 mm), the audio as a base64 `data:` URI.

use crate::output::{check_overwrite, write_atomic};
use crate::render::scene::Scene;
use crate::render_cmd::MotionInputs;
use crate::usage::usage;
use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The page, with `/*GESTURE_DATA*/` where the JSON goes.
const TEMPLATE: &str = include_str!("view/viewer.html");
const PLACEHOLDER: &str = "/*GESTURE_DATA*/";

/// Largest audio file embedded (bytes): base64 adds a third, and the browser holds it in memory.
pub const MAX_AUDIO_BYTES: u64 = 64 << 20;

/// Arguments of `gesture-cli view`.
#[derive(Debug, Args)]
pub struct ViewArgs {
    // The motions (several play side by side) and the speech, embedded as given (WAV, MP3, Ogg,
    // FLAC, M4A; at most 64 MiB).
    #[command(flatten)]
    pub inputs: MotionInputs,
    /// Output `.html` file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Overwrite an existing output.
    #[arg(long)]
    pub force: bool,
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

/// Runs the command.
pub fn run(args: ViewArgs) -> Result<()> {
    if !args
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("html") || e.eq_ignore_ascii_case("htm"))
    {
        return Err(usage(format!(
            "{}: the output must end in .html",
            args.output.display()
        )));
    }
    check_overwrite(&args.output, args.force)?;
    let scene = args.inputs.load()?;
    let audio = args.inputs.audio.as_deref();
    write(&scene, audio, &args.output, args.force)?;
    eprintln!(
        "{}: {} frames at {} fps ({:.2} s){}",
        args.output.display(),
        scene.frames(),
        scene.fps,
        scene.duration(),
        if audio.is_some() { " with audio" } else { "" }
    );
    Ok(())
}

/// Writes the page for `scene` (with `audio` embedded) to `out`, atomically.
pub fn write(scene: &Scene, audio: Option<&Path>, out: &Path, force: bool) -> Result<()> {
    let audio = audio.map(data_uri).transpose()?;
    let page = page(scene, audio)?;
    write_atomic(out, force, |w| Ok(w.write_all(page.as_bytes())?))
}

/// The whole HTML text.
fn page(scene: &Scene, audio: Option<String>) -> Result<String> {
    let data = PageData {
        title: scene
            .motions
            .iter()
            .map(|m| m.label.as_str())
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
                label: &m.label,
                names: &m.names,
                parents: &m.parents,
                positions: m
                    .positions
                    .iter()
                    .map(|&v| (v * 100.0).round() as i32)
                    .collect(),
            })
            .collect(),
    };
    let json = serde_json::to_string(&data).context("encoding the motion for the page")?;
    // Inside <script> the only sequence that can end it early is "</".
    let json = json.replace("</", "<\\/");
    Ok(TEMPLATE.replacen(PLACEHOLDER, &json, 1))
}

/// The audio file as a `data:` URI, its type told by its first bytes (else its extension).
fn data_uri(path: &Path) -> Result<String> {
    let size = std::fs::metadata(path)
        .with_context(|| format!("--audio {}", path.display()))?
        .len();
    if size > MAX_AUDIO_BYTES {
        return Err(usage(format!(
            "--audio {}: {} MiB is more than the {} MiB a page embeds (cut it, or use render \
             for an MP4)",
            path.display(),
            size >> 20,
            MAX_AUDIO_BYTES >> 20
        )));
    }
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mime = audio_type(&bytes, path).ok_or_else(|| {
        usage(format!(
            "--audio {}: not a WAV, MP3, Ogg, FLAC or MP4/M4A file",
            path.display()
        ))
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
    use crate::render::scene::{Motion, Timing};
    use ndarray::Array2;

    #[test]
    fn page_embeds_rounded_positions_and_cannot_close_its_script() {
        let motion = Motion {
            label: "</script><b>".into(),
            names: vec!["Hips".into()],
            parents: vec![None],
            positions: Array2::from_elem((2, 3), 12.34567),
        };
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
