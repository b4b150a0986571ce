//! `gesture-cli view`: one self-contained HTML page (no network access) that plays the 3D
//! skeleton in sync with the speech (`gesture_render::viewer`).

use crate::output::{check_overwrite, write_atomic};
use crate::render_cmd::MotionInputs;
use crate::usage::usage;
use anyhow::Result;
use clap::Args;
use gesture_render::viewer::Page;
use gesture_render::Scene;
use std::path::{Path, PathBuf};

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
    let page = Page::new(scene, audio)?;
    write_atomic(out, force, |w| Ok(page.write_to(w)?))
}
