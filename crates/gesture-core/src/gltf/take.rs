//! A BVH file (a capture, a take) as glTF: read, resampled in its rotations, encoded
//! (`gesture-cli motion take.bvh -o take.glb`).

use super::{encode, GltfError, GltfOptions};
use crate::bvh::{BvhError, BvhLimits};
use crate::motion::Format;
use crate::resample::ResampleError;
use std::path::{Path, PathBuf};

/// How a BVH file becomes glTF.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct TakeOptions {
    /// Metres per unit of the file ([`unit_scale`]).
    pub unit_scale: f64,
    /// Resample the rotations to this frame rate (`None`: the file's own frames).
    pub fps: Option<f64>,
    /// Limits on what the file may hold.
    pub limits: BvhLimits,
}

impl TakeOptions {
    /// Options for a file in `unit_scale` metres per unit, resampled to `fps` where given.
    pub fn new(unit_scale: f64, fps: Option<f64>, limits: BvhLimits) -> TakeOptions {
        TakeOptions {
            unit_scale,
            fps,
            limits,
        }
    }
}

/// Why a BVH file could not be made glTF.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TakeError {
    /// The file could not be read.
    #[error("cannot read {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        source: BvhError,
    },
    /// Its motion could not be resampled.
    #[error("cannot resample {}", path.display())]
    Resample {
        /// The file.
        path: PathBuf,
        /// Why.
        source: ResampleError,
    },
    /// It could not be written as glTF.
    #[error("cannot write {} as glTF", path.display())]
    Gltf {
        /// The file.
        path: PathBuf,
        /// Why.
        source: GltfError,
    },
}

/// Metres per unit for a unit's name (`cm`, `m`, `mm`), or `None` for another name.
pub fn unit_scale(units: &str) -> Option<f64> {
    match units {
        "cm" => Some(0.01),
        "m" => Some(1.0),
        "mm" => Some(0.001),
        _ => None,
    }
}

/// The `.glb` or `.gltf` bytes ([`encode`]) of the BVH file `input`, resampled as `options`
/// say.
pub fn take_bytes(
    input: &Path,
    format: Format,
    options: &TakeOptions,
) -> Result<Vec<u8>, TakeError> {
    let bvh =
        crate::bvh::read_file_with(input, &options.limits).map_err(|source| TakeError::Read {
            path: input.into(),
            source,
        })?;
    let bvh = match options.fps {
        None => bvh,
        Some(fps) => {
            crate::resample::resample_take(&bvh, fps).map_err(|source| TakeError::Resample {
                path: input.into(),
                source,
            })?
        }
    };
    let gltf = GltfOptions {
        unit_scale: options.unit_scale,
        ..GltfOptions::default()
    };
    encode(&bvh, format, &gltf).map_err(|source| TakeError::Gltf {
        path: input.into(),
        source,
    })
}
