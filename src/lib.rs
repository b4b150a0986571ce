//! `gesture`: speech audio in, 3D co-speech gestures out.
//!
//! This facade re-exports the workspace crates so that the end-to-end tests in `tests/` and the
//! benchmarks in `benches/` can reach everything through one name.
//! - [`features`]: audio decoding and the paper's speech features (`gesture-features`).
//! - [`core`]: skeletons, motion, model bundles, pipelines and metrics (`gesture-core`).

pub use gesture_core as core;
pub use gesture_features as features;
