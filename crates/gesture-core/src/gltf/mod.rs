//! glTF 2.0 output of an animated BVH: a `.glb` (binary container) or a `.gltf` (JSON with the
//! buffer embedded as base64).
//!
//! One node per skeleton joint (End Sites as leaf nodes, so the last bone of a chain has a tip),
//! each with its rest offset as translation; one skin over those nodes whose inverse bind
//! matrices undo the rest pose; one animation with a LINEAR `rotation` channel per joint (unit
//! quaternions, kept on one hemisphere from frame to frame) and a `translation` channel for the
//! root and every joint with BVH position channels, keyed at `k / fps` seconds. A procedural
//! body (a box per bone, skinned rigidly to the bone's parent joint, one material) lets any
//! viewer show the motion.
//!
//! Conventions: glTF is in metres, +Y up, right-handed. BVH written by this tool is already +Y
//! up and right-handed, in centimetres, so the only conversion is the unit scale
//! ([`GltfOptions::unit_scale`], 0.01 by default). Rotations follow [`crate::fk`] exactly: the
//! local rotation of a joint is the product of its rotation channels in file order, and position
//! channels replace the matching components of the joint's offset.
//!
//! [`motion_to_vrma`] writes motion as VRM Animation (`.vrma`): the motion retargeted onto a
//! VRM humanoid in the T-pose, with the `VRMC_vrm_animation` extension naming its bones.

mod container;
mod document;
mod mesh;
mod pose;
mod take;
mod vrma;

use crate::bvh::Bvh;
use std::io::Write;
use thiserror::Error;

pub(crate) use container::glb_bytes;
pub(crate) use pose::{channel_pose, keyframe_times, quaternion_matrix};
pub use pose::{continue_hemisphere, quaternion_from_matrix};
pub use take::{take_bytes, unit_scale, TakeError, TakeOptions};
pub use vrma::{motion_to_vrma, VrmaError};

/// What the glTF writer does with a BVH.
#[derive(Debug, Clone, PartialEq)]
pub struct GltfOptions {
    /// Metres per BVH unit (default 0.01: BVH from this tool is in centimetres).
    pub unit_scale: f64,
    /// Whether to add the procedural skinned body (default true); without it the file holds the
    /// skeleton and its animation only.
    pub mesh: bool,
    /// The animation's name (default `"motion"`).
    pub animation_name: String,
}

impl Default for GltfOptions {
    fn default() -> Self {
        Self {
            unit_scale: 0.01,
            mesh: true,
            animation_name: "motion".to_string(),
        }
    }
}

/// Why a BVH cannot be written as glTF.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum GltfError {
    /// The skeleton has no real joint (only End Sites), so there is nothing to animate.
    #[error("the skeleton has no joints (only End Sites): nothing to write as glTF")]
    NoJoints,
    /// The BVH has no motion frames; a glTF animation needs at least one keyframe.
    #[error("the BVH has no motion frames: a glTF animation needs at least one keyframe")]
    NoFrames,
    /// The frame time is not a positive finite number.
    #[error("frame time {frame_time} s is not a positive finite number: no glTF keyframe times")]
    FrameRate {
        /// The BVH's `Frame Time:`.
        frame_time: f64,
    },
    /// Keyframe times rounded to `f32` seconds would not increase strictly (a frame rate too
    /// high for a motion this long).
    #[error(
        "keyframe times in f32 seconds stop increasing at frame {frame} ({fps} fps is too high \
         for a motion this long)"
    )]
    TimePrecision {
        /// The first frame whose time equals its predecessor's.
        frame: usize,
        /// The motion's frame rate.
        fps: f64,
    },
    /// The unit scale is not a positive finite number.
    #[error("unit scale {0} is not a positive finite number")]
    Scale(f64),
    /// The motion matrix does not have one column per channel.
    #[error("motion has {got} columns but the skeleton has {expected} channels")]
    ShapeMismatch {
        /// Channels of the skeleton.
        expected: usize,
        /// Columns of the motion.
        got: usize,
    },
    /// A channel value is NaN or infinite.
    #[error("frame {frame}, joint '{joint}': channel value {value} is not finite")]
    NonFinite {
        /// The frame (0-based).
        frame: usize,
        /// The joint's name.
        joint: String,
        /// The value.
        value: f64,
    },
    /// More joints than a glTF `JOINTS_0` attribute of unsigned shorts can index.
    #[error("{0} joints: a skin's JOINTS_0 can index at most 65536")]
    TooManyJoints(usize),
    /// The binary data would exceed what a GLB can hold (4 GiB).
    #[error("the binary data ({0} bytes) exceeds the 4 GiB a GLB can hold")]
    TooLarge(u64),
    /// Serialising the JSON document failed.
    #[error("serialising the glTF JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// The writer failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A format other than GLB or glTF was asked of the glTF writer.
    #[error("{0} is not a glTF format (glb or gltf)")]
    NotGltf(crate::motion::Format),
}

/// The bytes of `bvh` in `format`: a GLB ([`Format::Glb`](crate::motion::Format::Glb)) or a
/// `.gltf` with its buffer embedded ([`Format::Gltf`](crate::motion::Format::Gltf)). Every
/// writer of glTF from a BVH (motion files, motion on a BVH rig, BVH takes) goes through here.
pub fn encode(
    bvh: &Bvh,
    format: crate::motion::Format,
    options: &GltfOptions,
) -> Result<Vec<u8>, GltfError> {
    match format {
        crate::motion::Format::Glb => bvh_to_glb(bvh, options),
        crate::motion::Format::Gltf => bvh_to_gltf(bvh, options),
        other => Err(GltfError::NotGltf(other)),
    }
}

/// The GLB (binary glTF) of `bvh`.
pub fn bvh_to_glb(bvh: &Bvh, options: &GltfOptions) -> Result<Vec<u8>, GltfError> {
    let (root, bin) = document::build(bvh, options)?;
    container::glb(&root, bin)
}

/// Writes the GLB of `bvh` to `w` (all of it is built in memory first, so a BVH that cannot be
/// written leaves `w` untouched).
pub fn write_glb(bvh: &Bvh, options: &GltfOptions, w: &mut impl Write) -> Result<(), GltfError> {
    let bytes = bvh_to_glb(bvh, options)?;
    w.write_all(&bytes)?;
    Ok(())
}

/// The `.gltf` JSON document of `bvh`, its buffer embedded as a base64 data URI.
pub fn bvh_to_gltf(bvh: &Bvh, options: &GltfOptions) -> Result<Vec<u8>, GltfError> {
    let (root, bin) = document::build(bvh, options)?;
    container::embedded(root, &bin)
}

/// Writes the `.gltf` (embedded buffer) of `bvh` to `w`, built in memory first.
pub fn write_gltf(bvh: &Bvh, options: &GltfOptions, w: &mut impl Write) -> Result<(), GltfError> {
    let bytes = bvh_to_gltf(bvh, options)?;
    w.write_all(&bytes)?;
    Ok(())
}

#[cfg(test)]
mod tests;
