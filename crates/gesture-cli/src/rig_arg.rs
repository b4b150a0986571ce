//! `--rig`, `--rig-map` and `--in-place`: motion written onto the user's skeleton
//! ([`gesture_core::rig`] does the work).

use anyhow::Result;
use clap::Args;
use gesture_core::rig::{self, RetargetOptions, Retargeted, Rig};
use gesture_core::Motion;
use std::path::{Path, PathBuf};

/// The retargeting flags shared by `generate` and `motion`.
#[derive(Debug, Args)]
pub struct RigArgs {
    /// Write the motion onto this skeleton instead of the source's: a BVH file, or the user's
    /// own avatar as .glb, .gltf or .vrm (the skins' joints; a VRM's humanoid map names its
    /// bones). Mixamo, CMU, Unreal or VRM joint names are recognised. The output (.bvh, .glb or
    /// .gltf) has the rig's joints; from a glTF/VRM rig a .glb/.gltf output is the user's own
    /// file (meshes, materials, textures kept) with the motion added as its first animation,
    /// "gesture".
    #[arg(long, value_name = "FILE.bvh|.glb|.gltf|.vrm")]
    pub rig: Option<PathBuf>,
    /// JSON object pairing rig joint names with the motion's joint names, for rigs whose names
    /// follow no known convention (taking precedence over the names).
    #[arg(long, value_name = "MAP.json", requires = "rig")]
    pub rig_map: Option<PathBuf>,
    /// Keep the rig's root where it stands instead of moving it as the motion's root moves.
    #[arg(long, requires = "rig")]
    pub in_place: bool,
}

/// A rig loaded once for all inputs.
pub struct Target {
    rig: Rig,
    options: RetargetOptions,
}

impl RigArgs {
    /// The rig and its options, read before any input (`None` without `--rig`).
    pub fn load(&self) -> Result<Option<Target>> {
        let Some(path) = &self.rig else {
            return Ok(None);
        };
        let rig = Rig::read(path)?;
        let map = self.rig_map.as_deref().map(rig::read_map).transpose()?;
        Ok(Some(Target {
            rig,
            options: RetargetOptions {
                map,
                in_place: self.in_place,
            },
        }))
    }
}

impl Target {
    /// Retargets `motion` and writes it to `output`.
    pub fn write(&self, motion: &Motion, output: &Path, force: bool) -> Result<()> {
        let done = rig::retarget(motion, &self.rig, &self.options)
            .map_err(|e| anyhow::Error::new(e).context(output.display().to_string()))?;
        done.save(output, force)?;
        Ok(())
    }

    /// See [`Retargeted::check_output`].
    pub fn check_output(output: &Path, force: bool) -> Result<()> {
        Ok(Retargeted::check_output(output, force)?)
    }
}
