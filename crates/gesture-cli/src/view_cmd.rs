//! `gesture-cli view`: one self-contained HTML page (no network access) that plays the 3D
//! skeleton in sync with the speech (`gesture_render::viewer`).

use crate::output::{check_overwrite, write_atomic};
use crate::render_cmd::MotionInputs;
use crate::usage::usage;
use anyhow::Result;
use clap::Args;
use gesture_core::rig::{self, Avatar, RetargetOptions, Rig};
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
    #[command(flatten)]
    pub avatar: AvatarArgs,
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
    let rig = args.avatar.load(args.inputs.motions.len())?;
    let scene = args.inputs.load()?;
    let audio = args.inputs.audio.as_deref();
    match &rig {
        Some(rig) => {
            let avatar = rig.avatar(&scene)?;
            let page = Page::avatar(&scene, &avatar, audio)?;
            write_atomic(&args.output, args.force, |w| Ok(page.write_to(w)?))?;
        }
        None => write(&scene, audio, &args.output, args.force)?,
    }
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

/// `--avatar`, `--rig-map` and `--in-place` of `view` and `render`.
#[derive(Debug, Args)]
pub struct AvatarArgs {
    /// Draw the motion on this skinned character (.glb, .gltf or .vrm) instead of the stick
    /// figure: the motion is retargeted onto its skins' joints as `generate --rig` does, and
    /// its meshes are drawn skinned (base colours; textures are not drawn). One motion only.
    #[arg(long, value_name = "FILE.glb|.gltf|.vrm")]
    pub avatar: Option<PathBuf>,
    /// JSON object pairing the avatar's joint names with the motion's (as generate's).
    #[arg(long, value_name = "MAP.json", requires = "avatar")]
    pub rig_map: Option<PathBuf>,
    /// Keep the avatar's root where it stands instead of moving it with the motion's root.
    #[arg(long, requires = "avatar")]
    pub in_place: bool,
}

/// An avatar read before the motions.
pub struct AvatarRig {
    path: PathBuf,
    rig: Rig,
    options: RetargetOptions,
}

impl AvatarArgs {
    /// The avatar (`None` without `--avatar`), refused with several motions.
    pub fn load(&self, motions: usize) -> Result<Option<AvatarRig>> {
        let Some(path) = &self.avatar else {
            return Ok(None);
        };
        if motions != 1 {
            return Err(usage(format!(
                "--avatar draws one motion, {motions} were given"
            )));
        }
        let rig = Rig::read(path)?;
        let map = self.rig_map.as_deref().map(rig::read_map).transpose()?;
        Ok(Some(AvatarRig {
            path: path.clone(),
            rig,
            options: RetargetOptions {
                map,
                in_place: self.in_place,
            },
        }))
    }
}

impl AvatarRig {
    /// The scene's motion on the avatar, to draw.
    pub fn avatar(&self, scene: &Scene) -> Result<Avatar> {
        let on = |e: anyhow::Error| e.context(format!("--avatar {}", self.path.display()));
        let done =
            rig::retarget(&scene.motions[0], &self.rig, &self.options).map_err(|e| on(e.into()))?;
        done.avatar().map_err(|e| on(e.into()))
    }
}
