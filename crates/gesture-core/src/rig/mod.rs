//! Retargeting: a [`Motion`] (joint positions on the model's skeleton) as joint rotations on
//! another skeleton, the user's *rig*.
//!
//! - **Correspondence** ([`names`], [`map`]): joints are paired by what their names say in the
//!   common conventions (Trinity / ZEGGS / CMU, Mixamo's `mixamorig:` prefix, VRM humanoid bone
//!   names, the Unreal mannequin), or by a JSON map `{"rig joint": "motion joint", …}` that
//!   takes precedence. Spine and neck chains of different lengths pair their ends; the rig's
//!   joints between them are placed along the motion's chain (the bend spreads over them).
//! - **Directions, not positions** ([`onto`]): every paired rig bone points the way the
//!   motion's bone between the same joints points, whatever the rig's proportions and rest pose
//!   (T-pose or A-pose, other bone rolls: rotations are found from the rig's own rest offsets).
//!   A joint several paired bones leave (chest, hands) takes the rotation that fits them all
//!   best. Rig joints with nothing paired below them (legs when the motion has none, eyes,
//!   finger tips) keep their rest rotation.
//! - **glTF, GLB and VRM rigs** ([`gltf_in`], [`vrm`], [`gltf_out`]): the skins' joints are the
//!   skeleton, a VRM's humanoid map names its bones, and the motion is written back into the
//!   user's own file as its first animation, everything else in the file kept; its skinned
//!   meshes with the motion, to draw ([`Retargeted::avatar`], [`avatar`]).
//! - **The root** moves as the motion's root, scaled by the ratio of the two skeletons' sizes
//!   (their paired bones' lengths), or stays in place ([`RetargetOptions::in_place`]).

mod avatar;
mod avatar_mat;
mod gltf_file;
mod gltf_in;
mod gltf_out;
pub(crate) mod map;
mod names;
mod onto;
mod vrm;

