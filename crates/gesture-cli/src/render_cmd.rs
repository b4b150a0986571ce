//! `gesture-cli render`: motion files drawn as skeletons (front and side views, several motions
//! side by side) into an MP4 with the speech (ffmpeg), an animated GIF, or a PNG contact sheet.

use crate::output::{check_overwrite, write_atomic, write_atomic_path};
use crate::render::raster::Renderer;
use crate::render::scene::{Scene, Timing};
use crate::render::{gif, sheet, video};
use crate::usage::usage;
use anyhow::{Context, Result};
use clap::Args;
use std::path::{Path, PathBuf};

/// The motions and time span `render` and `view` show.
#[derive(Debug, Args)]
pub struct MotionInputs {
    /// Motion files: `.bvh`, or `.npy` positions with their JSON sidecar (as `gesture-cli
    /// motion` writes them). Several are shown side by side on one time axis, cut to the
    /// shortest.
    #[arg(required = true)]
    pub motions: Vec<PathBuf>,
    /// Speech to go with the motion, frame 0 at --start seconds into it (muxed into an MP4,
    /// embedded in a page).
    #[arg(long)]
    pub audio: Option<PathBuf>,
    /// Label of each motion, in order (default: the file names).
    #[arg(long)]
    pub label: Vec<String>,
    /// Output frame rate; motions at other rates are resampled (default: the first motion's).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Seconds to skip at the start.
    #[arg(long, default_value_t = 0.0)]
    pub start: f64,
    /// Seconds to show at most (default: up to the end of the shortest motion).
    #[arg(long)]
    pub duration: Option<f64>,
    #[command(flatten)]
    pub limits: crate::limits::BvhLimitArgs,
}

impl MotionInputs {
    /// Checks the options (usage errors), then loads the motions.
    pub fn load(&self) -> Result<Scene> {
        if let Some(fps) = self.fps {
            if !(fps.is_finite() && fps > 0.0 && fps <= 240.0) {
                return Err(usage(format!("--fps must be in (0, 240], got {fps}")));
            }
        }
        if !(self.start.is_finite() && self.start >= 0.0) {
            return Err(usage(format!("--start must be ≥ 0, got {}", self.start)));
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(usage(format!("--duration must be positive, got {d}")));
            }
        }
        if let Some(a) = self.audio.as_deref().filter(|a| !a.is_file()) {
            return Err(usage(format!("--audio {}: no such file", a.display())));
        }
        let timing = Timing {
            fps: self.fps,
            start: self.start,
            duration: self.duration,
        };
        Scene::load(&self.motions, &self.label, timing, &self.limits.limits())
    }
}

/// Arguments of `gesture-cli render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub inputs: MotionInputs,
    /// Output: `.mp4` (needs ffmpeg), `.gif` or `.png` (a contact sheet of frames over time).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Size of one view in pixels, WIDTHxHEIGHT (each motion has a front and a side view).
    #[arg(long, default_value = "320x320", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Rows of a PNG contact sheet (frames evenly spread over the time shown).
    #[arg(long, default_value_t = 6)]
    pub sheet_frames: usize,
    /// Overwrite an existing output.
    #[arg(long)]
    pub force: bool,
}

/// What `render` writes, by the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// H.264 video through ffmpeg, with the audio.
    Mp4,
    /// Animated GIF.
    Gif,
    /// Contact sheet.
    Png,
}

impl Kind {
    /// The kind of `path`, or a usage error naming the extensions there are.
    pub fn of(path: &Path) -> Result<Kind> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("mp4") => Ok(Kind::Mp4),
            Some("gif") => Ok(Kind::Gif),
            Some("png") => Ok(Kind::Png),
            _ => Err(usage(format!(
                "{}: the output must end in .mp4, .gif or .png",
                path.display()
            ))),
        }
    }
}

fn parse_size(text: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT, got {text:?}"))?;
    let num = |s: &str| {
        s.trim()
            .parse::<u32>()
            .map_err(|_| format!("expected WIDTHxHEIGHT, got {text:?}"))
    };
    let (w, h) = (num(w)?, num(h)?);
    if !(16..=4096).contains(&w) || !(16..=4096).contains(&h) {
        return Err(format!("view sizes go from 16 to 4096 pixels, got {w}x{h}"));
    }
    Ok((w, h))
}

/// Checks the options of the output.
fn check_args(args: &RenderArgs, kind: Kind) -> Result<()> {
    if args.sheet_frames == 0 {
        return Err(usage("--sheet-frames must be at least 1"));
    }
    if args.inputs.audio.is_some() && kind != Kind::Mp4 {
        eprintln!(
            "warning: --audio is only muxed into .mp4 output; {} has no sound",
            args.output.display()
        );
    }
    if kind == Kind::Mp4 && (!args.size.0.is_multiple_of(2) || !args.size.1.is_multiple_of(2)) {
        return Err(usage(format!(
            "--size {}x{}: MP4 needs even sizes",
            args.size.0, args.size.1
        )));
    }
    Ok(())
}

/// Runs the command.
pub fn run(args: RenderArgs) -> Result<()> {
    let kind = Kind::of(&args.output)?;
    check_args(&args, kind)?;
    check_overwrite(&args.output, args.force)?;
    if kind == Kind::Mp4 {
        video::check_ffmpeg()?;
    }
    let scene = args.inputs.load()?;
    let audio = args.inputs.audio.as_deref();
    write(
        &scene,
        kind,
        args.size,
        audio,
        args.sheet_frames,
        &args.output,
        args.force,
    )?;
    eprintln!(
        "{}: {} frames at {} fps ({:.2} s), {} motion(s)",
        args.output.display(),
        scene.frames(),
        scene.fps,
        scene.duration(),
        scene.motions.len()
    );
    Ok(())
}

/// Whether labels can be drawn; warns once when no font is found.
fn text_available() -> bool {
    match crate::eval_plot::register_font() {
        Ok(()) => true,
        Err(e) => {
            eprintln!("warning: drawing without labels: {e:#}");
            false
        }
    }
}

/// Draws `scene` into `out` as `kind`, atomically (`force` to replace an existing file).
pub fn write(
    scene: &Scene,
    kind: Kind,
    view: (u32, u32),
    audio: Option<&Path>,
    sheet_frames: usize,
    out: &Path,
    force: bool,
) -> Result<()> {
    let renderer = Renderer::new(scene, view, text_available());
    let frames = scene.frames();
    let written = match kind {
        Kind::Gif => {
            if scene.fps > 50.0 {
                return Err(usage(format!(
                    "GIF players slow down frames shorter than 2 centiseconds: use --fps 50 or \
                     less (the motion is at {} fps)",
                    scene.fps
                )));
            }
            write_atomic(out, force, |w| gif::write(&renderer, frames, scene.fps, w))
        }
        Kind::Png => {
            let picks = sheet::sample_frames(frames, sheet_frames);
            write_atomic_path(out, force, |tmp| sheet::write(&renderer, &picks, tmp))
        }
        Kind::Mp4 => write_atomic_path(out, force, |tmp| {
            let audio = audio.map(|a| (a, scene.start));
            video::write(&renderer, frames, scene.fps, audio, tmp)
        }),
    };
    written.with_context(|| format!("rendering {}", out.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_kinds_parse() {
        assert_eq!(parse_size("320x240"), Ok((320, 240)));
        assert!(parse_size("320").is_err());
        assert!(parse_size("8x8").is_err());
        assert_eq!(Kind::of(Path::new("a/b.MP4")).unwrap(), Kind::Mp4);
        assert!(Kind::of(Path::new("a.avi")).is_err());
    }
}
