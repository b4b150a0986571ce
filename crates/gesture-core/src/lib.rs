//! `gesture-core`: the motion side of gesture generation and the model runtime.
//!
//! Skeletons and BVH I/O, forward kinematics, motion representation and normalisation,
//! post-processing, model bundles and the generation pipelines.
//!
//! Main types: [`skeleton::Skeleton`], [`bvh::Bvh`], [`fk::Positions`],
//! [`postprocess::PostProcess`], [`bundle::Bundle`] (validated once at load time) and
//! [`generate::Generator`] (speech → joint positions). The speech network is split at its
//! recurrent layer ([`onnx_split`]) so the frame-wise layers run once per recording and the GRU
//! ([`recurrent`]) runs batched across all context windows.
//!
//! From a BVH file to 20 fps joint positions:
//!
//! ```no_run
//! use gesture_core::{bvh, fk, resample};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let take = bvh::read_file("take.bvh")?;
//! let positions = fk::forward_kinematics(&resample::resample_take(&take, 20.0)?)?;
//! println!("{} frames of {} joints", positions.frames(), positions.joints());
//! # Ok(()) }
//! ```
#![deny(missing_docs)]

pub mod bundle;
pub mod bvh;
pub mod eval;
pub mod fk;
pub mod generate;
pub mod metrics;
pub mod motion;
pub mod network;
pub mod onnx_split;
pub mod postprocess;
pub mod recurrent;
pub mod resample;
pub mod retarget;
pub mod rotation;
pub mod skeleton;
pub mod stream;

pub use bundle::{Bundle, BundleLimits};
pub use generate::Generator;
pub use stream::{Stream, StreamConfig};