use crate::bvh::{Bvh, BvhError};
use crate::motion::{Format, Motion, MotionError};
use crate::retarget::RetargetError;
pub use avatar::{Avatar, AvatarError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What can go wrong while retargeting.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RigError {
    /// The rig file could not be read as BVH.
    #[error("cannot read the rig {}", path.display())]
    Read {
        /// The rig file.
        path: PathBuf,
        /// The reader's error.
        source: BvhError,
    },
    /// A glTF, GLB or VRM rig file could not be read, or is no skeleton.
    #[error("cannot use {} as a rig: {reason}", path.display())]
    Gltf {
        /// The rig file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The rig file is of a kind not read as a rig.
    #[error("{}: rigs are read from .bvh, .glb, .gltf or .vrm files", path.display())]
    Kind {
        /// The rig file.
        path: PathBuf,
    },
    /// The rig is not a skeleton one can animate.
    #[error("the rig is not a skeleton: {0}")]
    NotASkeleton(String),
    /// Too few joints pair up by name.
    #[error(
        "cannot pair the skeletons' joints: no naming convention or map names the rig's {} \
         and the motion's {} (give a --rig-map)",
        list(rig),
        list(motion)
    )]
    Unmapped {
        /// Rig joints whose names no convention knows.
        rig: Vec<String>,
        /// Motion joints whose names no convention knows.
        motion: Vec<String>,
    },
    /// The joint map names joints that are not there.
    #[error("joint map: {0}")]
    Map(String),
    /// The joint map file could not be read.
    #[error("cannot read the joint map {}: {reason}", path.display())]
    MapFile {
        /// The map file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The motion lacks joint names or parents.
    #[error("the motion: {0}")]
    Motion(#[from] MotionError),
    /// Rotations could not be fitted.
    #[error(transparent)]
    Retarget(#[from] RetargetError),
    /// Motion on a rig is written as BVH or glTF.
    #[error("{}: motion on a rig is written as .bvh, .glb or .gltf", path.display())]
    OutputKind {
        /// The output asked for.
        path: PathBuf,
    },
    /// The output could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// The animated rig could not be written as glTF.
    #[error(transparent)]
    GltfOutput(#[from] crate::gltf::GltfError),
}

impl RigError {
    /// Whether the error is about how the program was called (a file of the wrong kind, an
    /// output that exists) rather than about the data.
    pub fn is_usage(&self) -> bool {
        match self {
            Self::Kind { .. } | Self::OutputKind { .. } => true,
            Self::Output(e) => e.is_usage(),
            _ => false,
        }
    }
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        return "joints (all named, none alike)".into();
    }
    let shown: Vec<&str> = names.iter().take(12).map(String::as_str).collect();
    let more = names.len().saturating_sub(shown.len());
    let mut s = format!("joints {}", shown.join(", "));
    if more > 0 {
        s.push_str(&format!(" and {more} more"));
    }
    s
}

/// A skeleton to retarget onto: its hierarchy, rest offsets, channel orders and where its root
/// stands.
#[derive(Debug, Clone)]
pub struct Rig {
    bvh: Bvh,
    /// Per joint, the humanoid bone name of a VRM's map (empty for other rigs).
    aliases: Vec<Option<String>>,
    /// The file, for a glTF rig.
    gltf: Option<Arc<gltf_in::GltfRig>>,
}

impl Rig {
    /// The rig of a file. A BVH: its hierarchy and offsets (the rest pose is all rotations
    /// zero); its root stands where the first frame puts it (where the file has frames). A
    /// glTF (`.glb`, `.vrm`, `.gltf`): the skins' joints at the nodes' rest pose, a VRM's
    /// humanoid map naming its bones ([`gltf_in`]).
    pub fn read(path: &Path) -> Result<Rig, RigError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("bvh") => {}
            Some("glb" | "gltf" | "vrm") => {
                let (bvh, aliases, gltf) =
                    gltf_in::read(path).map_err(|reason| RigError::Gltf {
                        path: path.into(),
                        reason,
                    })?;
                return Ok(Rig {
                    bvh,
                    aliases,
                    gltf: Some(Arc::new(gltf)),
                });
            }
            _ => return Err(RigError::Kind { path: path.into() }),
        }
        let bvh = crate::bvh::read_file(path).map_err(|source| RigError::Read {
            path: path.into(),
            source,
        })?;
        Rig::from_bvh(bvh)
    }

    /// The rig of a parsed BVH.
    pub fn from_bvh(bvh: Bvh) -> Result<Rig, RigError> {
        let real = bvh.skeleton.joints().iter().filter(|j| !j.end_site).count();
        if real < 2 {
            return Err(RigError::NotASkeleton(format!(
                "it has {real} joint(s), a rig needs at least two"
            )));
        }
        Ok(Rig {
            bvh,
            aliases: Vec::new(),
            gltf: None,
        })
    }

    /// The rig's joint names (End Sites included, as `<Parent>_End`), in file order.
    pub fn joint_names(&self) -> Vec<String> {
        self.bvh.skeleton.names()
    }
}

/// How to retarget.
#[derive(Debug, Clone, Default)]
pub struct RetargetOptions {
    /// Rig joint name → motion joint name, taking precedence over the names' conventions.
    pub map: Option<BTreeMap<String, String>>,
    /// Keep the root where the rig stands instead of moving it with the motion's root.
    pub in_place: bool,
}

/// Reads a joint map: a JSON object of rig joint names to motion joint names.
pub fn read_map(path: &Path) -> Result<BTreeMap<String, String>, RigError> {
    let text = std::fs::read_to_string(path).map_err(|e| RigError::MapFile {
        path: path.into(),
        reason: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| RigError::MapFile {
        path: path.into(),
        reason: format!("expected an object of rig joint names to motion joint names: {e}"),
    })
}

/// Motion on a rig: the animated BVH, and which joints were paired.
#[derive(Debug, Clone)]
pub struct Retargeted {
    /// The rig's skeleton with the motion's frame rate and rotations.
    pub bvh: Bvh,
    /// `(rig joint, motion joint)` for every paired joint, in rig order.
    pub pairs: Vec<(String, String)>,
    /// Rig joints that keep their rest rotation (nothing paired below them).
    pub at_rest: Vec<String>,
    /// The rig's file and whether the root stays in place, for a glTF rig.
    gltf: Option<(Arc<gltf_in::GltfRig>, bool)>,
}

impl Retargeted {
    /// The format of an output for motion on a rig (BVH, GLB or glTF), from its extension.
    fn format_of(path: &Path) -> Result<Format, RigError> {
        match Format::from_path(path) {
            Some(f @ (Format::Bvh | Format::Glb | Format::Gltf)) => Ok(f),
            _ => Err(RigError::OutputKind { path: path.into() }),
        }
    }

    /// Checks that `path` can take motion on a rig (`.bvh`, `.glb` or `.gltf`, not there unless
    /// `force`), before any work.
    pub fn check_output(path: &Path, force: bool) -> Result<(), RigError> {
        Self::format_of(path)?;
        Ok(crate::output::check_overwrite(path, force)?)
    }

    /// Writes the animated rig to `path`, atomically: BVH (the rig's joints, centimetres), or
    /// glTF (GLB or `.gltf`): for a glTF rig its own file with the motion as its first
    /// animation ([`gltf_out`]), for a BVH rig the skeleton with a simple body, in metres.
    pub fn save(&self, path: &Path, force: bool) -> Result<(), RigError> {
        let format = Self::format_of(path)?;
        crate::output::check_overwrite(path, force)?;
        if format == Format::Bvh {
            crate::output::write_atomic(path, force, |w| crate::bvh::write_to(&self.bvh, w))?;
            return Ok(());
        }
        let bytes = self.gltf_bytes(format)?;
        crate::output::write_bytes(path, &bytes, force)?;
        Ok(())
    }

    /// The GLB or `.gltf` bytes [`Retargeted::save`] writes.
    pub fn gltf_bytes(&self, format: Format) -> Result<Vec<u8>, RigError> {
        Ok(match &self.gltf {
            Some((rig, in_place)) => gltf_out::bytes(rig, &self.bvh, format, *in_place)?,
            None => crate::gltf::encode(&self.bvh, format, &crate::gltf::GltfOptions::default())?,
        })
    }
}

/// `motion` on `rig` (see the module's documentation).
pub fn retarget(
    motion: &Motion,
    rig: &Rig,
    options: &RetargetOptions,
) -> Result<Retargeted, RigError> {
    let mut done = onto::retarget(motion, &rig.bvh, &rig.aliases, options)?;
    done.gltf = rig.gltf.clone().map(|g| (g, options.in_place));
    Ok(done)
}

#[cfg(test)]
mod avatar_tests;
#[cfg(test)]
mod gltf_tests;
