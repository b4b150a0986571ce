//! `gesture-core`: speech in, 3D co-speech gestures out — the motion side of gesture generation
//! and the model runtime.
//!
//! The main types:
//! - [`Generator`] runs a model [`Bundle`] (validated once at load time; the authors' model is
//!   built in, [`Generator::builtin`]) on speech: [`Generator::generate`] takes a file, decoded
//!   [`Audio`](gesture_features::Audio) or features ([`Speech`]) and [`GenerateOptions`], and
//!   gives a [`Motion`].
//! - [`Motion`]: joint positions `[frames, joints, 3]` in cm at a frame rate, on a skeleton
//!   (names, parents, rest offsets). [`Motion::save`] writes it as BVH, `.npy` + JSON sidecar,
//!   CSV or JSON ([`motion::Format`]); [`motion::capture`] reads a BVH capture into one.
//! - [`Stream`] takes audio in pieces as it arrives and gives out each frame as soon as its
//!   look-ahead is there; it borrows its generator or owns an `Arc` of it. [`MotionStream`]
//!   gives the same frames post-processed, as [`Generator::generate`] would.
//! - [`eval`] measures motion against a reference (the paper's Tables 1–3), [`postprocess`]
//!   hip-centres and smooths, [`bvh`], [`fk`] and [`retarget`] read, move and write skeletons.
//!
//! Speech to a BVH file with the built-in model:
//!
//! ```no_run
//! use gesture_core::{GenerateOptions, Generator};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let generator = Generator::builtin()?;
//! let motion = generator.generate(std::path::Path::new("speech.wav"), &GenerateOptions::default())?;
//! println!("{} frames of {} joints at {} fps", motion.frames(), motion.joint_count(), motion.fps());
//! motion.save("speech.bvh", None, false)?; // the format from the extension
//! # Ok(()) }
//! ```
//!
//! The speech network is split at its recurrent layer ([`onnx_split`]) so the frame-wise layers
//! run once per recording and the GRU ([`recurrent`]) runs batched across all context windows.
#![deny(missing_docs)]

#[cfg(feature = "builtin-model")]
mod builtin;
pub mod bundle;
pub mod bvh;
pub mod eval;
pub mod fit;
pub mod fk;
pub mod generate;
pub mod gltf;
pub mod metrics;
pub mod motion;
pub mod motion_stream;
pub mod network;
pub mod onnx_split;
pub mod output;
pub mod postprocess;
pub mod recurrent;
pub mod resample;
pub mod retarget;
pub mod rig;
pub mod rotation;
pub mod skeleton;
pub mod stream;

/// [`gesture_features::parallel::pool`] of `threads` threads, for the tests.
#[cfg(test)]
pub(crate) fn test_pool(threads: usize) -> rayon::ThreadPool {
    gesture_features::parallel::pool(threads).expect("a pool")
}

pub use bundle::{Bundle, BundleLimits};
pub use generate::{GenerateError, GenerateOptions, Generator, Speech};
pub use motion::{Format, Motion};
pub use motion_stream::MotionStream;
pub use stream::{Stream, StreamConfig};
