//! `gesture-core`: the motion side of gesture generation.
//!
//! Skeletons and BVH I/O, forward kinematics, motion representation and normalisation,
//! post-processing, metrics, and (later) model bundles and the three generation pipelines.
#![deny(missing_docs)]

pub mod eval;
pub mod metrics;
