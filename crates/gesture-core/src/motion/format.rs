//! The motion file formats by name and extension, and saving a motion atomically.

use super::bvh::ToBvhError;
use super::{npy, Motion};
use crate::gltf::{GltfError, GltfOptions, VrmaError};
use crate::output::{check_overwrite, write_atomic, OutputError};
use std::path::{Path, PathBuf};

/// A motion file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Format {
    /// Animated BVH on the motion's skeleton ([`super::bvh`]).
    Bvh,
    /// float32 `.npy` `[frames, joints·3]` and a JSON sidecar ([`super::npy`]).
    Npy,
    /// CSV with a header `Joint_x,Joint_y,Joint_z,…` ([`super::csv`]).
    Csv,
    /// One JSON document: fps, joints with parents, frames ([`super::json`]).
    Json,
    /// Binary glTF 2.0 of the motion's BVH: skinned skeleton, animation, a simple body
    /// ([`crate::gltf`]).
    Glb,
    /// glTF 2.0 JSON with its buffer embedded as base64 ([`crate::gltf`]).
    Gltf,
    /// VRM Animation: a GLB with the `VRMC_vrm_animation` extension, the motion on a VRM
    /// humanoid in the T-pose, for any VRM avatar ([`crate::gltf::motion_to_vrma`]).
    Vrma,
}

impl Format {
    /// Every format, in the order help texts list them.
    pub const ALL: [Format; 7] = [
        Format::Bvh,
        Format::Npy,
        Format::Csv,
        Format::Json,
        Format::Glb,
        Format::Gltf,
        Format::Vrma,
    ];

    /// Every format's name, as help texts and errors list them (`bvh, npy, …, gltf or vrma`).
    pub const NAMES: &'static str = "bvh, npy, csv, json, glb, gltf or vrma";

    /// The format's name, which is also its file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Bvh => "bvh",
            Format::Npy => "npy",
            Format::Csv => "csv",
            Format::Json => "json",
            Format::Glb => "glb",
            Format::Gltf => "gltf",
            Format::Vrma => "vrma",
        }
    }

    /// The format a file name's extension names (any case), if any.
    pub fn from_path(path: &Path) -> Option<Format> {
        path.extension()?.to_str()?.parse().ok()
    }

    /// Writes `motion` in this format to `w`: the one file of the format (for `.npy` the array
    /// alone; [`Motion::save`] writes its sidecar beside it), the bytes [`Motion::save`] writes.
    pub fn write_to(self, motion: &Motion, w: &mut impl std::io::Write) -> Result<(), WriteError> {
        match self {
            Format::Npy => npy::write_table(motion, w)?,
            Format::Csv => super::csv::write(motion, w)?,
            Format::Json => super::json::write(motion, w)?,
            Format::Bvh => crate::bvh::write_to(&super::bvh::to_bvh(motion)?, w)?,
            Format::Glb | Format::Gltf => {
                w.write_all(&gltf_bytes(self, &super::bvh::to_bvh(motion)?)?)?
            }
            Format::Vrma => w.write_all(&crate::gltf::motion_to_vrma(motion)?)?,
        }
        Ok(())
    }

    /// The files writing `path` in this format creates: the file, and for `.npy` its sidecar.
    pub fn outputs(self, path: &Path) -> Result<Vec<PathBuf>, SaveError> {
        let mut out = vec![path.to_path_buf()];
        if self == Format::Npy {
            let side = npy::sidecar_path(path);
            if side == path {
                return Err(SaveError::SidecarName {
                    path: path.to_path_buf(),
                });
            }
            out.push(side);
        }
        Ok(out)
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.extension())
    }
}

impl std::str::FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Format, String> {
        let lower = s.to_ascii_lowercase();
        Format::ALL
            .into_iter()
            .find(|f| f.extension() == lower)
            .ok_or_else(|| format!("unknown motion format '{s}' ({})", Format::NAMES))
    }
}

