//! `gesture-core`: the motion side of gesture generation.
//!
//! Skeletons and BVH I/O, forward kinematics, motion representation and normalisation,
//! post-processing, metrics, and (later) model bundles and the three generation pipelines.
//!
//! Main types: [`skeleton::Skeleton`], [`bvh::Bvh`], [`fk::Positions`],
//! [`postprocess::PostProcess`]. From a BVH file to 20 fps joint positions:
//!
//! ```no_run
//! use gesture_core::{bvh, fk, resample};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let take = bvh::read_file("take.bvh")?;
//! let positions = resample::resample(&fk::forward_kinematics(&take)?, 20.0)?;
//! println!("{} frames of {} joints", positions.frames(), positions.joints());
//! # Ok(()) }
//! ```
#![deny(missing_docs)]

pub mod bvh;
pub mod fk;
pub mod motion;
pub mod postprocess;
pub mod resample;
pub mod retarget;
pub mod rotation;
pub mod skeleton;
