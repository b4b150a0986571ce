//! `gesture-cli render`: motion files drawn as skeletons (front and side views, several motions
//! side by side) into an MP4 with the speech (ffmpeg), an animated GIF, or a PNG contact sheet.

use crate::output::{check_overwrite, write_atomic, write_atomic_path};
use crate::usage::usage;
use anyhow::{Context, Result};
use clap::Args;
use gesture_render::{Drawing, Format, RenderOptions, Scene, Timing, Warning, VIEW_SIZES};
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
        let timing = Timing {
            fps: self.fps,
            start: self.start,
            duration: self.duration,
        };
        timing.check()?;
        if let Some(a) = self.audio.as_deref().filter(|a| !a.is_file()) {
            return Err(usage(format!("--audio {}: no such file", a.display())));
        }
        let limits = self.limits.limits();
        Ok(Scene::load(
            &self.motions,
            &self.label,
            timing,
            &limits,
            warn,
        )?)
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
    #[command(flatten)]
    pub avatar: crate::view_cmd::AvatarArgs,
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
    if !VIEW_SIZES.contains(&w) || !VIEW_SIZES.contains(&h) {
        return Err(format!("view sizes go from 16 to 4096 pixels, got {w}x{h}"));
    }
    Ok((w, h))
}

/// Prints a warning of the library's.
pub fn warn(w: Warning) {
    eprintln!("warning: {w}");
}

/// Runs the command.
pub fn run(args: RenderArgs) -> Result<()> {
    let options = RenderOptions {
        format: Format::of(&args.output)?,
        view: args.size,
        sheet_frames: args.sheet_frames,
        audio: args.inputs.audio.clone(),
    };
    options.check()?;
    if options.audio.is_some() && options.format != Format::Mp4 {
        eprintln!(
            "warning: --audio is only muxed into .mp4 output; {} has no sound",
            args.output.display()
        );
    }
    check_overwrite(&args.output, args.force)?;
    if options.format == Format::Mp4 {
        gesture_render::check_ffmpeg()?;
    }
    let rig = args.avatar.load(args.inputs.motions.len())?;
    let scene = args.inputs.load()?;
    let avatar = rig.map(|r| r.avatar(&scene)).transpose()?;
    write_drawing(&scene, avatar.as_ref(), &options, &args.output, args.force)?;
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

/// Draws `scene` into `out` as `options` say, atomically (`force` to replace an existing file).
pub fn write(scene: &Scene, options: &RenderOptions, out: &Path, force: bool) -> Result<()> {
    write_drawing(scene, None, options, out, force)
}

/// [`write`], drawing `avatar` (the scene's one motion on a skinned rig) where given.
pub fn write_drawing(
    scene: &Scene,
    avatar: Option<&gesture_core::rig::Avatar>,
    options: &RenderOptions,
    out: &Path,
    force: bool,
) -> Result<()> {
    let mut drawing = Drawing::new(scene, options, warn)?;
    if let Some(a) = avatar {
        drawing = drawing.with_avatar(a);
    }
    let written = match drawing.format() {
        Format::Gif => write_atomic(out, force, |w| Ok(drawing.write_gif(w)?)),
        Format::Png | Format::Mp4 => {
            write_atomic_path(out, force, |tmp| Ok(drawing.write_file(tmp)?))
        }
    };
    written.with_context(|| format!("rendering {}", out.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("320x240"), Ok((320, 240)));
        assert!(parse_size("320").is_err());
        assert!(parse_size("8x8").is_err());
    }
}