/// Why a motion could not be written to a writer ([`Format::write_to`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
    /// The writer failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// Writing the `.npy` failed.
    #[error(transparent)]
    Npy(#[from] ndarray_npy::WriteNpyError),
    /// Writing the JSON failed.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The motion cannot be written as BVH.
    #[error(transparent)]
    Bvh(#[from] ToBvhError),
    /// Writing the BVH text failed.
    #[error(transparent)]
    BvhText(#[from] crate::bvh::BvhError),
    /// The motion's BVH cannot be written as glTF.
    #[error(transparent)]
    Gltf(#[from] GltfError),
    /// The motion cannot be written as VRM Animation.
    #[error(transparent)]
    Vrma(#[from] VrmaError),
}

/// The `.glb` or `.gltf` bytes of a motion's BVH ([`super::bvh::to_bvh`]) with the default
/// options (centimetres to metres).
fn gltf_bytes(format: Format, bvh: &crate::bvh::Bvh) -> Result<Vec<u8>, GltfError> {
    crate::gltf::encode(bvh, format, &GltfOptions::default())
}

/// Why a motion could not be saved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SaveError {
    /// Creating or writing a file failed, or an output exists.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// An `.npy` named `.json` would be overwritten by its own sidecar.
    #[error("{}: an .npy output cannot be named .json (its sidecar takes that name)", path.display())]
    SidecarName {
        /// The output.
        path: PathBuf,
    },
    /// A capture table (positions, perhaps velocities) named other than `.npy`, the one format
    /// it is written in.
    #[error("{}: a capture's table is written as .npy: give the output that extension (a BVH of it is written separately)", path.display())]
    NotNpy {
        /// The output.
        path: PathBuf,
    },
    /// The extension names no motion format and none was given.
    #[error("{}: the extension names no motion format ({})", path.display(), Format::NAMES)]
    UnknownFormat {
        /// The output.
        path: PathBuf,
    },
    /// The motion cannot be written as BVH.
    #[error(transparent)]
    Bvh(#[from] ToBvhError),
    /// The BVH text could not be formatted.
    #[error(transparent)]
    BvhText(#[from] crate::bvh::BvhError),
    /// The motion's BVH cannot be written as glTF.
    #[error(transparent)]
    Gltf(#[from] GltfError),
    /// The motion cannot be written as VRM Animation.
    #[error(transparent)]
    Vrma(#[from] VrmaError),
}

impl SaveError {
    /// Whether the error is about how the program was called (an output that exists, a name
    /// that cannot be used) rather than about the motion or the system.
    pub fn is_usage(&self) -> bool {
        match self {
            SaveError::Output(e) => e.is_usage(),
            SaveError::SidecarName { .. }
            | SaveError::UnknownFormat { .. }
            | SaveError::NotNpy { .. } => true,
            _ => false,
        }
    }
}

/// See [`Motion::save`].
pub(crate) fn save(
    motion: &Motion,
    path: &Path,
    format: Option<Format>,
    force: bool,
) -> Result<(), SaveError> {
    let format = match format.or_else(|| Format::from_path(path)) {
        Some(f) => f,
        None => {
            return Err(SaveError::UnknownFormat {
                path: path.to_path_buf(),
            })
        }
    };
    let outputs = format.outputs(path)?;
    for o in &outputs {
        check_overwrite(o, force)?;
    }
    match format {
        // The motion is turned into BVH before any file is made: one it cannot give leaves
        // nothing behind.
        Format::Bvh => {
            let bvh = super::bvh::to_bvh(motion)?;
            write_atomic(path, force, |w| crate::bvh::write_to(&bvh, w))?;
        }
        // Likewise the glTF is made in memory first.
        Format::Glb | Format::Gltf => {
            let bytes = gltf_bytes(format, &super::bvh::to_bvh(motion)?)?;
            write_atomic(path, force, |w| std::io::Write::write_all(w, &bytes))?;
        }
        Format::Vrma => {
            let bytes = crate::gltf::motion_to_vrma(motion)?;
            write_atomic(path, force, |w| std::io::Write::write_all(w, &bytes))?;
        }
        _ => write_atomic(path, force, |w| format.write_to(motion, w))?,
    }
    if format == Format::Npy {
        let side = npy::sidecar(motion).to_json();
        write_atomic(&outputs[1], force, |w| {
            std::io::Write::write_all(w, side.as_bytes())
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::Joint;
    use ndarray::Array2;

    #[test]
    fn write_to_gives_the_bytes_save_writes() {
        let rows = Array2::from_shape_fn((3, 6), |(t, c)| (t * 6 + c) as f64 * 0.5);
        let joints = [("Hips", None), ("Spine", Some(0))].map(|(n, p)| Joint {
            name: n.into(),
            parent: p,
            offset: [0.0, 10.0, 0.0],
        });
        let motion = Motion::on_joints(rows, 20.0, &joints).expect("motion");
        let dir = tempfile::tempdir().expect("dir");
        for format in Format::ALL {
            let path = dir.path().join(format!("m.{format}"));
            let path = match format {
                // The .npy's sidecar would take m.json's name.
                Format::Npy => dir.path().join("table.npy"),
                _ => path,
            };
            motion.save(&path, Some(format), false).expect("saved");
            let mut bytes = Vec::new();
            format.write_to(&motion, &mut bytes).expect("written");
            assert_eq!(std::fs::read(&path).expect("read"), bytes, "{format}");
        }
        // Without a skeleton there is no BVH, and nothing is left behind.
        let bare = Motion::new(Array2::zeros((2, 3)), 20.0).expect("motion");
        let path = dir.path().join("bare.bvh");
        assert!(matches!(
            bare.save(&path, None, false),
            Err(SaveError::Bvh(_))
        ));
        assert!(!path.exists());
        let e = Format::Bvh
            .write_to(&bare, &mut Vec::new())
            .expect_err("no skeleton");
        assert!(matches!(e, WriteError::Bvh(_)), "{e}");
    }
}
